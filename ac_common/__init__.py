"""Names, QoS and node plumbing shared by the ac_adcbc nodes.

`ac_common.interface` has no ROS import, so offline tools (analysis, tests of the math)
can use the topic and joint names without rclpy.
"""
