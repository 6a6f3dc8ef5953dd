"""Speed figures of the stack, printed in one run (a benchmark, not a test).

    .venv/bin/python benchmarks/benchmark.py [--graph-seconds 5]

1. the ADCBC law, µs per call;
2. the offline 60 s Sec. 5.2 scenario, wall time;
3. the node graph, wall time per lockstep step: three nodes in one process, and three
   processes (this one hosts the plant);
4. a bare rclpy ping-pong across two processes with the same message type
   (sensor_msgs/JointState out and back, same QoS and executor), measured in the same
   run, and the ratio of the graph's step to one ping-pong round trip.
Targets (issue #2): law ≤ 10 µs, offline ≤ 1.5 s, graph ≤ 1.5 × ping-pong per step.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
import timeit
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from ac_common.domains import claim_domains  # noqa: E402

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
if not os.environ.get('ROS_DOMAIN_ID'):
    os.environ['ROS_DOMAIN_ID'] = str(claim_domains(1)[0])

from ac_common.parameter_spec import resolve  # noqa: E402
from ac_controller.adcbc import AdcbcLaw  # noqa: E402
from ac_controller.parameters import CONTROLLER_SPECS, build_law  # noqa: E402
from ac_experiment.graph import graph_environment, node_command  # noqa: E402
from ac_sim.closed_loop import Scenario, run_closed_loop  # noqa: E402
from ac_trajectory.cycloid import CycloidTrajectory  # noqa: E402

PONG = '''
import sys, rclpy
from sensor_msgs.msg import JointState
from ac_common.ros import LOOP_QOS, make_executor
rclpy.init()
node = rclpy.create_node("bench_pong")
pub = node.create_publisher(JointState, "/bench/pong", LOOP_QOS)
node.create_subscription(JointState, "/bench/ping", pub.publish, LOOP_QOS)
ex = make_executor(); ex.add_node(node)
try:
    while rclpy.ok():
        ex.spin_once(timeout_sec=0.1)
except (KeyboardInterrupt, Exception):
    pass
'''


def law_us_per_call(law, repeat: int = 20000) -> float:
    ref = CycloidTrajectory().sample(12.3)
    # A state of the Sec. 5.2 run: inside the bound, off the reference.
    q = (ref.position[0] + 0.004, ref.position[1] - 0.003)
    dq = (ref.velocity[0] + 0.001, ref.velocity[1] - 0.002)
    alpha = (0.2, 0.3, 0.1)
    best = min(timeit.repeat(lambda: law(12.3, q, dq, ref, alpha), number=repeat, repeat=5))
    return best / repeat * 1e6


def offline_seconds() -> float:
    t0 = time.perf_counter()
    run_closed_loop(Scenario(), AdcbcLaw())
    return time.perf_counter() - t0


def spin_until(ex, cond, timeout):
    deadline = time.monotonic() + timeout
    while not cond() and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    return cond()


def graph_step_us(seconds: float, separate_processes: bool) -> float:
    import rclpy
    from rclpy.parameter import Parameter
    from ac_common.ros import make_executor
    from ac_controller.controller_node import ControllerNode
    from ac_sim.sim_node import CraneSimNode
    from ac_trajectory.trajectory_node import TrajectoryNode

    peers = []
    context = rclpy.Context()
    rclpy.init(context=context)
    ex = make_executor_for(context)
    try:
        if separate_processes:
            env = graph_environment()
            peers = [subprocess.Popen(node_command(n), env=env, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL) for n in ('ac_trajectory', 'ac_controller')]
        sim = CraneSimNode(context=context, parameter_overrides=[Parameter('duration', value=seconds)])
        ex.add_node(sim)
        if not separate_processes:
            ex.add_node(TrajectoryNode(context=context))
            ex.add_node(ControllerNode(context=context))
        spin_until(ex, lambda: sim.step_index > 0, 60.0)
        t0, k0 = time.perf_counter(), sim.step_index
        spin_until(ex, lambda: sim.finished, 10 * seconds + 60)
        per_step = (time.perf_counter() - t0) / (sim.step_index - k0)
        return per_step * 1e6
    finally:
        for node in list(ex.get_nodes()):
            node.destroy_node()
        rclpy.try_shutdown(context=context)
        for p in peers:
            p.send_signal(signal.SIGINT)
            p.wait(timeout=30)


def make_executor_for(context):
    from rclpy.experimental import EventsExecutor
    return EventsExecutor(context=context)


def ping_pong_us(round_trips: int) -> float:
    import rclpy
    from sensor_msgs.msg import JointState
    from ac_common.ros import LOOP_QOS

    pong = subprocess.Popen([sys.executable, '-c', PONG], env=graph_environment())
    context = rclpy.Context()
    rclpy.init(context=context)
    ex = make_executor_for(context)
    try:
        node = rclpy.create_node('bench_ping', context=context)
        ex.add_node(node)
        pub = node.create_publisher(JointState, '/bench/ping', LOOP_QOS)
        count = [0]
        msg = JointState()
        msg.name = ['main_boom_joint', 'aux_boom_joint']
        msg.position, msg.velocity, msg.effort = [0.1, 2.0], [0.0, 0.0], [0.0, 0.0]

        def on_pong(m):
            count[0] += 1
            pub.publish(m)
        node.create_subscription(JointState, '/bench/pong', on_pong, LOOP_QOS)
        # Wait for both directions to match, then warm up.
        spin_until(ex, lambda: pub.get_subscription_count() > 0 and node.count_publishers('/bench/pong') > 0, 60)
        pub.publish(msg)
        spin_until(ex, lambda: count[0] >= 200, 60)
        c0, t0 = count[0], time.perf_counter()
        spin_until(ex, lambda: count[0] >= c0 + round_trips, 600)
        return (time.perf_counter() - t0) / (count[0] - c0) * 1e6
    finally:
        for n in list(ex.get_nodes()):
            n.destroy_node()
        rclpy.try_shutdown(context=context)
        pong.send_signal(signal.SIGINT)
        pong.wait(timeout=30)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--graph-seconds', type=float, default=5.0,
                        help='simulated seconds per node-graph measurement (1 kHz steps)')
    args = parser.parse_args()
    steps = int(args.graph_seconds * 1000)

    law = law_us_per_call(AdcbcLaw())
    print(f'control law (ADCBC alone):      {law:8.2f} µs per call        (target ≤ 10)')
    guarded = law_us_per_call(build_law(resolve(CONTROLLER_SPECS, {})))
    print(f'control law as the node runs it:{guarded:8.2f} µs per call        (with the safety layer)')
    offline = offline_seconds()
    print(f'offline 60 s scenario:          {offline:8.2f} s wall           (target ≤ 1.5)')
    in_process = graph_step_us(args.graph_seconds, separate_processes=False)
    print(f'node graph, one process:        {in_process:8.1f} µs per step  → 60 s in {in_process * 0.06:5.1f} s')
    across = graph_step_us(args.graph_seconds, separate_processes=True)
    print(f'node graph, three processes:    {across:8.1f} µs per step  → 60 s in {across * 0.06:5.1f} s'
          f'  (target ≤ 15 s)')
    ping = ping_pong_us(steps)
    print(f'bare ping-pong, two processes:  {ping:8.1f} µs per round trip')
    print(f'graph step / ping-pong:         {across / ping:8.2f} ×                (target ≤ 1.5)')


if __name__ == '__main__':
    main()
