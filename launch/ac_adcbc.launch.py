"""Launch the ADCBC stack on a ROS 2 Jazzy install.

Plant, trajectory, controller (and optionally the recorder), all from one params file;
beside them `ac_markers` draws the crane on /ac/crane_markers.

    ros2 launch ac_adcbc ac_adcbc.launch.py [params_file:=FILE] [record:=true] [bag:=DIR]
        [duration:=S] [composed:=true] [command_interface:=ros2_control]

The plant ends the run by exiting after its last step; the launch then shuts down the
other nodes, so the recorder closes its bag cleanly.  `composed:=true` starts the three
nodes as one process, the `ac_stack` executable, with the same params file; it ends the
run as the plant does.  The bag is named like rosbag2's default
(rosbag2_YYYY_MM_DD-HH_MM_SS) unless `bag:=` says otherwise.  A recorder that
exits with an error (an existing bag directory, a full disk) shuts the launch down, and
the launch exits non-zero: a run that is not recorded is not carried on.  Without ROS,
`ac_run` does the same.  `command_interface:=ros2_control` runs the controller on
ros2_control's conventions against ac_sim's real-time stand-in
(config/ros2_control/standin.yaml, read after the params file; separate processes only).
"""

import time

from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.conditions import IfCondition, UnlessCondition
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import (
    AndSubstitution,
    EqualsSubstitution,
    IfElseSubstitution,
    LaunchConfiguration,
    NotEqualsSubstitution,
    NotSubstitution,
    PathJoinSubstitution,
)
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import Parameter
from launch_ros.substitutions import FindPackageShare

from ac_viz.topics import VIEW_TOPICS
from launch import LaunchDescription


def default_bag_name(now=None) -> str:
    """rosbag2's default bag name: rosbag2_YYYY_MM_DD-HH_MM_SS, local time."""
    return time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S', time.localtime(now))


class ProcessFailed(RuntimeError):
    """Raised inside launch so that `ros2 launch` exits non-zero (launch returns 1 on an error)."""


def _fail(context, reason):
    raise ProcessFailed(reason)


def exit_handler(name: str, consequence: str, end_of_run: bool):
    """What the exit of `name` does: on an error, shut the launch down saying why, and fail it.

    A clean exit ends the launch only for the process that ends the run (the plant).
    """

    def on_exit(event, context):
        if event.returncode == 0:
            return (
                [EmitEvent(event=Shutdown(reason=f'{name} finished the run'))]
                if end_of_run
                else None
            )
        reason = f'{name} exited with code {event.returncode}: {consequence} (see its log above)'
        return [
            EmitEvent(event=Shutdown(reason=reason)),
            OpaqueFunction(function=_fail, args=[reason]),
        ]

    return on_exit


def composed_stacks(params_file, duration, composed, record):
    """`ac_stack` with and without duration:=, for composed:=true.

    No node name: `-r __node:=` would rename all three nodes.  The duration is a
    node-prefixed `-p` after the params file, so it reaches ac_sim only and wins.
    """
    common = dict(
        package='ac_adcbc',
        executable='ac_stack',
        output='screen',
        # The recorder must match before the loop starts (the stack's nodes match at once).
        arguments=['--wait-for-observers', IfElseSubstitution(record, '1', '0')],
    )
    return [
        Node(
            **common,
            parameters=[params_file, {'use_sim_time': True}],
            condition=IfCondition(AndSubstitution(composed, EqualsSubstitution(duration, ''))),
        ),
        Node(
            **common,
            parameters=[
                params_file,
                {'use_sim_time': True},
                Parameter('ac_sim:duration', duration, value_type=float),
            ],
            condition=IfCondition(AndSubstitution(composed, NotEqualsSubstitution(duration, ''))),
        ),
    ]


# long: one declaration of every launch argument and node, read top to bottom as a launch file is
def generate_launch_description():
    params_file = LaunchConfiguration('params_file')
    duration = LaunchConfiguration('duration')
    composed = LaunchConfiguration('composed')
    separate = NotSubstitution(composed)
    sim_time = {'use_sim_time': True}
    # command_interface:=ros2_control: the stand-in's file after the params file; otherwise
    # the params file again (reading it twice changes nothing).
    interface_file = IfElseSubstitution(
        EqualsSubstitution(LaunchConfiguration('command_interface'), 'ros2_control'),
        PathJoinSubstitution(
            [FindPackageShare('ac_adcbc'), 'config', 'ros2_control', 'standin.yaml']
        ),
        params_file,
    )
    # Recording: the plant holds the start until the recorder is matched on every step topic.
    observers = Parameter(
        'wait_for_observers',
        IfElseSubstitution(LaunchConfiguration('record'), '1', '0'),
        value_type=int,
    )
    # One plant or the other runs: duration:= given (it overrides the params file's) or not.
    sims = [
        Node(
            package='ac_adcbc',
            executable='ac_sim',
            name='ac_sim',
            output='screen',
            parameters=[params_file, interface_file, sim_time, observers],
            condition=IfCondition(AndSubstitution(separate, EqualsSubstitution(duration, ''))),
        ),
        Node(
            package='ac_adcbc',
            executable='ac_sim',
            name='ac_sim',
            output='screen',
            parameters=[params_file, interface_file, sim_time, {'duration': duration}, observers],
            condition=IfCondition(AndSubstitution(separate, NotEqualsSubstitution(duration, ''))),
        ),
    ]
    stacks = composed_stacks(params_file, duration, composed, LaunchConfiguration('record'))
    recorder = Node(
        package='ac_adcbc',
        executable='ac_record',
        name='ac_record',
        output='screen',
        arguments=['-o', LaunchConfiguration('bag'), *VIEW_TOPICS],  # the stack's and markers
        parameters=[sim_time],
        condition=IfCondition(LaunchConfiguration('record')),
    )
    # The crane in 3-D beside the loop, in either mode; nothing waits for it.  It draws the
    # view stream's stamps and has no timer: no sim time, so no /clock subscription.
    markers = Node(
        package='ac_adcbc',
        executable='ac_markers',
        name='ac_markers',
        output='screen',
    )
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                'params_file',
                default_value=PathJoinSubstitution(
                    [FindPackageShare('ac_adcbc'), 'config', 'sec52.yaml']
                ),
                description='ROS 2 params file for ac_sim, ac_trajectory and ac_controller',
            ),
            DeclareLaunchArgument(
                'record', default_value='false', description='record the run with ac_record'
            ),
            DeclareLaunchArgument(
                'bag',
                default_value=default_bag_name(),
                description='bag directory for record:=true (default: time-stamped, as rosbag2)',
            ),
            DeclareLaunchArgument(
                'duration',
                default_value='',
                description="simulated seconds to run (default: the params file's duration)",
            ),
            DeclareLaunchArgument(
                'composed',
                default_value='false',
                description='run the three nodes in one process (ac_stack) instead of three',
            ),
            DeclareLaunchArgument(
                'command_interface',
                default_value='ac',
                description='ac (lockstep protocol) or ros2_control (the controller on '
                "ros2_control's conventions against ac_sim's real-time stand-in)",
            ),
            recorder,
            markers,
            Node(
                package='ac_adcbc',
                executable='ac_trajectory',
                name='ac_trajectory',
                output='screen',
                parameters=[params_file, sim_time],
                condition=UnlessCondition(composed),
            ),
            Node(
                package='ac_adcbc',
                executable='ac_controller',
                name='ac_controller',
                output='screen',
                parameters=[params_file, interface_file, sim_time],
                condition=UnlessCondition(composed),
            ),
            *sims,
            *stacks,
            *[
                RegisterEventHandler(
                    OnProcessExit(
                        target_action=plant,
                        on_exit=exit_handler(name, 'the run did not complete', end_of_run=True),
                    )
                )
                for name, plant in [('ac_sim', sim) for sim in sims]
                + [('ac_stack', stack) for stack in stacks]
            ],
            RegisterEventHandler(
                OnProcessExit(
                    target_action=recorder,
                    on_exit=exit_handler('ac_record', 'the run is not recorded', end_of_run=False),
                )
            ),
        ]
    )
