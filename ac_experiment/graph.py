"""Start the stack's nodes as separate processes, wait for the run's end, stop them cleanly.

This is what `launch/ac_adcbc.launch.py` does on a ROS install, for machines without
ros2launch: each node is `python -m <module> --ros-args --params-file ... -p ...`, on a
ROS domain of its own, with DDS discovery kept on this machine unless the caller's
environment says otherwise.  The plant ends the run by exiting after its last step; the
other nodes (and the recorder, last, so it drains everything) then get SIGINT.  Composed
(`GraphSpec.composed`), the three nodes are one `ac_stack` process, which ends the run.
A SIGINT or SIGTERM to the program (`interrupts.INTERRUPTS`) is forwarded the same way: the
children run in a process group of their own, so a terminal's Ctrl-C reaches them once,
from here, and each is given a bounded time to close its files before it is killed.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Dict, List, Mapping, Optional, Sequence, Tuple

from ac_experiment.interrupts import INTERRUPTS
from ac_viz.topics import VIEW_TOPICS

NODE_MODULES = {
    'ac_sim': 'ac_sim.sim_node',
    'ac_trajectory': 'ac_trajectory.trajectory_node',
    'ac_controller': 'ac_controller.controller_node',
}
RECORDER_MODULE = 'ac_bag.record_node'
STACK_MODULE = 'ac_stack.stack_node'
STACK_PROCESS = 'ac_stack'  # the composed process's name in exit codes and log files
PLANT_PROCESS = 'ac_sim'
# Processes that only watch the loop: started with the nodes (in either mode) and stopped
# with SIGINT like them; the plant never waits for them.  `ac_foxglove` is the live view.
OBSERVER_MODULES = {
    'ac_markers': 'ac_viz.markers_node',
    'ac_foxglove': 'ac_viz.foxglove_node',
}
DEFAULT_OBSERVERS = ('ac_markers',)
PEER_POLL_SEC = 0.2  # how often run_graph looks whether a loop node ended before the plant
NODE_EXIT_SEC = 15.0  # a node's clean exit after its signal; then it is killed
RECORDER_EXIT_SEC = 30.0  # the recorder drains and closes the bag: given longer


def graph_environment(
    domain_id: Optional[int] = None, base: Optional[Mapping[str, str]] = None
) -> Dict[str, str]:
    """The environment of a run: loopback-only discovery unless set, a domain if given."""
    env = dict(os.environ if base is None else base)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    # The processes import this package whether it is installed or run from a checkout.
    root = str(Path(__file__).resolve().parent.parent)
    env['PYTHONPATH'] = os.pathsep.join(p for p in (root, env.get('PYTHONPATH', '')) if p)
    return env


def ros_value(value) -> str:
    """A parameter value as `-p name:=value` text (YAML)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(ros_value(v) for v in value) + ']'
    if isinstance(value, float):
        return repr(value)
    return str(value)


def node_command(
    node: str, params_file: Optional[Path] = None, overrides: Optional[Mapping[str, object]] = None
) -> List[str]:
    cmd = [sys.executable, '-m', {**NODE_MODULES, **OBSERVER_MODULES}[node], '--ros-args']
    if params_file is not None:
        cmd += ['--params-file', str(params_file)]
    for name, value in (overrides or {}).items():
        cmd += ['-p', f'{name}:={ros_value(value)}']
    return cmd


def stack_command(
    params_file: Optional[Path] = None,
    overrides: Optional[Mapping[str, Mapping[str, object]]] = None,
    wait_for_observers: int = 0,
) -> List[str]:
    """`python -m ac_stack.stack_node …`: each override names its node (`-p ac_sim:dt:=…`)."""
    cmd = [sys.executable, '-m', STACK_MODULE]
    if wait_for_observers:
        cmd += ['--wait-for-observers', str(wait_for_observers)]
    cmd.append('--ros-args')
    if params_file is not None:
        cmd += ['--params-file', str(params_file)]
    for node, values in (overrides or {}).items():
        for name, value in values.items():
            cmd += ['-p', f'{node}:{name}:={ros_value(value)}']
    return cmd


def node_overrides(spec: 'GraphSpec', name: str) -> Mapping[str, object]:
    """The node's `-p` overrides; a recorded run's plant waits for the recorder to match."""
    overrides = dict(spec.overrides.get(name) or {})
    if name == PLANT_PROCESS and spec.bag_dir is not None:
        overrides.setdefault('wait_for_observers', 1)
    return overrides


@dataclass
class GraphResult:
    """Exit codes by process name, wall time of the run, and where the logs are."""

    exit_codes: Dict[str, Optional[int]]
    wall_time: float
    log_dir: Path
    bag_dir: Optional[Path] = None
    timed_out: bool = False
    peer_lost: bool = False  # a loop node ended before the plant: the run could not finish
    interrupted: str = ''  # the stop signals the program received ('SIGINT', ...), if any

    @property
    def ok(self) -> bool:
        clean = all(code == 0 for code in self.exit_codes.values())
        return not (self.timed_out or self.peer_lost or self.interrupted) and clean

    def describe_failure(self) -> str:
        bad = {k: v for k, v in self.exit_codes.items() if v != 0}
        msg = f'processes with a non-zero exit: {bad}' if bad else ''
        if self.timed_out:
            msg = 'the run timed out; ' + msg
        if self.peer_lost:
            msg = 'a node of the loop ended before the plant, which was then stopped; ' + msg
        if self.interrupted:
            msg = f'stopped by {self.interrupted}; ' + msg
        tails = []
        for name in bad or self.exit_codes:
            log = self.log_dir / f'{name}.log'
            if log.exists():
                tails.append(
                    f'--- {log} ---\n'
                    + '\n'.join(log.read_text(errors='replace').splitlines()[-15:])
                )
        return '\n'.join([msg] + tails)


@dataclass
class GraphSpec:
    """One run: a params file, per-node overrides, whether to record, and how to run the nodes.

    `composed` runs the three nodes in one `ac_stack` process instead of three.
    """

    params_file: Optional[Path] = None
    overrides: Dict[str, Dict[str, object]] = field(default_factory=dict)
    bag_dir: Optional[Path] = None
    log_dir: Path = Path('log')
    domain_id: Optional[int] = None
    timeout_sec: float = 600.0
    composed: bool = False
    observers: Tuple[str, ...] = DEFAULT_OBSERVERS
    observer_args: Dict[str, List[str]] = field(default_factory=dict)  # before --ros-args


def observer_command(spec: GraphSpec, name: str) -> List[str]:
    """An observer's command: its own arguments, then `-p` overrides.

    The viewers go by the stamps of the view stream and run no timer of sim time, so they
    are not given use_sim_time (which would subscribe them to /clock).
    """
    cmd = node_command(name, None, dict(spec.overrides.get(name, {})))
    return cmd[:3] + list(spec.observer_args.get(name, [])) + cmd[3:]


def wait_for_the_plant(
    plant: subprocess.Popen, peers: Sequence[subprocess.Popen], deadline: float
) -> str:
    """'finished', 'peer lost' (a loop peer ended first), 'timed out' or 'interrupted'.

    'interrupted': the program received a stop signal.  Nothing restarts a peer here, so
    a lockstep plant would wait for it until the deadline.
    """
    while True:
        if INTERRUPTS.requested:
            return 'interrupted'
        try:
            plant.wait(timeout=PEER_POLL_SEC)
            return 'finished'
        except subprocess.TimeoutExpired:
            pass
        if any(p.poll() is not None for p in peers):
            return 'peer lost'
        if time.monotonic() >= deadline:
            return 'timed out'


def _stop(
    proc: subprocess.Popen, timeout_sec: float = NODE_EXIT_SEC, sig: int = signal.SIGINT
) -> Optional[int]:
    """`sig` to `proc`, then its exit code; SIGKILL only after `timeout_sec` without an exit."""
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout=timeout_sec)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def recorder_command(bag_dir: Path) -> List[str]:
    """`ac_record` of the stack's topics and the markers into `bag_dir`."""
    return [
        sys.executable, '-m', RECORDER_MODULE, '-o', str(bag_dir), *VIEW_TOPICS,
        '--ros-args', '-p', 'use_sim_time:=true',
    ]  # fmt: skip


def run_graph(
    spec: GraphSpec, nodes: Sequence[str] = ('ac_trajectory', 'ac_controller', 'ac_sim')
) -> GraphResult:
    """Run the graph until the plant exits (or the timeout), then stop everything.

    `nodes` is the start order of the separate processes; a composed run starts one.
    """
    env = graph_environment(spec.domain_id)
    spec.log_dir.mkdir(parents=True, exist_ok=True)
    procs: Dict[str, subprocess.Popen] = {}
    logs: List[IO[str]] = []

    def start(name: str, cmd: List[str]) -> None:
        logs.append(open(spec.log_dir / f'{name}.log', 'w'))
        procs[name] = subprocess.Popen(
            cmd, env=env, stdout=logs[-1], stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            start_new_session=True,  # a terminal's Ctrl-C reaches the program only: it forwards it
        )  # fmt: skip

    t0 = time.monotonic()
    ended = 'not started'
    raising = INTERRUPTS.hold()  # a signal is acted on here, never raised in the middle
    try:
        if spec.bag_dir is not None:
            start('ac_record', recorder_command(spec.bag_dir))
        for name in spec.observers:
            start(name, observer_command(spec, name))
        if spec.composed:
            # The recorder must match before the loop starts: the stack's own nodes match at once.
            observers = 1 if spec.bag_dir is not None else 0
            start(STACK_PROCESS, stack_command(spec.params_file, spec.overrides, observers))
        else:
            for name in nodes:
                start(name, node_command(name, spec.params_file, node_overrides(spec, name)))
        plant = procs[STACK_PROCESS if spec.composed else PLANT_PROCESS]
        peers = [procs[n] for n in nodes if n != PLANT_PROCESS and not spec.composed]
        ended = wait_for_the_plant(plant, peers, t0 + spec.timeout_sec)
        wall = time.monotonic() - t0
        codes = stop_processes(procs, INTERRUPTS.received[0] if INTERRUPTS.requested else None)
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        for log in logs:
            log.close()
        INTERRUPTS.raising = raising
    return GraphResult(
        codes,
        wall,
        spec.log_dir,
        spec.bag_dir,
        ended == 'timed out',
        ended == 'peer lost',
        INTERRUPTS.describe(),
    )


def stop_processes(
    procs: Mapping[str, subprocess.Popen], signum: Optional[int]
) -> Dict[str, Optional[int]]:
    """Stop every process, the recorder last so it drains everything; their exit codes.

    Each gets `signum` (the one the program received; SIGINT at a normal end) and a bounded
    time to exit cleanly before it is killed.
    """
    sig = signal.SIGINT if signum is None else signum
    codes: Dict[str, Optional[int]] = {}
    for name in [n for n in procs if n != 'ac_record']:
        codes[name] = _stop(procs[name], NODE_EXIT_SEC, sig)
    if 'ac_record' in procs:
        codes['ac_record'] = _stop(procs['ac_record'], RECORDER_EXIT_SEC, sig)
    return codes
