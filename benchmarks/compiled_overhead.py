"""What compiling the equations with numba costs and saves (a benchmark, not a test).

    .venv/bin/python benchmarks/compiled_overhead.py [--skip-compile]

1. call overhead from Python of a numba kernel: no argument, float arguments, a float
   array, and a nested tuple as result (the layout of a law's step);
2. the ADCBC step: the kernel alone, and `AdcbcLaw` with its ControlOutput;
3. compile time: every kernel of the stack compiled cold in a fresh process (an empty
   NUMBA_CACHE_DIR), then loaded from that cache in another fresh process.
The figures depend on the machine's load; docs/details.md quotes one run.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import timeit
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from ac_common.compiled import ARRAY, F8, floats, kernel, record, vector  # noqa: E402
from ac_controller.adcbc import AdcbcLaw  # noqa: E402
from ac_trajectory.cycloid import CycloidTrajectory  # noqa: E402


@kernel()
def _nothing():
    return 0.0


@kernel(*floats(4))
def _four(a, b, c, d):
    return a + b + c + d


@kernel(*floats(14))
def _fourteen(a, b, c, d, e, f, g, h, i, j, k, m, n, o):
    return a + o


@kernel(ARRAY)
def _array(p):
    return p[0] + p[21]


@kernel(vector(22))
def _tuple(p):
    return p[0] + p[21]


NESTED = record(vector(2), vector(2), vector(2), vector(2), vector(2), vector(2))


@kernel(F8)
def _nested_result(a):
    return ((a, a), (a, a), (a, a), (a, a), (a, a), (a, a)), (a, a), (a, a, a), a, a


def us_per_call(fn, number: int = 100_000) -> float:
    fn()
    return min(timeit.repeat(fn, number=number, repeat=5)) / number * 1e6


def call_overhead() -> None:
    params = np.arange(22.0)
    as_tuple = tuple(params.tolist())
    x = tuple(float(v) for v in range(14))

    def plain(a, b, c, d):
        return a + b + c + d

    rows = [
        ('a Python function, 4 floats', lambda: plain(1.0, 2.0, 3.0, 4.0)),
        ('kernel, no argument', _nothing),
        ('kernel, 4 floats', lambda: _four(1.0, 2.0, 3.0, 4.0)),
        ('kernel, 14 floats', lambda: _fourteen(*x)),
        ('kernel, a 22-float array', lambda: _array(params)),
        ('kernel, a 22-float tuple', lambda: _tuple(as_tuple)),
        ('kernel, a nested 21-float result', lambda: _nested_result(1.0)),
    ]  # fmt: skip
    for name, fn in rows:
        print(f'{name:36s} {us_per_call(fn):6.3f} µs per call')


def law_step() -> None:
    law = AdcbcLaw()
    ref = CycloidTrajectory().sample(12.3)
    q = (ref.position[0] + 0.004, ref.position[1] - 0.003)
    dq = (ref.velocity[0] + 0.001, ref.velocity[1] - 0.002)
    alpha = (0.2, 0.3, 0.1)
    args = (law._params, 12.3, *q, *dq, *ref.position, *ref.velocity, *ref.acceleration, *alpha)
    step = law._kernel
    print(f'{"ADCBC step kernel alone":36s} {us_per_call(lambda: step(*args)):6.3f} µs per call')
    call = us_per_call(lambda: law(12.3, q, dq, ref, alpha))
    print(f'{"AdcbcLaw with its ControlOutput":36s} {call:6.3f} µs per call')


def import_seconds(module: str, cache_dir: str) -> float:
    code = f'import time; t = time.perf_counter(); import {module}; '
    code += 'print(time.perf_counter() - t)'
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir, PYTHONPATH=str(ROOT))
    out = subprocess.run(
        [sys.executable, '-c', code], cwd=ROOT, env=env, capture_output=True, text=True,
        check=True, timeout=600,
    )  # fmt: skip
    return float(out.stdout.split()[-1])


def compile_times() -> None:
    with tempfile.TemporaryDirectory() as cache_dir:
        numba_alone = min(import_seconds('numba', cache_dir) for _ in range(3))
        print(f'{"import numba alone":36s} {numba_alone:6.2f} s')
        cold = import_seconds('ac_loop.closed_loop', cache_dir)
        print(f'{"import, every kernel compiled cold":36s} {cold:6.2f} s')
        cached = min(import_seconds('ac_loop.closed_loop', cache_dir) for _ in range(3))
        print(f'{"import, every kernel from the cache":36s} {cached:6.2f} s')
    print('(each in a fresh process, numba and numpy imports included)')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--skip-compile', action='store_true', help='skip the fresh processes')
    args = parser.parse_args()
    call_overhead()
    law_step()
    if not args.skip_compile:
        compile_times()


if __name__ == '__main__':
    main()
