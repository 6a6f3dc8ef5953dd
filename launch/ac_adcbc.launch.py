"""Launch the ADCBC stack on a ROS 2 Jazzy install: plant, trajectory, controller
(and optionally the recorder), all from one params file.

    ros2 launch ac_adcbc ac_adcbc.launch.py [params_file:=FILE] [record:=true] [bag:=DIR]

The plant ends the run by exiting after its last step; the launch then shuts down the
other nodes, so the recorder closes its bag cleanly.  Without ROS, `ac_run` does the same.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    params_file = LaunchConfiguration('params_file')
    sim_time = {'use_sim_time': True}
    sim = Node(package='ac_adcbc', executable='ac_sim', name='ac_sim', output='screen',
               parameters=[params_file, sim_time])
    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file',
            default_value=PathJoinSubstitution([FindPackageShare('ac_adcbc'), 'config', 'sec52.yaml']),
            description='ROS 2 params file for ac_sim, ac_trajectory and ac_controller'),
        DeclareLaunchArgument('record', default_value='false', description='record the run with ac_record'),
        DeclareLaunchArgument('bag', default_value='bags/sec52', description='bag directory for record:=true'),
        Node(package='ac_adcbc', executable='ac_record', name='ac_record', output='screen',
             arguments=['-o', LaunchConfiguration('bag')], parameters=[sim_time],
             condition=IfCondition(LaunchConfiguration('record'))),
        Node(package='ac_adcbc', executable='ac_trajectory', name='ac_trajectory', output='screen',
             parameters=[params_file, sim_time]),
        Node(package='ac_adcbc', executable='ac_controller', name='ac_controller', output='screen',
             parameters=[params_file, sim_time]),
        sim,
        RegisterEventHandler(OnProcessExit(target_action=sim, on_exit=[EmitEvent(event=Shutdown())])),
    ])
