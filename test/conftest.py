"""Shared fixtures: DDS kept on this machine, a ROS domain per session, a context per test.

`pytest_configure` sets the environment before collection, so before any rclpy initialises,
and `pytest_unconfigure` puts it back.  Tests that need rclpy carry the `ros` marker; when
rclpy cannot be imported, a run that selects any of them stops with one line naming the
cause instead of skipping them (`-m "not ros"` runs the rest).  With `--strict-skips`
(scripts/test.sh), a test that skips for a reason not on test/skip_allowlist.txt fails the run.
"""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Dict, List, Optional, Tuple

import pytest

from ac_common.domains import claim_domains, release

REPO_ROOT = Path(__file__).resolve().parent.parent
ENVIRONMENT = ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID', 'PYTHONPATH')
ROS_FIXTURES = ('ros_context', 'executor')  # a test that asks for one needs rclpy
POLL_SEC = 0.01  # spin_until without an executor: how often the condition is asked

_saved: Dict[str, Optional[str]] = {}
_claimed = []
_rclpy_problem: Optional[str] = None  # why rclpy cannot be imported; None when it can
_config = None  # the session's pytest config (for the report hooks, which are not given it)
_session_began = time.monotonic()


def _rclpy_import_problem() -> Optional[str]:
    try:
        import rclpy  # noqa: F401
    except ImportError as exc:  # not installed, or a broken install (a missing library)
        return f'{type(exc).__name__}: {exc}'
    return None


def pytest_configure(config):
    """The session's environment, set before collection imports any test module."""
    global _rclpy_problem, _config
    _config = config
    _saved.update({name: os.environ.get(name) for name in ENVIRONMENT})
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    # A domain no other session or run of this project holds, kept until the session ends.
    if os.environ.get('AC_TEST_DOMAIN_ID'):
        os.environ['ROS_DOMAIN_ID'] = os.environ['AC_TEST_DOMAIN_ID']
    else:
        _claimed.extend(claim_domains(1))
        os.environ['ROS_DOMAIN_ID'] = str(_claimed[0])
    # Subprocesses started by tests import the work tree, installed or not.
    os.environ['PYTHONPATH'] = os.pathsep.join(
        p for p in (str(REPO_ROOT), _saved['PYTHONPATH'] or '') if p
    )
    _rclpy_problem = _rclpy_import_problem()


def pytest_unconfigure(config):
    for name, value in _saved.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value
    release(_claimed)
    _claimed.clear()


def pytest_report_header(config):
    return (
        f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']}"
    )


# -- the ros marker ---------------------------------------------------------------------------


def marks_module_ros(path: Path) -> bool:
    """Whether the module's own `pytestmark` carries the ros marker (read without importing it)."""
    try:
        tree = ast.parse(path.read_text(encoding='utf-8'))
    except (OSError, SyntaxError, ValueError):
        return False  # let pytest import it and report the problem itself
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == 'pytestmark' for t in node.targets
        ):
            return any(
                isinstance(n, ast.Attribute) and n.attr == 'ros' for n in ast.walk(node.value)
            )
    return False


class RclpyMissing(pytest.Item):
    """Stands for a ros module that cannot be imported without rclpy (-m "not ros" drops it)."""

    def runtest(self):
        pytest.fail(f'rclpy cannot be imported ({_rclpy_problem})', pytrace=False)

    def reportinfo(self):
        return self.path, None, f'{self.path.name}: needs rclpy'


class RosModule(pytest.File):
    def collect(self):
        item = RclpyMissing.from_parent(self, name='needs_rclpy')
        item.add_marker(pytest.mark.ros)
        yield item


def pytest_pycollect_makemodule(module_path, parent):
    # Without rclpy a ros module fails to import; it stays out of the way of -m "not ros".
    if _rclpy_problem is not None and marks_module_ros(Path(module_path)):
        return RosModule.from_parent(parent, path=Path(module_path))
    return None


@pytest.hookimpl(tryfirst=True)  # before -m deselects anything
def pytest_collection_modifyitems(config, items):
    for item in items:
        if any(name in getattr(item, 'fixturenames', ()) for name in ROS_FIXTURES):
            item.add_marker(pytest.mark.ros)
    group_by_module_longest_first(items, sort=hasattr(config, 'workerinput'))


# -- two workers (pytest-xdist, scripts/test.sh) ---------------------------------------------

DURATIONS_JSON = REPO_ROOT / 'docs' / 'results' / 'test_durations.json'
SHARED_RUNS = {'fig7_8_experiment': 'fig7_8'}  # a session fixture's tests: one worker runs them


def xdist_group(item) -> str:
    """The unit one worker runs whole: the module, or the session run its tests share."""
    for fixture, group in SHARED_RUNS.items():
        if fixture in getattr(item, 'fixturenames', ()):
            return group
    return item.nodeid.split('::', 1)[0]


def recorded_group_seconds() -> Dict[str, float]:
    """Each module's seconds in the last whole run (docs/results/test_durations.json)."""
    import json

    try:
        slowest = json.loads(DURATIONS_JSON.read_text(encoding='utf-8'))['slowest']
    except (OSError, ValueError, KeyError):
        return {}
    seconds: Dict[str, float] = {}
    for entry in slowest:
        module = entry['test'].split('::', 1)[0]
        seconds[module] = seconds.get(module, 0.0) + entry['seconds']
    return seconds


def group_by_module_longest_first(items, sort: bool) -> None:
    """Mark each test with its xdist group; in a worker, put the longest groups first.

    `--dist loadgroup --no-loadscope-reorder` hands out groups in this order: the long ones
    start at once rather than last, when the other worker would wait for them.  Every
    worker sorts alike; a run without workers keeps the files' order.
    """
    seconds = recorded_group_seconds()
    groups = {id(item): xdist_group(item) for item in items}
    for item in items:
        item.add_marker(pytest.mark.xdist_group(groups[id(item)]))
    if not sort:
        return
    group_seconds: Dict[str, float] = {}
    first_seen: Dict[str, int] = {}
    for i, item in enumerate(items):
        group = groups[id(item)]
        module = item.nodeid.split('::', 1)[0]
        group_seconds[group] = max(group_seconds.get(group, 0.0), seconds.get(module, 0.0))
        first_seen.setdefault(group, i)
    items.sort(key=lambda it: (-group_seconds[groups[id(it)]], first_seen[groups[id(it)]]))


def pytest_collection_finish(session):
    """Calibrate the slowness if a test needs it; fail, not skip, when rclpy is missing."""
    if any('slowness' in getattr(item, 'fixturenames', ()) for item in session.items):
        _calibrate_slowness()  # when the run starts, not in the middle of it
    if _rclpy_problem is None:
        return
    needing = [item for item in session.items if item.get_closest_marker('ros') is not None]
    if needing:
        raise pytest.UsageError(
            f'{len(needing)} selected tests need rclpy, which cannot be imported '
            f'({_rclpy_problem}); '
            f'install requirements.txt (scripts/setup.sh), or deselect them with -m "not ros"'
        )


# -- skips CI can see -------------------------------------------------------------------------

SKIP_ALLOWLIST = REPO_ROOT / 'test' / 'skip_allowlist.txt'
_unexpected_skips: List[Tuple[str, str]] = []  # (test id, reason) of skips not allowed
_durations: Dict[str, float] = {}  # test id: seconds of setup, call and teardown


def pytest_addoption(parser):
    parser.addoption(
        '--strict-skips',
        action='store_true',
        help=f'fail the run when a test skips for a reason not matched by {SKIP_ALLOWLIST}',
    )
    parser.addoption(
        '--durations-json',
        metavar='PATH',
        default=None,
        help='write each test\'s duration (setup, call and teardown) to PATH, slowest first '
        '(docs/results/test_durations.json feeds the README\'s table of the slowest tests)',
    )


def allowed_skip_reasons(path: Path = SKIP_ALLOWLIST) -> List['re.Pattern[str]']:
    """The allow-list's patterns (one regular expression a line, # comments)."""
    lines = path.read_text(encoding='utf-8').splitlines()
    return [
        re.compile(ln.strip()) for ln in lines if ln.strip() and not ln.lstrip().startswith('#')
    ]


def skip_reason(report) -> str:
    """The reason pytest.skip / skipif / importorskip gave, without its 'Skipped: ' prefix."""
    longrepr = report.longrepr
    text = longrepr[2] if isinstance(longrepr, tuple) and len(longrepr) == 3 else str(longrepr)
    return text[len('Skipped: ') :] if text.startswith('Skipped: ') else text


def _note_skip(config, report) -> None:
    if not (report.skipped and config.getoption('strict_skips', False)):
        return
    if hasattr(report, 'wasxfail'):  # an expected failure, not a skip
        return
    reason = skip_reason(report)
    if not any(p.search(reason) for p in allowed_skip_reasons()):
        _unexpected_skips.append((report.nodeid, reason))


@pytest.hookimpl(trylast=True)
def pytest_runtest_logreport(report):
    _durations[report.nodeid] = _durations.get(report.nodeid, 0.0) + report.duration
    _note_skip(_config, report)


@pytest.hookimpl(trylast=True)
def pytest_collectreport(report):
    _note_skip(_config, report)  # a module-level skip (importorskip, allow_module_level)


def pytest_terminal_summary(terminalreporter):
    _report_slowness(terminalreporter)
    if not _unexpected_skips:
        return
    terminalreporter.section('unexpected skips', red=True, bold=True)
    for nodeid, reason in _unexpected_skips:
        terminalreporter.line(f'UNEXPECTED SKIP {nodeid} - {reason}', red=True)
    terminalreporter.line(
        f'{len(_unexpected_skips)} unexpected skip(s): the run fails; allowed reasons are in '
        f'{SKIP_ALLOWLIST.relative_to(REPO_ROOT)}',
        red=True,
        bold=True,
    )


@pytest.hookimpl(trylast=True)
def pytest_sessionfinish(session, exitstatus):
    write_durations(session)
    if _unexpected_skips and session.exitstatus == pytest.ExitCode.OK:
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


# -- the machine's slowness, calibrated when first asked ------------------------------------

# A process start plus `import rclpy.executors` on an idle 2-core machine [s].
SLOWNESS_REFERENCE_SEC = 0.4
_slowness: Optional[float] = None


def measure_slowness() -> float:
    """How many times slower than idle this machine is now (≥ 1).

    AC_TEST_SLOWNESS if set; else the best of two timed process starts that import rclpy,
    over SLOWNESS_REFERENCE_SEC.
    """
    if os.environ.get('AC_TEST_SLOWNESS'):
        return max(1.0, float(os.environ['AC_TEST_SLOWNESS']))
    code = 'import rclpy.executors' if _rclpy_problem is None else 'import numpy'
    best = float('inf')
    for _ in range(2):
        start = time.monotonic()
        subprocess.run([sys.executable, '-c', code], capture_output=True, timeout=600)
        best = min(best, time.monotonic() - start)
    return max(1.0, best / SLOWNESS_REFERENCE_SEC)


@pytest.fixture(scope='session')
def slowness() -> float:
    """The factor a wall-clock budget of a test is multiplied by (measured as the run starts).

    A budget written for an idle machine, times this, holds under the load the suite meets;
    the value is printed at the session's end (AC_TEST_SLOWNESS=… repeats it).
    """
    return _calibrate_slowness()


def _calibrate_slowness() -> float:
    global _slowness
    if _slowness is None:
        _slowness = measure_slowness()
    return _slowness


def _report_slowness(terminalreporter) -> None:
    if _slowness is not None:
        terminalreporter.line(
            f'slowness factor {_slowness:.2f} (wall-clock budgets scaled by it; '
            f'AC_TEST_SLOWNESS={_slowness:.2f} repeats it)'
        )


# -- fixtures ---------------------------------------------------------------------------------


@pytest.fixture
def ros_context():
    """A fresh, initialised rclpy Context, shut down after the test."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


@pytest.fixture
def executor(ros_context):
    """The executor the nodes use (EventsExecutor, driven by spin_once), torn down after."""
    from rclpy.experimental import EventsExecutor

    ex = EventsExecutor(context=ros_context)
    try:
        yield ex
    finally:
        for node in list(ex.get_nodes()):
            ex.remove_node(node)
            node.destroy_node()
        ex.shutdown()


def _step(executor) -> Callable[[], None]:
    if executor is None:  # the condition moves by itself (another process, the DDS graph)
        return lambda: time.sleep(POLL_SEC)
    if hasattr(executor, 'spin_once'):
        return lambda: executor.spin_once(timeout_sec=0.05)
    return executor  # a callable that does one round of work


def spin_until(executor, condition: Callable[[], bool], timeout_sec: float) -> bool:
    """Spin until `condition()` holds or the deadline passes; returns whether it held.

    `executor` is an executor (spun with spin_once), a callable doing one round of work (say,
    a recorder's graph poll and a spin_once), or None to only ask the condition.
    """
    step = _step(executor)
    deadline = time.monotonic() + timeout_sec
    while not condition():
        if time.monotonic() > deadline:
            return False
        step()
    return True


@pytest.fixture
def spin():
    return spin_until


# -- the machine's pace, and the slowest tests ------------------------------------------------

# A wall-clock limit is never fixed: it is a multiple of what the work costs on this machine
# now, measured once when the session starts (`pace`).  The unit is the round trip of a bare
# rclpy ping-pong (JointState, the loop's QoS and executor, two nodes in this process); a
# lockstep step of the node graph costs a few of them.
PING_PONG_ROUND_TRIPS = 300
# Round trips of it per lockstep step of the Sec. 5.2 graph with a recorder, measured one
# after the other on 2 cores at load 30: composed 3.8–17, three processes 6.6–18.5 (the
# load moved between the measurements); the typical figures, then MARGIN on top.
STEP_ROUND_TRIPS = {'composed': 4.0, 'processes': 8.0}
MARGIN = 10.0  # every limit is at least 10× the expected time
START_SEC = 10.0  # a process's imports and discovery, 1.5–3.5 s on an idle machine


class Pace:
    """The session's calibration: `round_trip_sec` of the ping-pong, and limits from it."""

    def __init__(self, round_trip_sec: float) -> None:
        self.round_trip_sec = round_trip_sec

    def graph_limit_sec(self, steps: int, mode: str = 'processes') -> float:
        """A wall-clock limit for `steps` lockstep steps of the graph (`mode`), started."""
        expected = steps * STEP_ROUND_TRIPS[mode] * self.round_trip_sec
        return MARGIN * (expected + START_SEC)


def ping_pong_round_trip_sec(round_trips: int = PING_PONG_ROUND_TRIPS) -> float:
    import rclpy
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState

    from ac_ros.qos import LOOP_QOS

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        ping = rclpy.create_node('pace_ping', context=context)
        pong = rclpy.create_node('pace_pong', context=context)
        to_pong = ping.create_publisher(JointState, '/pace/ping', LOOP_QOS)
        to_ping = pong.create_publisher(JointState, '/pace/pong', LOOP_QOS)
        pong.create_subscription(JointState, '/pace/ping', to_ping.publish, LOOP_QOS)
        got = []
        ping.create_subscription(JointState, '/pace/pong', got.append, LOOP_QOS)
        executor = EventsExecutor(context=context)
        executor.add_node(ping)
        executor.add_node(pong)
        msg = JointState(name=['a', 'b'], position=[0.0, 0.0])
        assert spin_until(
            executor, lambda: to_pong.get_subscription_count() > 0, timeout_sec=60.0
        ), 'the calibration ping-pong never matched'
        start = time.monotonic()
        for k in range(round_trips):
            to_pong.publish(msg)
            spin_until(executor, lambda: len(got) > k, timeout_sec=60.0)
        elapsed = time.monotonic() - start
        executor.shutdown()
        for node in (ping, pong):
            node.destroy_node()
        return elapsed / round_trips
    finally:
        rclpy.try_shutdown(context=context)


@pytest.fixture(scope='session')
def pace() -> Pace:
    """The calibration taken at the session's start: wall-clock limits scale with it."""
    return Pace(ping_pong_round_trip_sec())


def write_durations(session) -> None:
    """--durations-json: each test's duration (setup, call and teardown), slowest first."""
    path = session.config.getoption('--durations-json', default=None)
    if not path or not _durations or hasattr(session.config, 'workerinput'):
        return  # an xdist worker: the controller, which gets every report, writes
    import json

    ranked = sorted(_durations.items(), key=lambda kv: -kv[1])
    doc = {
        'date': time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime()),
        'cpus': os.cpu_count(),
        'workers': getattr(session.config.option, 'numprocesses', None) or 1,
        'wall_s': round(time.monotonic() - _session_began, 1),
        'load_average_1_5_15_min': list(os.getloadavg()),
        'tests': len(ranked),
        'total_s': round(sum(_durations.values()), 1),
        'slowest': [{'test': k, 'seconds': round(v, 2)} for k, v in ranked[:50]],
    }
    Path(path).write_text(json.dumps(doc, indent=2) + '\n')


@pytest.fixture(scope='session')
def fig7_8_experiment(tmp_path_factory) -> Path:
    """`ac_experiment run fig7_8 --composed`, once per session: its output directory.

    The suite's one 60 s run through the graph (ADCBC and ACBC on the Sec. 5.2 plant, two
    at a time, recorded), as the README's first command runs it.  The paper's claims and
    the graph's equality with the offline loop are both asserted on it.
    """
    from ac_experiment.experiment_cli import main

    out = tmp_path_factory.mktemp('experiments')
    code = main(['run', 'fig7_8', '--out', str(out), '--jobs', '2', '--composed'])
    assert code == 0, f'ac_experiment exited {code}; logs in {out / "fig7_8" / "logs"}'
    return out / 'fig7_8'


@pytest.fixture
def tmpfs(tmp_path):
    """mount(size='1m', name='disk') → a tmpfs mounted in tmp_path; unmounted after the test.

    Skipped visibly (`fault_environment.SKIP_PREFIX`) where mounting is not permitted.
    """
    from fault_environment import Tmpfs

    mounted = []

    def mount(size: str = '1m', name: str = 'disk') -> Tmpfs:
        fs = Tmpfs(tmp_path / name, size)
        mounted.append(fs)
        return fs

    try:
        yield mount
    finally:
        for fs in reversed(mounted):
            fs.unmount()
