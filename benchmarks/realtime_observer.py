"""Real-time figures of the node graph under two disturbances (a benchmark, not a test).

    .venv/bin/python benchmarks/realtime_observer.py [--seconds 5]

Three node processes in real-time mode (dt = 1 ms, command_timeout = 50 ms) and this
process as the observer of the plant's /diagnostics:
1. an extra, slow observer of /ac/controller_state (a process whose callback takes 2 ms)
   joins after 11 s, when a deep history would hold 10 000 samples: watchdog engagements
   and the largest command latency over the next `--seconds`;
2. the controller is SIGKILLed and restarted: how far its first answer is behind the
   newest state this process has seen when the answer arrives.
"""

from __future__ import annotations

import argparse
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

from ac_experiment.graph import graph_environment, node_command  # noqa: E402

SLOW_OBSERVER = '''
import time, rclpy
from std_msgs.msg import Float64MultiArray
from ac_ros.qos import LOOP_QOS
from ac_ros.node_runner import make_executor
rclpy.init()
node = rclpy.create_node("bench_slow_observer")
node.create_subscription(
    Float64MultiArray, "/ac/controller_state", lambda m: time.sleep(0.002), LOOP_QOS)
ex = make_executor(); ex.add_node(node)
try:
    while rclpy.ok():
        ex.spin_once(timeout_sec=0.1)
except (KeyboardInterrupt, Exception):
    pass
'''
OVERRIDES = {'ac_sim': {'mode': 'realtime', 'duration': 120.0}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=5.0)
    seconds = parser.parse_args().seconds

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState

    from ac_common.stamps import stamp_to_ns
    from ac_ros.node_runner import make_executor
    from ac_ros.qos import DIAGNOSTICS_QOS, LOOP_QOS

    env = graph_environment()
    procs = {
        n: subprocess.Popen(
            node_command(n, overrides=OVERRIDES.get(n)),
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        for n in ('ac_trajectory', 'ac_controller', 'ac_sim')
    }
    rclpy.init()
    node = rclpy.create_node('bench_realtime_probe')
    plant, states, commands = [], [], []
    node.create_subscription(
        DiagnosticArray,
        '/diagnostics',
        lambda m: plant.extend(
            {kv.key: kv.value for kv in s.values} for s in m.status if s.name == 'ac_sim: plant'
        ),
        DIAGNOSTICS_QOS,
    )
    node.create_subscription(
        JointState, '/joint_states', lambda m: states.append(stamp_to_ns(m.header.stamp)), LOOP_QOS
    )
    node.create_subscription(
        JointState,
        '/ac/effort_command',
        lambda m: commands.append((stamp_to_ns(m.header.stamp), states[-1] if states else 0)),
        LOOP_QOS,
    )
    ex = make_executor()
    ex.add_node(node)

    def spin(cond, timeout):
        deadline = time.monotonic() + timeout
        while not cond() and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        return cond()

    try:
        spin(lambda: plant and int(plant[-1]['step']) >= 11000, 120)
        before = int(plant[-1]['watchdog_engagements'])
        reports = len(plant)
        procs['observer'] = subprocess.Popen([sys.executable, '-c', SLOW_OBSERVER], env=env)
        spin(lambda: False, seconds)
        latency = [p['command_latency_max_us'] for p in plant[reports:]]
        print(
            'slow late observer of /ac/controller_state: '
            f'{int(plant[-1]["watchdog_engagements"]) - before} '
            f'watchdog engagements in {seconds:g} s; '
            f'command latency max per second [µs]: {", ".join(latency)}'
        )

        procs['ac_controller'].send_signal(signal.SIGKILL)
        procs['ac_controller'].wait()
        answered = len(commands)
        procs['ac_controller'] = subprocess.Popen(
            node_command('ac_controller'),
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        spin(lambda: len(commands) > answered, 60)
        stamp, newest = commands[answered]
        print(
            f'restarted controller: first answer {(newest - stamp) / 1e6:.1f} ms '
            'behind the newest state'
        )
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for p in procs.values():
            p.send_signal(signal.SIGINT)
        for p in procs.values():
            p.wait(timeout=30)


if __name__ == '__main__':
    main()
