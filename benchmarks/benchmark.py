"""Speed figures of the stack, printed in one run (a benchmark, not a test).

    .venv/bin/python benchmarks/benchmark.py [--graph-seconds 5] [--only FIGURE ...] [--json PATH]
        [--analysis-bag DIR]

1. law: the ADCBC law, µs per call;
2. offline: the offline 60 s Sec. 5.2 scenario, wall time;
3. graph: the node graph, wall time per lockstep step: three nodes in one process, and
   three processes (this one hosts the plant); a bare rclpy ping-pong across two
   processes with the same message type (sensor_msgs/JointState out and back, same QoS
   and executor), measured in the same run, and the ratio of the graph's step to one
   ping-pong round trip;
   composed: the graph composed in one process, the real `ac_stack` executable, wall
   time per lockstep step as it reports it (a --graph-seconds run, scaled to 60 s);
4. recorder: `ac_record` as a process, fed the lockstep rate (3000 steps/s × 5 stack
   messages = 15000 msg/s) by a busy loop on five topics: the rate reached, and losses;
5. realtime: `ac_sim` in realtime mode (dt = 10 ms) held by a stand-in controller in this
   process: steps taken (and scheduled, dropped ones included) per wall-clock step; and
   the three node processes in realtime mode at 1 kHz: the plant's step jitter (p50, p99,
   max) and command latency (mean, p99) from its /diagnostics, unloaded and then under a
   CPU hog (one busy process per core), each on the same graph in the same run, with the
   default scheduling and with `realtime_priority` (SCHED_FIFO) where the OS allows it;
6. replay: `ac_replay --rate 4` of a 2 s bag: the received span against the recorded
   span / rate.
7. batch: the batch simulator (benchmarks/batch_benchmark.py): 1000 scenarios × 60 s at
   1 kHz on 2 threads with every effect off (sec52_class.yaml) and on
   (realistic_crane.yaml), table build and simulation apart, ms per scenario per thread;
   the speed-up from 1 to 2 single-thread workers of a `dask scheduler` / `dask worker`
   cluster on 127.0.0.1 on the same chunks, and 1 worker against the same chunks in
   process on one thread.  Goals: ≤ 10 s (effects off), ≥ 1.8×, ≤ 10 %.
8. help: `--help` of every program (console script), each in a fresh interpreter as its
   console script calls it: the slowest wall time (goal ≤ 1 s), and each program's;
9. live: `ac_stack` alone, with `ac_markers` beside it, and with `ac_markers`,
   `ac_foxglove` and a WebSocket client subscribed to every channel: µs per step (the
   median of 3 alternating runs each), the ratios to the stack alone, and the observers'
   CPU time per step (less at the mercy of the machine's other load).  Goals: ≤ 1.10.
10. analysis: `ac_analyze --regression` of the 60 s Sec. 5.2 bag (recorded first through
    the composed graph, or the one `--analysis-bag DIR` names), as a child process: wall
    seconds and peak RSS, then again with the comparison figure (PNG and SVG).  Goals:
    ≤ 3 s and ≤ 300 MB; the figure ≤ 3 s.
11. realtime_sec52: the Sec. 5.2 scenario in real time through the node graph with two CPU
    hogs beside it, at 1 kHz and at 100 Hz (`benchmarks/realtime_sec52.py`): max |e|/ϑ, the
    watchdog's share of the steps, the oldest accepted command, commands too old.
12. waits (benchmarks/user_waits.py): the README's first command (its second run; with
    --fresh-clone also a fresh clone's first run, set-up included), the three processes and
    the composed stack each recorded by `ac_record` (an independent observer) against the
    bare ping-pong measured just before them, `ac_certify` of 200 scenarios with its 3
    worst re-run through the graph, and a CI-like check: the two tests that once failed
    on wall-clock limits pass with two CPU hogs beside them.  Goals: first command ≤ 120 s
    (≤ 360 s fresh), three processes ≤ 1.4 × ping-pong, composed ≤ 0.8 ×, certify ≤ 120 s.
Targets: the law as the node runs it ≤ 3 µs, offline ≤ 0.1 s, three processes ≤ 1.2 ×
ping-pong per step (60 s in ≤ 20 s), nodes in one process and composed ≤ 150 µs per step
(60 s in ≤ 9 s), recorder
≥ 0.9 × 15000 msg/s with nothing lost, realtime 0.7–1.3 steps per wall step and at
1 kHz, unloaded, jitter p99 ≤ 200 µs and latency p99 ≤ 1 ms, replay pacing error ≤ 10 %.
The tests assert only behaviour (nothing lost, order, the watchdog, pacing at all);
these rates depend on the machine's load, so they are measured here.
--json writes the figures, their targets and the machine's load to PATH (the README's
speed table is generated from docs/results/benchmark.json by scripts/update_readme.py).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import re
import signal
import subprocess
import sys
import tempfile
import time
import timeit
from pathlib import Path
from typing import Any, Dict, Optional, Tuple

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'benchmarks'))  # user_waits

from ac_common.domains import claim_domains  # noqa: E402

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
if not os.environ.get('ROS_DOMAIN_ID'):
    os.environ['ROS_DOMAIN_ID'] = str(claim_domains(1)[0])

from ac_common.crane_model import NOMINAL_PARAMETERS  # noqa: E402
from ac_common.interface import JOINT_NAMES  # noqa: E402
from ac_common.parameter_spec import resolve  # noqa: E402
from ac_controller.adcbc import AdcbcLaw  # noqa: E402
from ac_controller.parameters import CONTROLLER_SPECS, build_law  # noqa: E402
from ac_experiment.graph import graph_environment, node_command, stack_command  # noqa: E402
from ac_loop.closed_loop import Scenario, run_closed_loop  # noqa: E402
from ac_sim.plant_guard import safe_effort  # noqa: E402
from ac_trajectory.cycloid import CycloidTrajectory  # noqa: E402

PONG = '''
import sys, rclpy
from sensor_msgs.msg import JointState
from ac_ros.qos import LOOP_QOS
from ac_ros.node_runner import make_executor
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
            peers = [
                subprocess.Popen(
                    node_command(n), env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
                )
                for n in ('ac_trajectory', 'ac_controller')
            ]
        sim = CraneSimNode(
            context=context, parameter_overrides=[Parameter('duration', value=seconds)]
        )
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


# What ac_stack logs at its end: '5000 steps in 2.10 s of wall time (420 µs per step)'.
STACK_TIMING = re.compile(r'(\d+) steps in ([0-9.]+) s of wall time')


def composed_step_us(seconds: float) -> float:
    """µs per lockstep step of the real `ac_stack` process, from the timing it logs."""
    cmd = stack_command(overrides={'ac_sim': {'duration': seconds}})
    done = subprocess.run(
        cmd, env=graph_environment(), capture_output=True, text=True, timeout=60 + 10 * seconds
    )
    found = STACK_TIMING.findall(done.stdout + done.stderr)
    if done.returncode != 0 or not found:
        raise RuntimeError(f'ac_stack exited {done.returncode} without its timing: {done.stderr}')
    steps, wall = found[-1]
    return float(wall) / int(steps) * 1e6


def _stack_timing_us(done: subprocess.CompletedProcess) -> float:
    found = STACK_TIMING.findall(done.stdout + done.stderr)
    if done.returncode != 0 or not found:
        raise RuntimeError(f'ac_stack exited {done.returncode} without its timing: {done.stderr}')
    steps, wall = found[-1]
    return float(wall) / int(steps) * 1e6


def _watch_live_view(port_log: Path, stop) -> None:
    """A Foxglove client subscribed to every channel the live view advertises, until `stop`."""
    from websockets.sync.client import connect

    deadline = time.monotonic() + 60
    port = None
    while port is None and time.monotonic() < deadline and not stop.is_set():
        found = re.search(
            r'ws://127\.0\.0\.1:(\d+)', port_log.read_text() if port_log.exists() else ''
        )
        port = int(found.group(1)) if found else time.sleep(0.05)
    if port is None:
        return
    with connect(f'ws://127.0.0.1:{port}', subprotocols=['foxglove.sdk.v1']) as ws:
        subscribed = set()
        while not stop.is_set():
            try:
                frame = ws.recv(timeout=0.1)
            except TimeoutError:
                continue
            except Exception:  # the live view stopped
                return
            if isinstance(frame, str) and '"advertise"' in frame:
                channels = [c['id'] for c in json.loads(frame)['channels']]
                new = [c for c in channels if c not in subscribed]
                subscribed.update(new)
                subs = [{'id': c, 'channelId': c} for c in new]
                ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far (/proc/<pid>/stat)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


MATCH_HOLD_SEC = 8.0  # discovery of a new peer takes up to ~3.5 s here


def _wait_for_nodes(names, deadline_sec: float) -> None:
    """Until every node of `names` is in the ROS graph, or the deadline."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node('bench_graph_watch', context=context)
        deadline = time.monotonic() + deadline_sec
        while not set(names) <= set(node.get_node_names()) and time.monotonic() < deadline:
            time.sleep(0.05)  # the graph cache fills from DDS discovery meanwhile
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def _stack_with_observers_us(seconds: float, observers, client: bool) -> Tuple[float, float]:
    """µs per lockstep step of `ac_stack` beside these observers; their CPU µs per step.

    The stack starts once the observers' nodes are in the graph, then holds its start for
    MATCH_HOLD_SEC (the viewers take the view stream and count as no observer), long
    enough for them to match; with `client`, a WebSocket client is subscribed to every
    channel the live view advertises.
    """
    import threading

    from ac_experiment.graph import GraphSpec, observer_command

    env = graph_environment()
    timeout = 120 + 10 * seconds
    command = stack_command(
        overrides={'ac_sim': {'duration': seconds, 'observer_wait_timeout': MATCH_HOLD_SEC}},
        wait_for_observers=1 if observers else 0,
    )
    if not observers:
        done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=timeout)
        return _stack_timing_us(done), 0.0
    with tempfile.TemporaryDirectory() as tmp:
        spec = GraphSpec(observer_args={'ac_foxglove': ['--port', '0']})
        logs = [open(Path(tmp) / f'{name}.log', 'w') for name in observers]
        procs = [
            subprocess.Popen(
                observer_command(spec, name), env=env, stdout=log, stderr=subprocess.STDOUT
            )
            for name, log in zip(observers, logs)
        ]
        stop = threading.Event()
        watcher = threading.Thread(
            target=_watch_live_view, args=(Path(tmp) / 'ac_foxglove.log', stop), daemon=True
        )
        if client:
            watcher.start()
        try:
            _wait_for_nodes(list(observers), deadline_sec=60.0)
            started = [_cpu_seconds(p.pid) for p in procs]
            done = subprocess.run(
                command, env=env, capture_output=True, text=True, timeout=timeout
            )
            cpu = sum(_cpu_seconds(p.pid) - c for p, c in zip(procs, started))
        finally:
            stop.set()
            if client:
                watcher.join(timeout=10)
            for p in procs:
                p.send_signal(signal.SIGINT)
                p.wait(timeout=30)
            for log in logs:
                log.close()
    steps = int(STACK_TIMING.findall(done.stdout + done.stderr)[-1][0])
    return _stack_timing_us(done), cpu / steps * 1e6


# (key, observer processes, WebSocket client) of each live-view condition.
LIVE_CONDITIONS = (
    ('plain', (), False),
    ('markers', ('ac_markers',), False),
    ('live', ('ac_markers', 'ac_foxglove'), True),
)


def live_view_slowdown(seconds: float = 5.0, repeats: int = 3) -> Dict[str, float]:
    """µs per lockstep step of `ac_stack` alone, with `ac_markers`, and with the live view.

    Live: `ac_markers` and `ac_foxglove` as processes beside the stack (which waits for
    an observer to be matched) and a WebSocket client subscribed to every channel.  The
    conditions alternate, `repeats` times each; the figure of each is its median.  The
    observers' CPU time per step is less at the mercy of the machine's other load.
    Goals: ≤ 1.10 each (live viewing slows the loop by at most 10 %).
    """
    runs: Dict[str, list] = {key: [] for key, _o, _c in LIVE_CONDITIONS}
    cpu: Dict[str, list] = {key: [] for key, _o, _c in LIVE_CONDITIONS}
    for _ in range(repeats):
        for key, observers, client in LIVE_CONDITIONS:
            step_us, cpu_us = _stack_with_observers_us(seconds, observers, client)
            runs[key].append(step_us)
            cpu[key].append(cpu_us)
    figures: Dict[str, Any] = {f'{key}_us': sorted(v)[len(v) // 2] for key, v in runs.items()}
    for key in ('markers', 'live'):
        figures[f'{key}_observer_cpu_us'] = sorted(cpu[key])[len(cpu[key]) // 2]
    figures.update({f'{key}_runs_us': v for key, v in runs.items()})
    figures['markers_ratio'] = figures['markers_us'] / figures['plain_us']
    figures['ratio'] = figures['live_us'] / figures['plain_us']
    return figures


def make_executor_for(context):
    from rclpy.experimental import EventsExecutor

    return EventsExecutor(context=context)


def ping_pong_us(round_trips: int) -> float:
    import rclpy
    from sensor_msgs.msg import JointState

    from ac_ros.qos import LOOP_QOS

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
        spin_until(
            ex,
            lambda: pub.get_subscription_count() > 0 and node.count_publishers('/bench/pong') > 0,
            60,
        )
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


LOCKSTEP_MSG_RATE = 15000.0  # 3000 steps/s × 5 stack messages per step
RECORD_TOPICS = [f'/bench/record_{k}' for k in range(5)]
RT_DT = 0.01  # realtime step of the figure (and of the realtime tests)
HOLD_DAMPING = (6e6, 1.1e5)  # the stand-in controller brakes the joints
REPLAY_STEP_NS = 20_000_000  # 20 ms between recorded messages
REPLAY_MESSAGES = 100  # the bag spans 1.98 s
REPLAY_RATE = 4.0


def _joint_state():
    from sensor_msgs.msg import JointState

    return JointState(
        name=list(JOINT_NAMES), position=[1.0, 2.0], velocity=[0.1, 0.2], effort=[3.0, 4.0]
    )


def _start_recorder(bag_dir: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, '-m', 'ac_bag.record_node', '-o', str(bag_dir), *RECORD_TOPICS],
        env=graph_environment(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def _publish_paced(publishers, msg, rate: float, seconds: float) -> float:
    """Publish round-robin at `rate` from a busy loop; returns the rate reached [msg/s]."""
    total = int(rate * seconds)
    start = time.monotonic()
    for i in range(total):
        while time.monotonic() < start + i / rate:
            pass  # a busy loop, as a lockstep loop would publish
        msg.header.stamp.sec = i
        publishers[i % len(publishers)].publish(msg)
    return total / (time.monotonic() - start)


def recorder_rate(seconds: float = 2.0):
    """(msg/s reached, messages published, messages in the bag) of ac_record.

    At the lockstep rate.
    """
    import rclpy
    import yaml
    from rclpy.duration import Duration
    from sensor_msgs.msg import JointState

    from ac_ros.qos import LOOP_QOS

    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / 'bag'
        proc = _start_recorder(bag)
        context = rclpy.Context()
        rclpy.init(context=context)
        try:
            node = rclpy.create_node('bench_record_source', context=context)
            publishers = [node.create_publisher(JointState, t, LOOP_QOS) for t in RECORD_TOPICS]
            deadline = time.monotonic() + 30.0
            while not all(p.get_subscription_count() > 0 for p in publishers):
                if time.monotonic() > deadline:
                    raise RuntimeError('ac_record did not subscribe within 30 s')
                time.sleep(0.01)  # matching runs on DDS threads
            reached = _publish_paced(publishers, _joint_state(), LOCKSTEP_MSG_RATE, seconds)
            for p in publishers:
                p.wait_for_all_acked(Duration(seconds=10))
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=context)
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=60)
        info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        return reached, int(LOCKSTEP_MSG_RATE * seconds), int(info['message_count'])


def realtime_ratio(seconds: float = 3.0):
    """(steps taken, steps scheduled) per wall-clock step of ac_sim in realtime mode."""
    import rclpy
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from ac_common.interface import EFFORT_COMMAND_TOPIC, JOINT_STATES_TOPIC
    from ac_ros.qos import LOOP_QOS
    from ac_sim.sim_node import CraneSimNode

    context = rclpy.Context()
    rclpy.init(context=context)
    ex = make_executor_for(context)
    try:
        sim = CraneSimNode(
            context=context,
            parameter_overrides=[
                Parameter('mode', value='realtime'),
                Parameter('dt', value=RT_DT),
                Parameter('duration', value=seconds + 60.0),
                Parameter('command_timeout', value=1.0),
            ],
        )
        hold = rclpy.create_node('bench_hold_controller', context=context)
        command = hold.create_publisher(JointState, EFFORT_COMMAND_TOPIC, LOOP_QOS)

        def on_state(msg):
            # Answer every state with the hold Gᴺ(q) − D q̇, so the crane stays put.
            q = tuple(msg.position[msg.name.index(n)] for n in JOINT_NAMES)
            dq = tuple(msg.velocity[msg.name.index(n)] for n in JOINT_NAMES)
            msg.effort = list(safe_effort(NOMINAL_PARAMETERS, q, dq, HOLD_DAMPING))
            msg.position, msg.velocity = [], []
            command.publish(msg)

        hold.create_subscription(JointState, JOINT_STATES_TOPIC, on_state, LOOP_QOS)
        ex.add_node(sim)
        ex.add_node(hold)
        if not spin_until(ex, lambda: sim.step_index > 0, 60.0):
            raise RuntimeError('the realtime loop did not start within 60 s')
        t0, k0, d0 = time.monotonic(), sim.step_index, sim.dropped_steps
        spin_until(ex, lambda: time.monotonic() >= t0 + seconds, seconds + 10.0)
        wall_steps = (time.monotonic() - t0) / RT_DT
        taken = sim.step_index - k0
        return taken / wall_steps, (taken + sim.dropped_steps - d0) / wall_steps
    finally:
        for node in list(ex.get_nodes()):
            node.destroy_node()
        rclpy.try_shutdown(context=context)


# -- realtime at 1 kHz: the plant's step jitter and command latency ---------------------------

RT_1KHZ_SECONDS = 10.0  # measured per condition: unloaded, then under the CPU hog
RT_1KHZ_WARM_UP_STEPS = 2000  # discovery and first answers are not the loop's steady state
RT_PRIORITY = 50  # SCHED_FIFO priority of the fifo conditions (ros2_control's default)
RT_GOALS = {'jitter_p99_us': 200.0, 'latency_p99_us': 1000.0}  # unloaded
CPU_HOG = 'while True: pass'
PLANT_STATUS = 'ac_sim: plant'


def _fifo_refused() -> Optional[str]:
    """Why this process may not use SCHED_FIFO (asked of a child), or None."""
    probe = 'import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))'
    out = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True)
    return None if out.returncode == 0 else (out.stderr.strip().splitlines() or ['?'])[-1]


def _start_realtime_graph(priority: int, env) -> Dict[str, subprocess.Popen]:
    """The three nodes in realtime mode at dt = 1 ms; SCHED_FIFO at `priority` unless 0."""
    from ac_trajectory.parameters import TRAJECTORY_SPECS

    overrides: Dict[str, Dict[str, Any]] = {
        'ac_sim': {'mode': 'realtime', 'duration': 4 * RT_1KHZ_SECONDS + 120.0}
    }
    procs = {}
    for name in ('ac_trajectory', 'ac_controller', 'ac_sim'):
        values = dict(overrides.get(name, {}))
        preexec = None
        if priority and (name != 'ac_trajectory' or _declares_priority(TRAJECTORY_SPECS)):
            values['realtime_priority'] = priority
        elif priority:  # a node without the parameter: started under SCHED_FIFO instead
            param = os.sched_param(priority)
            preexec = lambda: os.sched_setscheduler(0, os.SCHED_FIFO, param)  # noqa: E731
        procs[name] = subprocess.Popen(
            node_command(name, overrides=values),
            env=env,
            preexec_fn=preexec,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    return procs


def _declares_priority(specs) -> bool:
    return any(s.name == 'realtime_priority' for s in specs)


def _window_figures(windows) -> Dict[str, float]:
    """The run's figures from the plant's 1 s /diagnostics windows.

    p50 and p99: the median over the windows of each window's; max: the largest; mean:
    the mean of the windows'.  Worst: the largest window p99.
    """
    import statistics

    def values(key):
        return [float(w[key]) for w in windows if w.get(key, 'n/a') != 'n/a']

    jitter_p99, latency_p99 = values('period_jitter_p99_us'), values('command_latency_p99_us')
    return {
        'jitter_p50_us': statistics.median(values('period_jitter_p50_us')),
        'jitter_p99_us': statistics.median(jitter_p99),
        'jitter_p99_worst_window_us': max(jitter_p99),
        'jitter_max_us': max(values('period_jitter_max_us')),
        'latency_mean_us': statistics.fmean(values('command_latency_mean_us')),
        'latency_p99_us': statistics.median(latency_p99),
        'latency_p99_worst_window_us': max(latency_p99),
        'windows': len(windows),
        'watchdog_engagements': int(windows[-1]['watchdog_engagements'])
        - int(windows[0]['watchdog_engagements']),
        'overruns': int(windows[-1]['overruns']) - int(windows[0]['overruns']),
    }


def realtime_1khz(priority: int = 0, seconds: float = RT_1KHZ_SECONDS):
    """(unloaded, under the hog) figures of the three node processes in realtime at 1 kHz.

    The hog is one busy process per core, started after the unloaded windows and stopped
    after the loaded ones: both are measured on the same graph, in the same run.
    """
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray

    from ac_ros.qos import DIAGNOSTICS_QOS

    env = graph_environment()
    procs = _start_realtime_graph(priority, env)
    hogs = []
    windows = []
    context = rclpy.Context()
    rclpy.init(context=context)
    ex = make_executor_for(context)
    try:
        node = rclpy.create_node('bench_realtime_1khz', context=context)
        node.create_subscription(
            DiagnosticArray,
            '/diagnostics',
            lambda m: windows.extend(
                {kv.key: kv.value for kv in s.values} for s in m.status if s.name == PLANT_STATUS
            ),
            DIAGNOSTICS_QOS,
        )
        ex.add_node(node)

        def collect():
            first = len(windows) + 1  # the window under way started before: skip it
            spin_until(ex, lambda: len(windows) >= first + seconds, seconds + 30.0)
            return windows[first : first + int(seconds)]

        started = spin_until(
            ex,
            lambda: windows and int(windows[-1]['step']) >= RT_1KHZ_WARM_UP_STEPS,
            120.0,
        )
        if not started:
            raise RuntimeError('the realtime graph did not start within 120 s')
        unloaded = collect()
        hogs = [
            subprocess.Popen([sys.executable, '-c', CPU_HOG]) for _ in range(os.cpu_count() or 1)
        ]
        loaded = collect()
        return _window_figures(unloaded), _window_figures(loaded)
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
        for n in list(ex.get_nodes()):
            n.destroy_node()
        rclpy.try_shutdown(context=context)
        for p in procs.values():
            p.send_signal(signal.SIGINT)
        for p in procs.values():
            p.wait(timeout=30)


def _write_replay_bag(bag_dir: Path) -> None:
    from rclpy.serialization import serialize_message

    from ac_bag.bagmeta import OfferedQos
    from ac_bag.mcap_writer import BagWriter
    from ac_bag.msgdef import message_definition, type_hash

    t = 'sensor_msgs/msg/JointState'
    writer = BagWriter(bag_dir)
    channel = writer.add_topic(
        '/bench/replayed',
        t,
        message_definition(t),
        type_hash(t),
        [OfferedQos(reliability='reliable', durability='volatile')],
    )
    msg = _joint_state()
    for i in range(REPLAY_MESSAGES):
        msg.header.stamp.sec = i
        writer.write(channel, i * REPLAY_STEP_NS, i * REPLAY_STEP_NS, serialize_message(msg))
    writer.close()


def replay_pacing_error() -> float:
    """(received span − recorded span / rate) / (recorded span / rate) of ac_replay."""
    import rclpy
    from sensor_msgs.msg import JointState

    arrivals = []
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / 'bag'
        _write_replay_bag(bag)
        context = rclpy.Context()
        rclpy.init(context=context)
        ex = make_executor_for(context)
        try:
            node = rclpy.create_node('bench_replay_sink', context=context)
            node.create_subscription(
                JointState, '/bench/replayed', lambda m: arrivals.append(time.monotonic()), 1000
            )
            ex.add_node(node)
            proc = subprocess.Popen(
                [
                    sys.executable,
                    '-m',
                    'ac_bag.replay_node',
                    str(bag),
                    '--rate',
                    str(REPLAY_RATE),
                    '--wait-for-subscribers',
                    '--wait-timeout',
                    '30',
                ],
                env=graph_environment(),
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            try:
                spin_until(ex, lambda: len(arrivals) >= REPLAY_MESSAGES, 90.0)
            finally:
                proc.wait(timeout=60)
        finally:
            for n in list(ex.get_nodes()):
                n.destroy_node()
            rclpy.try_shutdown(context=context)
    if len(arrivals) < REPLAY_MESSAGES:
        raise RuntimeError(f'replay delivered {len(arrivals)} of {REPLAY_MESSAGES} messages')
    expected = (REPLAY_MESSAGES - 1) * REPLAY_STEP_NS * 1e-9 / REPLAY_RATE
    return (arrivals[-1] - arrivals[0]) / expected - 1.0


def record_sec52_bag(bag_dir: Path) -> None:
    """The 60 s Sec. 5.2 run through the node graph (composed), recorded to `bag_dir`."""
    from ac_experiment.graph import GraphSpec, run_graph

    result = run_graph(
        GraphSpec(
            params_file=ROOT / 'config' / 'sec52.yaml',
            bag_dir=bag_dir,
            log_dir=bag_dir.parent / 'log',
            timeout_sec=3600.0,
            composed=True,
        )
    )
    if not result.ok:
        raise RuntimeError(f'recording the 60 s bag failed: {result.describe_failure()}')


def _timed_child(cmd) -> Tuple[float, float]:
    """(wall seconds, peak RSS [MB]) of one child process run to its end."""
    start = time.perf_counter()
    child = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, env={**os.environ, 'PYTHONPATH': str(ROOT)}
    )
    _, status, usage = os.wait4(child.pid, 0)
    seconds = time.perf_counter() - start
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode != 0:
        raise RuntimeError(f'{cmd} exited with {child.returncode}')
    return seconds, usage.ru_maxrss / 1024.0  # ru_maxrss is in KiB on Linux


def analysis_figures(bag: Optional[Path]) -> Dict[str, float]:
    """`ac_analyze` of the 60 s Sec. 5.2 bag: seconds and peak RSS, without and with the figure.

    `bag` is reused when given (it must be that run's bag); otherwise the run is recorded
    first (minutes: the node graph runs it in real time's order of magnitude).
    """
    with tempfile.TemporaryDirectory(prefix='ac_bench_analysis_') as tmp:
        out = Path(tmp)
        if bag is None:
            bag = out / 'sec52'
            record_sec52_bag(bag)
        base = [
            sys.executable, '-m', 'ac_analysis.analyze', str(bag), '--regression',
            '--params-file', str(ROOT / 'config' / 'sec52.yaml'), '--json', str(out / 'm.json'),
            '--overwrite',
        ]  # fmt: skip
        seconds, rss = _timed_child(base)
        plot_seconds, plot_rss = _timed_child(base + ['--plot', str(out / 'plot.png')])
        messages = json.loads((out / 'm.json').read_text())['bags'][0]['counts']
    return {
        'analysis_60s_s': seconds,
        'analysis_60s_peak_rss_mb': rss,
        'analysis_60s_with_figure_s': plot_seconds,
        'analysis_60s_with_figure_peak_rss_mb': plot_rss,
        'analysis_figure_s': plot_seconds - seconds,
        'analysis_60s_states': float(messages['joint_states']),
    }


def print_analysis(bag: Optional[Path], results: Dict[str, Any]) -> None:
    figures = analysis_figures(bag)
    results.update(figures)
    print(
        f"ac_analyze, 60 s Sec. 5.2 bag:   {figures['analysis_60s_s']:8.2f} s wall, "
        f"{figures['analysis_60s_peak_rss_mb']:.0f} MB peak RSS (--regression; targets ≤ 3 s, "
        f"≤ 300 MB); with the figure {figures['analysis_60s_with_figure_s']:.2f} s, "
        f"{figures['analysis_60s_with_figure_peak_rss_mb']:.0f} MB (figure "
        f"{figures['analysis_figure_s']:.2f} s; target ≤ 3)"
    )


# The targets of the docstring as (lowest, highest) allowed values; None: no limit that side.
TARGETS = {
    'law_with_safety_us': (None, 3.0),
    'offline_s': (None, 0.1),
    'graph_one_process_us_per_step': (None, 150.0),
    'graph_three_processes_60s_s': (None, 20.0),
    'graph_over_ping_pong': (None, 1.2),
    'graph_composed_us_per_step': (None, 150.0),
    'recorder_msg_per_s': (0.9 * LOCKSTEP_MSG_RATE, None),
    'recorder_lost': (0, 0),
    'realtime_steps_per_wall_step': (0.7, 1.3),
    'realtime_1khz_jitter_p99_us': (None, RT_GOALS['jitter_p99_us']),
    'realtime_1khz_latency_p99_us': (None, RT_GOALS['latency_p99_us']),
    'realtime_1khz_fifo_jitter_p99_us': (None, RT_GOALS['jitter_p99_us']),
    'realtime_1khz_fifo_latency_p99_us': (None, RT_GOALS['latency_p99_us']),
    'replay_pacing_error_percent': (-10.0, 10.0),
    'batch_1000x60s_s': (None, 10.0),
    'batch_speedup_1_to_2_workers': (1.8, None),
    'batch_dask_overhead_percent': (None, 10.0),
    'help_max_s': (None, 1.0),
    'live_markers_ratio': (None, 1.10),
    'live_view_ratio': (None, 1.10),
    'analysis_60s_s': (None, 3.0),
    'analysis_60s_peak_rss_mb': (None, 300.0),
    'analysis_figure_s': (None, 3.0),
    'first_command_s': (None, 120.0),
    'first_command_fresh_clone_s': (None, 360.0),
    'graph_observer_processes_over_ping_pong': (None, 1.4),
    'graph_observer_composed_over_ping_pong': (None, 0.8),
    'certify_200_rerun_3_s': (None, 120.0),
    'hog_tests_passed': (1, 1),
}


def met(value: float, low, high) -> bool:
    return (low is None or value >= low) and (high is None or value <= high)


def print_law_and_offline(figures, results: Dict[str, Any]) -> None:
    if 'law' in figures:
        law = results['law_us'] = law_us_per_call(AdcbcLaw())
        print(f'control law (ADCBC alone):      {law:8.2f} µs per call')
        guarded = law_us_per_call(build_law(resolve(CONTROLLER_SPECS, {})))
        results['law_with_safety_us'] = guarded
        print(
            f'control law as the node runs it:{guarded:8.2f} µs per call        '
            '(with the safety layer; target ≤ 3)'
        )
    if 'offline' in figures:
        offline = results['offline_s'] = offline_seconds()
        print(f'offline 60 s scenario:          {offline:8.2f} s wall           (target ≤ 0.1)')


def print_graph(graph_seconds: float, results: Dict[str, Any]) -> None:
    steps = int(graph_seconds * 1000)
    in_process = graph_step_us(graph_seconds, separate_processes=False)
    results['graph_one_process_us_per_step'] = in_process
    results['graph_one_process_60s_s'] = in_process * 0.06
    print(
        f'node graph, one process:        {in_process:8.1f} µs per step  '
        f'→ 60 s in {in_process * 0.06:5.1f} s  (target ≤ 150 µs)'
    )
    across = graph_step_us(graph_seconds, separate_processes=True)
    results['graph_three_processes_us_per_step'] = across
    results['graph_three_processes_60s_s'] = across * 0.06
    print(
        f'node graph, three processes:    {across:8.1f} µs per step  '
        f'→ 60 s in {across * 0.06:5.1f} s'
        f'  (target ≤ 20 s)'
    )
    ping = results['ping_pong_us'] = ping_pong_us(steps)
    print(f'bare ping-pong, two processes:  {ping:8.1f} µs per round trip')
    results['graph_over_ping_pong'] = across / ping
    print(f'graph step / ping-pong:         {across / ping:8.2f} ×                (target ≤ 1.2)')


def print_composed(graph_seconds: float, results: Dict[str, Any]) -> None:
    composed = results['graph_composed_us_per_step'] = composed_step_us(graph_seconds)
    results['graph_composed_60s_s'] = composed * 0.06
    print(
        f'graph composed in one process (ac_stack): {composed:8.1f} µs per step  '
        f'→ 60 s in {composed * 0.06:5.1f} s  (target ≤ 150 µs)'
    )


# (key prefix, SCHED_FIFO priority or 0, label) of the 1 kHz conditions.
RT_CONDITIONS = (
    ('', 0, 'default scheduling'),
    ('fifo_', RT_PRIORITY, f'SCHED_FIFO {RT_PRIORITY}'),
)


def print_realtime_1khz(results: Dict[str, Any]) -> None:
    """Step jitter and command latency at 1 kHz, unloaded and under the hog, per condition."""
    print(
        f'realtime plant at 1 kHz, three processes, {RT_1KHZ_SECONDS:g} s each (goals '
        f"unloaded: jitter p99 ≤ {RT_GOALS['jitter_p99_us']:.0f} µs, latency p99 ≤ "
        f"{RT_GOALS['latency_p99_us']:.0f} µs; p50/p99: median of the 1 s windows):"
    )
    for prefix, priority, label in RT_CONDITIONS:
        refused = _fifo_refused() if priority else None
        if refused is not None:
            print(f'  {label}: not measured, SCHED_FIFO is refused here ({refused})')
            continue
        for load, figures in zip(('', 'hog_'), realtime_1khz(priority)):
            results.update({f'realtime_1khz_{prefix}{load}{k}': v for k, v in figures.items()})
            print(
                f"  {label + (', CPU hog' if load else ', unloaded') + ':':31} jitter p50 "
                f"{figures['jitter_p50_us']:6.1f}, p99 {figures['jitter_p99_us']:7.1f}, max "
                f"{figures['jitter_max_us']:7.0f} µs; latency mean "
                f"{figures['latency_mean_us']:6.0f}, p99 {figures['latency_p99_us']:6.0f} µs "
                f"(worst window p99: {figures['jitter_p99_worst_window_us']:.0f} / "
                f"{figures['latency_p99_worst_window_us']:.0f} µs; "
                f"{figures['watchdog_engagements']} watchdog)"
            )


def print_transport(figures, results: Dict[str, Any]) -> None:
    if 'recorder' in figures:
        reached, published, recorded = recorder_rate()
        results.update(
            recorder_msg_per_s=reached,
            recorder_published=published,
            recorder_recorded=recorded,
            recorder_lost=published - recorded,
        )
        print(
            f'recorder at the lockstep rate:  {reached:8.0f} msg/s reached, '
            f'{published - recorded} of '
            f'{published} lost  (target ≥ {0.9 * LOCKSTEP_MSG_RATE:.0f}, none lost)'
        )
    if 'realtime' in figures:
        taken, scheduled = realtime_ratio()
        results.update(
            realtime_steps_per_wall_step=taken, realtime_scheduled_per_wall_step=scheduled
        )
        print(
            f'realtime plant, dt = 10 ms:     {taken:8.2f} steps per wall step  '
            f'({scheduled:.2f} scheduled; '
            f'target 0.7–1.3)'
        )
        print_realtime_1khz(results)
    if 'replay' in figures:
        error = replay_pacing_error()
        results['replay_pacing_error_percent'] = 100 * error
        print(
            f'replay pacing at --rate 4:      {100 * error:+8.1f} % of the recorded span / rate'
            f'  (target within ±10)'
        )


# -- the loop on ros2_control's conventions, in real time ----------------------------------

R2C_SECONDS = 10.0  # measured after the warm-up
R2C_WARM_UP_SECONDS = 2.0


def ros2_control_loop(rate_hz: float, seconds: float = R2C_SECONDS) -> Dict[str, float]:
    """The three processes on ros2_control's conventions, the plant's dt = 1/rate.

    From the plant's 1 s windows: steps per wall step (the ratio), and the missed deadlines:
    steps taken without a fresh command since the step before (the plant held the last one),
    with the plant's overruns, dropped steps and watchdog engagements beside them.
    """
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray

    from ac_ros.qos import DIAGNOSTICS_QOS

    env = graph_environment()
    dt = 1.0 / rate_hz
    overrides = {
        'ac_trajectory': {},
        'ac_controller': {'command_interface': 'ros2_control', 'control_rate_hz': rate_hz},
        'ac_sim': {
            'mode': 'realtime',
            'command_interface': 'ros2_control',
            'dt': dt,
            'duration': R2C_WARM_UP_SECONDS + seconds + 60.0,
        },
    }
    procs = {
        name: subprocess.Popen(
            node_command(name, overrides=values),
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        for name, values in overrides.items()
    }
    windows: list = []
    context = rclpy.Context()
    rclpy.init(context=context)
    ex = make_executor_for(context)
    try:
        node = rclpy.create_node('bench_ros2_control', context=context)
        node.create_subscription(
            DiagnosticArray,
            '/diagnostics',
            lambda m: windows.extend(
                ({kv.key: kv.value for kv in s.values}, time.monotonic())
                for s in m.status
                if s.name == PLANT_STATUS
            ),
            DIAGNOSTICS_QOS,
        )
        ex.add_node(node)
        warm = int(R2C_WARM_UP_SECONDS * rate_hz)
        if not spin_until(ex, lambda: windows and int(windows[-1][0]['step']) >= warm, 120.0):
            raise RuntimeError('the ros2_control loop did not start within 120 s')
        first = len(windows)
        until = time.monotonic() + seconds  # reports also come when the watchdog changes
        spin_until(ex, lambda: time.monotonic() >= until and len(windows) > first + 1, 60.0)
        run = windows[first:]
        (a, ta), (b, tb) = run[0], run[-1]
        steps = int(b['step']) - int(a['step'])
        # A window's commands: the first for each state and any later one replacing it.
        missed = sum(
            max(0, int(w['step']) - int(v['step']) - int(w['commands_accepted']))
            for (v, _), (w, _) in zip(run, run[1:])
        )
        return {
            'rate_hz': rate_hz,
            'steps_per_wall_step': steps / ((tb - ta) * rate_hz),
            'steps': steps,
            'missed_deadlines': missed,
            'missed_share': missed / steps if steps else float('nan'),
            'overruns': int(b['overruns']) - int(a['overruns']),
            'dropped_steps': int(b['dropped_steps']) - int(a['dropped_steps']),
            'watchdog_engagements': int(b['watchdog_engagements'])
            - int(a['watchdog_engagements']),
        }
    finally:
        for n in list(ex.get_nodes()):
            n.destroy_node()
        rclpy.try_shutdown(context=context)
        for p in procs.values():
            p.send_signal(signal.SIGINT)
        for p in procs.values():
            p.wait(timeout=30)


def print_ros2_control(results: Dict[str, Any]) -> None:
    """The ros2_control loop at 100 Hz and 1 kHz: the ratio and the missed deadlines."""
    for rate in (100.0, 1000.0):
        f = ros2_control_loop(rate)
        key = f'ros2_control_{int(rate)}hz'
        results.update({f'{key}_{k}': v for k, v in f.items() if k != 'rate_hz'})
        print(
            f'ros2_control loop at {rate:g} Hz ({R2C_SECONDS:g} s): '
            f"{f['steps_per_wall_step']:.3f} steps per wall step; {f['missed_deadlines']} of "
            f"{f['steps']} steps without a fresh command ({100 * f['missed_share']:.1f} %); "
            f"{f['overruns']} overruns ({f['dropped_steps']} steps dropped), "
            f"{f['watchdog_engagements']} watchdog"
        )


BATCH_CAMPAIGN = ROOT / 'config' / 'campaigns' / 'sec52_class.yaml'


def batch_figures(scenarios: int = 1000, chunk_size: int = 25) -> Dict[str, float]:
    """The batch simulator: every effect off and on, 2 threads; Dask on a CLI cluster."""
    from batch_benchmark import dask_scaling, speed

    off, on = speed('off', scenarios), speed('on', scenarios)
    out = {
        'batch_table_build_s': off['batch_effects_off_table_s'],
        'batch_simulate_s': off['batch_effects_off_simulate_s'],
        'batch_1000x60s_s': off['batch_effects_off_1000x60s_s'],
        'batch_ms_per_scenario_one_thread': off['batch_effects_off_ms_per_scenario_per_thread'],
        **off,
        **on,
    }
    out.update(dask_scaling(min(scenarios, 200), chunk_size))
    out['batch_in_process_chunks_s'] = out['batch_in_process_one_thread_s']
    return out


def print_batch(results: Dict[str, Any]) -> None:
    figures = batch_figures()
    results.update(figures)
    print(
        f"batch, 1000 × 60 s at 1 kHz:     {figures['batch_1000x60s_s']:8.2f} s wall  "
        f"(table {figures['batch_table_build_s']:.2f} s + simulation "
        f"{figures['batch_simulate_s']:.2f} s; {figures['batch_ms_per_scenario_one_thread']:.1f}"
        ' ms per scenario per thread; target ≤ 10)'
    )
    print(
        f"batch, every effect on:          {figures['batch_effects_on_1000x60s_s']:8.2f} s wall  "
        f"({figures['batch_effects_on_ms_per_scenario_per_thread']:.1f} ms per scenario per "
        'thread; realistic_crane.yaml)'
    )
    print(
        f"batch, 1 → 2 Dask workers:      {figures['batch_speedup_1_to_2_workers']:8.2f} ×"
        f"  ({figures['batch_dask_1_worker_s']:.2f} s → {figures['batch_dask_2_workers_s']:.2f} s"
        ' for 200 scenarios; target ≥ 1.8)'
    )
    print(
        f"batch, Dask against in process: {figures['batch_dask_overhead_percent']:+8.1f} %"
        f"  (1 worker against {figures['batch_in_process_chunks_s']:.2f} s in process on one "
        'thread; target ≤ 10)'
    )


def machine() -> Dict[str, Any]:
    """What the figures depend on besides the code: cores, load, interpreter."""
    return {
        'cpus': os.cpu_count(),
        'load_average_1_5_15_min': list(os.getloadavg()),
        'python': platform.python_version(),
        'platform': platform.platform(),
    }


def write_json(path: Path, args, results: Dict[str, Any], load_at_start: Dict[str, Any]) -> None:
    document = {
        'date': datetime.datetime.now().astimezone().isoformat(timespec='seconds'),
        'graph_seconds': args.graph_seconds,
        'machine_at_start': load_at_start,
        'machine_at_end': machine(),
        'figures': results,
        'targets': {
            k: {'min': low, 'max': high, 'met': met(results[k], low, high)}
            for k, (low, high) in TARGETS.items()
            if k in results
        },
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(document, indent=2, ensure_ascii=False) + '\n')


def print_live(graph_seconds: float, results: Dict[str, Any]) -> None:
    live = live_view_slowdown(graph_seconds)
    results.update({f'live_{k}': v for k, v in live.items()})
    results['live_view_ratio'] = results.pop('live_ratio')
    print(
        f'ac_stack alone / + ac_markers / + ac_markers, ac_foxglove and a client: '
        f"{live['plain_us']:.0f} / {live['markers_us']:.0f} / {live['live_us']:.0f} µs per step"
        f"  (×{live['markers_ratio']:.2f}, ×{live['ratio']:.2f}; targets ≤ 1.10); the "
        f"observers' CPU {live['markers_observer_cpu_us']:.0f} / "
        f"{live['live_observer_cpu_us']:.0f} µs per step"
    )


def print_waits(graph_seconds: float, fresh_clone: bool, results: Dict[str, Any]) -> None:
    import user_waits

    results['first_command_s'] = user_waits.first_command_seconds()
    print(f"README's first command, second run: {results['first_command_s']:7.1f} s  (≤ 120)")
    if fresh_clone:
        results['first_command_fresh_clone_s'] = user_waits.first_command_seconds(fresh=True)
        fresh = results['first_command_fresh_clone_s']
        print(f'  in a fresh clone, set-up included: {fresh:.1f} s  (≤ 360)')
    ping = results['waits_ping_pong_us'] = ping_pong_us(int(graph_seconds * 1000))
    results.update(user_waits.graph_with_observer_us(graph_seconds))
    for key, goal in (('processes', 1.4), ('composed', 0.8)):
        step = results[f'graph_observer_{key}_us_per_step']
        ratio = results[f'graph_observer_{key}_over_ping_pong'] = step / ping
        print(f'{key} with ac_record: {step:8.1f} µs per step = ×{ratio:.2f} the ping-pong '
              f'({ping:.1f} µs, the same run; target ≤ {goal})')  # fmt: skip
    results['certify_200_rerun_3_s'] = user_waits.certify_seconds()
    print(
        f"ac_certify, 200 scenarios, 3 re-runs: {results['certify_200_rerun_3_s']:.1f} s (≤ 120)"
    )
    passed, wall = user_waits.tests_beside_hogs()
    results['hog_tests_passed'], results['hog_tests_s'] = int(passed), wall
    print(f"the two once-failing tests beside {user_waits.HOGS} CPU hogs: "
          f"{'passed' if passed else 'FAILED'} in {wall:.0f} s")  # fmt: skip


HELP_PROBE = '''
import sys
from importlib import import_module
name, target = sys.argv[1:3]
module, function = target.split(':')
sys.argv = [name, '--help']
getattr(import_module(module), function)()
'''


def help_seconds() -> Dict[str, float]:
    """Wall time of `PROGRAM --help` for every console script."""
    pattern = r"'(ac_\w+) = ([\w.]+:\w+)'"
    scripts = dict(re.findall(pattern, (ROOT / 'setup.py').read_text()))
    seconds = {}
    for name, target in sorted(scripts.items()):
        start = time.perf_counter()
        subprocess.run(
            [sys.executable, '-c', HELP_PROBE, name, target],
            check=True,
            capture_output=True,
            cwd=ROOT,
            timeout=600,
        )
        seconds[name] = time.perf_counter() - start
    return seconds


def print_help_times(results: Dict[str, Any]) -> None:
    seconds = help_seconds()
    results['help_s'] = seconds
    slowest = max(seconds, key=seconds.get)
    results['help_max_s'] = seconds[slowest]
    print(
        f'--help, slowest of {len(seconds)} programs: {seconds[slowest]:8.2f} s  ({slowest}; '
        'target ≤ 1)  ' + ', '.join(f'{k} {v:.2f}' for k, v in seconds.items())
    )


FIGURES = ('law', 'offline', 'graph', 'composed', 'recorder', 'realtime', 'replay', 'batch')
FIGURES += ('help', 'live', 'analysis', 'ros2_control', 'realtime_sec52', 'waits')


def print_realtime_sec52(results: Dict[str, Any]) -> None:
    """The Sec. 5.2 run in real time with two CPU hogs: at 1 kHz and at 100 Hz."""
    from realtime_sec52 import describe, sec52_realtime

    for dt, key in ((0.001, '1khz'), (0.01, '100hz')):
        figures = sec52_realtime(dt, hogs=2)
        results.update({f'realtime_sec52_{key}_{k}': v for k, v in figures.items() if k != 'bag'})
        print(describe(figures))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        '--graph-seconds',
        type=float,
        default=5.0,
        help='simulated seconds per node-graph measurement (1 kHz steps)',
    )
    parser.add_argument(
        '--only',
        nargs='+',
        choices=FIGURES,
        default=list(FIGURES),
        metavar='FIGURE',
        help=f'measure only these figures ({", ".join(FIGURES)}; default: all)',
    )
    parser.add_argument(
        '--json', type=Path, metavar='PATH', help='also write the figures as JSON to PATH'
    )
    parser.add_argument(
        '--analysis-bag',
        type=Path,
        metavar='DIR',
        help='the 60 s Sec. 5.2 bag to time ac_analyze on (default: record one first)',
    )
    parser.add_argument(
        '--fresh-clone',
        action='store_true',
        help='waits: also time scripts/demo.sh in a fresh clone (set-up included; minutes)',
    )
    args = parser.parse_args()
    figures = set(args.only)
    results: Dict[str, Any] = {}
    load_at_start = machine()
    print_law_and_offline(figures, results)
    if 'graph' in figures:
        print_graph(args.graph_seconds, results)
    if 'composed' in figures:
        print_composed(args.graph_seconds, results)
    print_transport(figures, results)
    if 'batch' in figures:
        print_batch(results)
    if 'help' in figures:
        print_help_times(results)
    if 'live' in figures:
        print_live(args.graph_seconds, results)
    if 'analysis' in figures:
        print_analysis(args.analysis_bag, results)
    if 'ros2_control' in figures:
        print_ros2_control(results)
    if 'realtime_sec52' in figures:
        print_realtime_sec52(results)
    if 'waits' in figures:
        print_waits(args.graph_seconds, args.fresh_clone, results)
    if args.json is not None:
        write_json(args.json, args, results, load_at_start)
        print(f'figures: {args.json}')


if __name__ == '__main__':
    main()
