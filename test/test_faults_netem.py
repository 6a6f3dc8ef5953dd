"""Loss on loopback: every packet dropped for 2 s (`tc qdisc … netem loss 100%`).

The node graph runs in a network namespace the test makes (only `lo`, so nothing can
leave it), with Fast DDS forced onto UDP: shared memory, its default between processes
of one machine, never meets netem (`NetNamespace.environment` says how).  Where the
kernel has no netem, `lo` is taken down for the 2 s instead, which drops every packet
as silently (`NetNamespace.lose_everything`).  An observer inside the namespace prints
what it sees (test/netns_observer.py).

- Lockstep: the steps stall (the plant itself reports waiting ≥ 1 s for a command during
  the loss), then the run resumes and completes as the offline loop, bit for bit.
- Real time: the watchdog holds the crane (the plant's ERROR, 'no fresh command'), and
  control resumes after the loss.

Where no namespace can be made (not root, no iproute2), the tests are skipped with a
reason starting with `fault_environment.SKIP_PREFIX`.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from fault_environment import NetNamespace
from node_processes import stop

from ac_controller.adcbc import AdcbcLaw
from ac_loop.closed_loop import Scenario, run_closed_loop

pytestmark = pytest.mark.ros

LOSS_SEC = 2.0  # the fault's length (wall time)
OBSERVER = Path(__file__).with_name('netns_observer.py')
WARN, ERROR = 1, 2


class Graph:
    """The processes of one run in `ns`, and the observer's records."""

    def __init__(self, ns: NetNamespace, tmp_path: Path):
        self.ns, self.tmp_path = ns, tmp_path
        self.env = ns.environment(dict(os.environ, PYTHONUNBUFFERED='1'))
        self.procs = {}
        self.records = []
        self.lock = threading.Lock()

    def start(self, name, module, *params):
        argv = [*self.ns.prefix(), sys.executable, '-m', module, '--ros-args']
        for p in params:
            argv += ['-p', p]
        log = open(self.tmp_path / f'{name}.log', 'w')
        proc = subprocess.Popen(argv, env=self.env, stdout=log, stderr=subprocess.STDOUT)
        proc.log_path = log.name
        log.close()
        self.procs[name] = proc

    def start_observer(self):
        proc = subprocess.Popen([*self.ns.prefix(), sys.executable, str(OBSERVER)],
                                env=self.env, stdout=subprocess.PIPE, text=True)  # fmt: skip
        proc.log_path = os.devnull
        self.procs['observer'] = proc
        threading.Thread(target=self._read, args=(proc.stdout,), daemon=True).start()

    def _read(self, stream):
        for line in stream:
            with self.lock:
                self.records.append(json.loads(line))

    def wait(self, condition, timeout_sec):
        deadline = time.monotonic() + timeout_sec
        while not condition():
            if time.monotonic() > deadline:
                return False
            time.sleep(0.02)  # polling what the observer process printed
        return True

    def states(self):
        with self.lock:
            return {r['state']: tuple(r['q']) for r in self.records if 'state' in r}

    def plant_reports(self, since=0):
        with self.lock:
            return [r for r in self.records[since:] if 'plant' in r]

    def output(self):
        out = []
        for name, p in self.procs.items():
            if p.log_path != os.devnull:
                out.append(f'--- {name} (rc {p.poll()}):\n{Path(p.log_path).read_text()[-2500:]}')
        return '\n'.join(out)

    def stop_all(self):
        return {name: stop(p) for name, p in self.procs.items()}


@pytest.fixture
def namespace():
    ns = NetNamespace()
    try:
        yield ns
    finally:
        ns.delete()


def test_lockstep_stalls_through_a_2_s_loss_and_completes_equal(namespace, tmp_path):
    duration, dt_ns = 6.0, 1_000_000
    steps = int(duration * 1e9) // dt_ns
    graph = Graph(namespace, tmp_path)
    try:
        graph.start_observer()
        assert graph.wait(lambda: any('ready' in r for r in graph.records), 600.0)
        graph.start('sim', 'ac_sim.sim_node', f'duration:={duration}')
        graph.start('trajectory', 'ac_trajectory.trajectory_node')
        graph.start('controller', 'ac_controller.controller_node')
        assert graph.wait(lambda: len(graph.states()) >= 300, 600.0), graph.output()
        assert graph.procs['sim'].poll() is None, graph.output()
        since = len(graph.records)
        namespace.lose_everything()
        lost_from = max(graph.states())
        time.sleep(LOSS_SEC)  # the fault's duration, not a wait for a condition
        namespace.restore()

        def waited_through_the_loss(r):
            return (
                r['plant'] == WARN
                and 'waiting' in r['message']
                and int(r['values']['step']) * dt_ns >= lost_from
            )

        def logged_the_wait() -> bool:
            # The plant's own log, which the loss cannot drop: its WARN report during the
            # loss is lost with everything else, and a quick recovery sends none after it.
            text = Path(graph.procs['sim'].log_path).read_text()
            return any(
                int(stamp) >= lost_from
                for stamp in re.findall(
                    r'no command for [0-9.]+ s: sending the state at (\d+) ns', text
                )
            )

        assert graph.wait(
            lambda: (
                logged_the_wait()
                or any(waited_through_the_loss(r) for r in graph.plant_reports(since))
            ),
            60.0,
        ), (graph.plant_reports(since)[-5:], graph.output())
        assert graph.wait(lambda: graph.procs['sim'].poll() is not None, 180.0), graph.output()
        assert graph.procs['sim'].returncode == 0, graph.output()
        assert graph.wait(lambda: len(graph.states()) == steps + 1, 30.0), len(graph.states())
    finally:
        codes = graph.stop_all()
    assert codes['trajectory'] == 0 and codes['controller'] == 0, (codes, graph.output())

    offline = run_closed_loop(Scenario(duration=duration), AdcbcLaw())
    states = graph.states()
    for k, stamp in enumerate(offline.stamp_ns):
        assert states[int(stamp)] == tuple(offline.position[k]), k


def test_realtime_watchdog_holds_through_a_2_s_loss(namespace, tmp_path):
    graph = Graph(namespace, tmp_path)
    try:
        graph.start_observer()
        assert graph.wait(lambda: any('ready' in r for r in graph.records), 600.0)
        graph.start('sim', 'ac_sim.sim_node', 'mode:=realtime', 'dt:=0.005',
                    'command_timeout:=0.1', 'duration:=120.0')  # fmt: skip
        graph.start('trajectory', 'ac_trajectory.trajectory_node')
        graph.start('controller', 'ac_controller.controller_node')

        def controlled(since=0):
            return any(
                r['values'].get('watchdog') == 'ok' and int(r['values']['commands_accepted']) > 0
                for r in graph.plant_reports(since)
            )

        assert graph.wait(controlled, 600.0), graph.output()
        since = len(graph.records)
        namespace.lose_everything()
        time.sleep(LOSS_SEC)  # the fault's duration, not a wait for a condition
        namespace.restore()

        def held(r):
            return (
                r['plant'] == ERROR
                and r['values'].get('watchdog') == 'engaged'
                and 'no fresh command' in r['message']
            )

        assert graph.wait(lambda: any(held(r) for r in graph.plant_reports(since)), 60.0), (
            graph.plant_reports(since)[-5:],
            graph.output(),
        )
        engaged = next(i for i, r in enumerate(graph.records[since:]) if 'plant' in r and held(r))
        assert graph.wait(lambda: controlled(since + engaged + 1), 60.0), graph.output()
        assert all(p.poll() is None for p in graph.procs.values()), graph.output()
    finally:
        codes = graph.stop_all()
    assert all(codes[n] == 0 for n in ('sim', 'trajectory', 'controller')), (codes, graph.output())
