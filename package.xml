<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ac_adcbc</name>
  <version>0.1.0</version>
  <description>
    Adaptive diffeomorphism-constraint-based control (ADCBC) of a two-boom articulating
    crane: plant simulator, cycloid trajectory and controller nodes in lockstep over DDS,
    an MCAP recorder, replay and offline analysis.
  </description>
  <maintainer email="dev@ac-adcbc.invalid">ac_adcbc developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- rosdep has no key for the mcap, zstandard and lz4 modules; this pip key brings them
       (mcap requires zstandard and lz4). -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- ac_animate writes MP4 through ffmpeg (GIF needs nothing more than matplotlib). -->
  <exec_depend>ffmpeg</exec_depend>
  <!-- foxglove-sdk (ac_foxglove) has no rosdep key: pip install foxglove-sdk. -->
  <!-- dask, distributed, optuna and pyarrow (ac_certify, ac_tune) have no rosdep key: pip
       install -r requirements.txt (pinned there and in setup.py). -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-xdist</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>python3-websockets</test_depend>
  <!-- the loss-on-loopback fault tests: ip netns and tc (skipped with a reason without). -->
  <test_depend>iproute2</test_depend>
  <!-- the disk that turns read-only mid-run: mkfs.ext4 (e2fsprogs), losetup and mount
       (util-linux), on every Linux base image; skipped with a reason without a loop device. -->
  <!-- yourdfpy (the URDF test) has no rosdep key: pip install yourdfpy (requirements.txt). -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
