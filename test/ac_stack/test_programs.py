"""A node program stopped by a signal while its imports still load exits 0, no traceback.

The imports (rclpy, numba, the compiled kernels) take about 1.5 s.  Each program runs as
`python -m <module>` and as its console script's entry point.
- **At a known moment.** An import hook sends the process the signal as rclpy starts to
  load, and says whether the stop flag was installed by then.
- **At a random moment.** Once the process has taken SIGTERM over (its SigCgt mask in
  /proc says so: Python alone does not catch SIGTERM), it gets the signal at a random
  moment of the next 1.2 s.
"""

from __future__ import annotations

import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rosbag2_samples import rosbag2_samples

from ac_experiment.graph import graph_environment
from ac_stack.programs import NODE_PROGRAMS

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SEED = 20261215
STARTUP_DEADLINE = 30.0  # s until the flag is installed, on a loaded machine
EXIT_DEADLINE = 15.0
# Sends the signal to its own process when rclpy is first imported.
HOOK = """
import importlib.abc, os, signal, sys
class SignalAtRclpy(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name == 'rclpy':
            sys.meta_path.remove(self)
            handler = signal.getsignal(signal.SIGTERM)
            print('flag before rclpy:', handler not in (signal.SIG_DFL, None), flush=True)
            os.kill(os.getpid(), {signum})
        return None
sys.meta_path.insert(0, SignalAtRclpy())
"""


def program_arguments(name: str, tmp_path: Path) -> list:
    args = []
    if name == 'ac_record':
        args = ['-o', str(tmp_path / 'bag')]
    if name == 'ac_replay':  # a bag written by rosbag2 itself
        bag = tmp_path / 'sample'
        bag.mkdir()
        shutil.copy(rosbag2_samples() / 'only_topics.mcap', bag)
        args = [str(bag)]
    if name == 'ac_foxglove':  # any free port: tests run side by side
        args = ['--port', '0']
    return args + ['--ros-args', '-p', 'use_sim_time:=true']


def python_code(name: str, how: str, args: list) -> str:
    """What `python -m` or the console script runs, as `python -c` code."""
    if how == 'module':
        module = NODE_PROGRAMS[name]
        return (
            f'import runpy, sys; sys.argv = [{module!r}] + {args!r}; '
            f'runpy.run_module({module!r}, run_name="__main__", alter_sys=True)'
        )
    return f'import sys; sys.argv = [{name!r}] + {args!r}; from ac_stack.programs import {name}; {name}()'  # noqa: E501


def run(code: str, send=None) -> subprocess.CompletedProcess:
    proc = subprocess.Popen(
        [sys.executable, '-c', code],
        env=graph_environment(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        if send is not None:
            send(proc)
        out, _ = proc.communicate(timeout=EXIT_DEADLINE + STARTUP_DEADLINE)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out)


@pytest.mark.parametrize('how, sig', [('module', signal.SIGINT), ('entry_point', signal.SIGTERM)])
@pytest.mark.parametrize('name', sorted(NODE_PROGRAMS))
def test_a_signal_as_rclpy_loads_exits_0(tmp_path, name, how, sig):
    hook = HOOK.format(signum=int(sig))
    done = run(hook + python_code(name, how, program_arguments(name, tmp_path)))
    trial = f'{name} ({how}) got {sig.name} as rclpy loaded'
    assert 'flag before rclpy: True' in done.stdout, f'{trial}\n{done.stdout}'
    assert done.returncode == 0, f'{trial}: exit code {done.returncode}\n{done.stdout}'
    assert 'Traceback' not in done.stdout, f'{trial}\n{done.stdout}'


def catches(pid: int, sig: int) -> bool:
    """Whether the process has a handler of its own for `sig` (/proc/<pid>/status SigCgt)."""
    try:
        status = Path(f'/proc/{pid}/status').read_text()
    except FileNotFoundError:
        return False
    line = next(x for x in status.splitlines() if x.startswith('SigCgt'))
    return bool(int(line.split()[1], 16) >> (sig - 1) & 1)


@pytest.mark.parametrize('name', sorted(NODE_PROGRAMS))
def test_a_signal_at_a_random_moment_of_the_imports_exits_0(tmp_path, name):
    rng = random.Random(f'{SEED}-{name}')
    sig = rng.choice([signal.SIGINT, signal.SIGTERM])
    delay = rng.uniform(0.0, 1.2)

    def send(proc):
        deadline = time.monotonic() + STARTUP_DEADLINE
        while not catches(proc.pid, signal.SIGTERM):
            assert proc.poll() is None and time.monotonic() < deadline, 'no stop flag installed'
            time.sleep(0.002)  # polling /proc, not waiting for an outcome
        time.sleep(delay)  # the moment of the signal is the trial's random variable
        proc.send_signal(sig)

    done = run(python_code(name, 'module', program_arguments(name, tmp_path)), send)
    trial = f'{name} got {sig.name} {delay:.2f} s after taking the flag'
    assert done.returncode == 0, f'{trial}: exit code {done.returncode}\n{done.stdout}'
    assert 'Traceback' not in done.stdout, f'{trial}\n{done.stdout}'
