"""Messages of every stack type and exact CDR bytes for the ac_bag tests.

The shared test/conftest.py sets ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE and
PYTHONPATH in os.environ, so subprocesses inherit them; waiting is its `spin` fixture
(`spin_until`).
"""

import functools
import os
from pathlib import Path
from typing import Callable, Dict, List

from rosbag2_samples import rosbag2_samples

from ac_common.interface import JOINT_NAMES, STACK_TOPICS

REPO = Path(__file__).resolve().parents[2]


def __getattr__(name):
    # SAMPLES is looked up when a test module imports it: a missing copy fails the
    # modules that use the samples (an error at collection, never a skip), not the others.
    if name == 'SAMPLES':
        return rosbag2_samples()
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')


def subprocess_env():
    """Environment for ac_record/ac_replay subprocesses (unbuffered, so logs are complete)."""
    return dict(os.environ, PYTHONUNBUFFERED='1')


def stack_messages(n: int) -> Dict[str, List[object]]:
    """`n` distinct messages for every topic of STACK_TOPICS (values depend on the index)."""
    from builtin_interfaces.msg import Duration, Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    def stamp(i):
        return Time(sec=i // 1000, nanosec=(i % 1000) * 1_000_000)

    def joint_state(i, scale):
        return JointState(
            name=list(JOINT_NAMES),
            position=[scale * i, -0.5 * i],
            velocity=[0.25 * i, 1.0],
            effort=[float(i), 2.0 * i],
        )

    def fill_header(msg, i):
        msg.header.stamp = stamp(i)
        msg.header.frame_id = 'base'
        return msg

    def trajectory(i):
        msg = JointTrajectory(joint_names=list(JOINT_NAMES))
        fill_header(msg, i)
        msg.points = [
            JointTrajectoryPoint(
                positions=[0.1 * i, 0.2 * i],
                velocities=[1.0, 2.0],
                accelerations=[0.0, -1.0],
                time_from_start=Duration(sec=k, nanosec=i),
            )
            for k in range(3)
        ]
        return msg

    def diagnostics(i):
        msg = DiagnosticArray(
            status=[
                DiagnosticStatus(
                    level=DiagnosticStatus.OK,
                    name='ac_controller/state',
                    message=f'step {i}',
                    hardware_id='crane',
                    values=[KeyValue(key='e', value=repr(0.5 * i))],
                )
            ]
        )
        return fill_header(msg, i)

    def named_array(i):  # the stack's named arrays: the stamp fields, then the values
        dim = MultiArrayDimension(label='stamp_sec,stamp_nanosec,e', size=3, stride=3)
        msg = Float64MultiArray(data=[float(i // 1000), float(i % 1000 * 1_000_000), 0.5 * i])
        msg.layout.dim = [dim]
        return msg

    makers: Dict[str, Callable[[int], object]] = {
        'std_msgs/msg/Float64MultiArray': named_array,
        'std_msgs/msg/String': lambda i: String(data=f'fields {i}'),
        'rosgraph_msgs/msg/Clock': lambda i: Clock(clock=stamp(i)),
        'sensor_msgs/msg/JointState': lambda i: fill_header(joint_state(i, 1.5), i),
        'trajectory_msgs/msg/JointTrajectory': trajectory,
        'diagnostic_msgs/msg/DiagnosticArray': diagnostics,
    }
    return {topic: [makers[t](i) for i in range(n)] for topic, t in STACK_TOPICS.items()}


@functools.lru_cache(maxsize=1)
def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def cdr(msg) -> bytes:
    """Exact CDR bytes of an rclpy message, serialized by rosbags.

    rclpy's serialize_message appends stray bytes for some types (76 for JointTrajectory)
    and leaves padding uninitialised; a bag must hold the bytes a DDS reader would get.
    """
    import array

    import numpy as np

    store = _typestore()

    def name_of(m):
        return f'{type(m).__module__.split(".")[0]}/msg/{type(m).__name__}'

    def convert(m):
        fields = {}
        for field, field_type in m.get_fields_and_field_types().items():
            value = getattr(m, field)
            if field_type in ('byte', 'octet'):  # rclpy gives bytes of length 1, rosbags an int
                value = value[0]
            elif hasattr(value, 'get_fields_and_field_types'):
                value = convert(value)
            elif isinstance(value, (array.array, np.ndarray)):
                value = np.array(value)
            elif (
                isinstance(value, list)
                and value
                and hasattr(value[0], 'get_fields_and_field_types')
            ):
                value = [convert(v) for v in value]
            fields[field] = value
        return store.types[name_of(m)](**fields)

    return bytes(store.serialize_cdr(convert(msg), name_of(msg)))


def reporting_source(context, name: str):
    """(node, a /joint_states publisher, the recorder's /diagnostics statuses as they come)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState

    from ac_bag.record_node import DIAGNOSTICS_STATUS
    from ac_common.interface import JOINT_STATES_TOPIC
    from ac_ros.qos import DIAGNOSTICS_QOS, LOOP_QOS

    node = rclpy.create_node(name, context=context)
    reports: List = []
    node.create_subscription(
        DiagnosticArray,
        '/diagnostics',
        lambda m: reports.extend(s for s in m.status if s.name == DIAGNOSTICS_STATUS),
        DIAGNOSTICS_QOS,
    )
    return node, node.create_publisher(JointState, JOINT_STATES_TOPIC, LOOP_QOS), reports


def stop_and_check_log(proc, log: Path, bag: Path, cause: str, code: int) -> str:
    """SIGINT to the recorder; its exit `code`, no traceback, and an ERROR naming `bag` and
    `cause` in its log, whose text is returned.
    """
    import signal

    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=30) == code, log.read_text()
    text = log.read_text()
    assert 'Traceback' not in text, text
    assert any(
        '[ERROR]' in line and str(bag) in line and cause in line for line in text.splitlines()
    ), text
    return text
