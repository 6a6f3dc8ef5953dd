"""What one delivery of each lockstep message costs, in CPU time (a benchmark, not a test).

    .venv/bin/python benchmarks/delivery_costs.py [--messages 3000] [--rate 1000]

For each message the loop sends per step, built as the node builds it, this process
publishes it at `--rate` per second (sleep-paced, as a loop waiting on its peer would) with
the loop's QoS to one subscriber process that spins an EventsExecutor with spin_once, as
the nodes do.  Printed per message: the publisher's CPU for building and publish() (its
thread), and the subscriber process's CPU (every thread: DDS receive, take, deserialise,
callback), less that process's CPU while idle for as long.  /clock is measured twice:
to a plain subscription (the trajectory's) and to a node with use_sim_time (rclpy's
TimeSource subscription, which every stack node and the recorder have).  The messages with
no subscriber in the benchmark graph (/ac/plant_truth, /ac/controller_state) are measured
without one: building and publish() only.  The figures depend on the machine's load.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from ac_common.domains import claim_domains  # noqa: E402

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
if not os.environ.get('ROS_DOMAIN_ID'):
    os.environ['ROS_DOMAIN_ID'] = str(claim_domains(1)[0])

from ac_experiment.graph import graph_environment  # noqa: E402

SUBSCRIBER = '''
import sys, rclpy
from rclpy.parameter import Parameter
from ac_bag.msgdef import message_class
from ac_ros.qos import LOOP_QOS
from ac_ros.node_runner import make_executor
topic, type_name, sim_time = sys.argv[1], sys.argv[2], sys.argv[3] == '1'
rclpy.init()
overrides = [Parameter('use_sim_time', value=True)] if sim_time else []
node = rclpy.create_node('delivery_sink', parameter_overrides=overrides)
if not sim_time:
    node.create_subscription(message_class(type_name), topic, lambda m: None, LOOP_QOS)
ex = make_executor(); ex.add_node(node)
try:
    while rclpy.ok():
        ex.spin_once(timeout_sec=0.1)
except BaseException:
    pass
'''
TICK = os.sysconf('SC_CLK_TCK')
CLOCK = 'rosgraph_msgs/msg/Clock'
JOINT_STATE = 'sensor_msgs/msg/JointState'
TRAJECTORY = 'trajectory_msgs/msg/JointTrajectory'
ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'


def process_cpu(pid: int) -> float:
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def builders():
    """(label, topic, type name, a function building the next message, readers)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from ac_common.interface import JOINT_NAMES
    from ac_common.stamps import ns_to_stamp
    from ac_controller.state_fields import STATE_KEYS
    from ac_trajectory.cycloid import CycloidTrajectory

    trajectory = CycloidTrajectory()

    def clock(k):
        msg = Clock()
        ns_to_stamp(k * 1_000_000, msg.clock)
        return msg

    def joint_state(k):
        msg = JointState(name=list(JOINT_NAMES))
        ns_to_stamp(k * 1_000_000, msg.header.stamp)
        msg.position, msg.velocity, msg.effort = [0.1, 2.0], [0.01, 0.02], [1.5e5, 2.0e3]
        return msg

    def reference(k):
        sample = trajectory.sample(k * 1e-3)
        msg = JointTrajectory(joint_names=list(JOINT_NAMES))
        ns_to_stamp(k * 1_000_000, msg.header.stamp)
        msg.points = [
            JointTrajectoryPoint(
                positions=sample.position,
                velocities=sample.velocity,
                accelerations=sample.acceleration,
            )
        ]
        return msg

    def array(keys, k):
        status = DiagnosticStatus(
            name='x',
            hardware_id='crane',
            values=[KeyValue(key=key, value=repr(k * 1.000001 + i)) for i, key in enumerate(keys)],
        )
        msg = DiagnosticArray(status=[status])
        ns_to_stamp(k * 1_000_000, msg.header.stamp)
        return msg

    truth = [f'truth_{i}' for i in range(8)]
    return [
        ('/clock to a subscription', '/clock', CLOCK, clock, 'plain'),
        ('/clock to a use_sim_time node', '/clock', CLOCK, clock, 'sim_time'),
        ('/joint_states', '/joint_states', JOINT_STATE, joint_state, 'plain'),
        ('/ac/effort_command', '/ac/effort_command', JOINT_STATE, joint_state, 'plain'),
        ('/ac/reference', '/ac/reference', TRAJECTORY, reference, 'plain'),
        ('/ac/plant_truth (8 values)', '/ac/plant_truth', ARRAY, lambda k: array(truth, k), None),
        (
            f'/ac/controller_state ({len(STATE_KEYS)} values)',
            '/ac/controller_state',
            ARRAY,
            lambda k: array(STATE_KEYS, k),
            None,
        ),
    ]


def measure(node, label, topic, type_name, build, readers, messages, rate):
    """(publisher µs per message, subscriber µs per message or nan)."""
    from ac_bag.msgdef import message_class
    from ac_ros.qos import LOOP_QOS

    sink = None
    if readers is not None:
        sink = subprocess.Popen(
            [
                sys.executable,
                '-c',
                SUBSCRIBER,
                topic,
                type_name,
                '1' if readers == 'sim_time' else '0',
            ],
            env=graph_environment(),
        )
    pub = node.create_publisher(message_class(type_name), topic, LOOP_QOS)
    try:
        if sink is not None:
            deadline = time.monotonic() + 30.0
            while pub.get_subscription_count() < 1:
                if time.monotonic() > deadline:
                    raise RuntimeError(f'no subscriber on {topic} within 30 s')
                time.sleep(0.01)  # matching runs on DDS threads
            time.sleep(1.0)  # let the subscriber settle before its idle CPU is taken
            idle0 = process_cpu(sink.pid)
            time.sleep(messages / rate)
            idle = process_cpu(sink.pid) - idle0
            busy0 = process_cpu(sink.pid)
        spent, start = 0.0, time.monotonic()
        for k in range(messages):
            wait = start + k / rate - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            t0 = time.thread_time()
            pub.publish(build(k))
            spent += time.thread_time() - t0
        if sink is None:
            return spent / messages * 1e6, math.nan
        time.sleep(0.5)  # the last deliveries
        busy = process_cpu(sink.pid) - busy0
        return spent / messages * 1e6, (busy - idle) / messages * 1e6
    finally:
        node.destroy_publisher(pub)
        if sink is not None:
            sink.send_signal(signal.SIGINT)
            sink.wait(timeout=30)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--messages', type=int, default=3000, help='messages per delivery')
    parser.add_argument('--rate', type=float, default=1000.0, help='messages per second')
    args = parser.parse_args()
    import rclpy

    rclpy.init()
    node = rclpy.create_node('delivery_source')
    try:
        print(f'{"delivery":40s} {"publisher":>10s} {"subscriber":>11s}  (CPU µs per message)')
        for label, topic, type_name, build, readers in builders():
            pub_us, sub_us = measure(
                node, label, topic, type_name, build, readers, args.messages, args.rate
            )
            sub = 'no reader' if math.isnan(sub_us) else f'{sub_us:8.1f}'
            print(f'{label:40s} {pub_us:10.1f} {sub:>11s}', flush=True)
        print(f'load average at the end: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores')
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
