"""A node program stopped by a signal while its imports still load exits 0, no traceback.

The imports (rclpy, numba, the compiled kernels) take about 1.5 s.  Each program is
started as `python -m <module>` and as its console script's entry point.  The process
must take SIGTERM over (its SigCgt mask in /proc says so: Python alone does not catch
SIGTERM) before rclpy is loaded; it then gets SIGINT or SIGTERM at a random moment of the
next 1.2 s.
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


def catches(pid: int, sig: int) -> bool:
    """Whether the process has a handler of its own for `sig` (/proc/<pid>/status SigCgt)."""
    try:
        status = Path(f'/proc/{pid}/status').read_text()
    except FileNotFoundError:
        return False
    mask = next(
        int(line.split()[1], 16) for line in status.splitlines() if line.startswith('SigCgt')
    )
    return bool(mask >> (sig - 1) & 1)


def has_loaded_rclpy(pid: int) -> bool:
    """Whether rclpy's C extension is mapped into the process yet (/proc/<pid>/maps)."""
    try:
        return '_rclpy_pybind11' in Path(f'/proc/{pid}/maps').read_text()
    except FileNotFoundError:
        return False


def command(name: str, how: str, tmp_path: Path) -> list:
    if how == 'module':
        cmd = [sys.executable, '-m', NODE_PROGRAMS[name]]
    else:  # what the console script runs
        cmd = [sys.executable, '-c', f'import sys; from ac_stack.programs import {name}; '
               f'sys.exit({name}())']  # fmt: skip
    if name == 'ac_record':
        cmd += ['-o', str(tmp_path / 'bag')]
    if name == 'ac_replay':  # a bag written by rosbag2 itself
        bag = tmp_path / 'sample'
        bag.mkdir()
        shutil.copy(rosbag2_samples() / 'only_topics.mcap', bag)
        cmd += [str(bag)]
    return cmd + ['--ros-args', '-p', 'use_sim_time:=true']


@pytest.mark.parametrize('how', ['module', 'entry_point'])
@pytest.mark.parametrize('name', sorted(NODE_PROGRAMS))
def test_a_signal_during_the_imports_exits_0(tmp_path, name, how):
    rng = random.Random(f'{SEED}-{name}-{how}')
    sig = rng.choice([signal.SIGINT, signal.SIGTERM])
    proc = subprocess.Popen(
        command(name, how, tmp_path),
        env=graph_environment(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        deadline = time.monotonic() + STARTUP_DEADLINE
        while not catches(proc.pid, signal.SIGTERM):
            assert proc.poll() is None and time.monotonic() < deadline, 'no stop flag installed'
            time.sleep(0.002)  # polling /proc, not waiting for an outcome
        assert not has_loaded_rclpy(proc.pid), 'the flag came only after rclpy was imported'
        delay = rng.uniform(0.0, 1.2)
        time.sleep(delay)  # the moment of the signal is the trial's random variable
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=EXIT_DEADLINE)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    trial = f'{name} ({how}) got {sig.name} {delay:.2f} s after taking the flag'
    assert proc.returncode == 0, f'{trial}: exit code {proc.returncode}\n{out}'
    assert 'Traceback' not in out, f'{trial}\n{out}'
