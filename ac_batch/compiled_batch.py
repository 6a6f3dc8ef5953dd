"""The batch simulator's compiled code: one scenario per iteration of a `prange` (no ROS import).

`scenario_kernel` is the node graph's run of one scenario, step by step, on the very
kernels the offline loop (`ac_loop.closed_loop.loop_kernel`) and the nodes call: the
reference (`cycloid_kernel`), the law (`law_step`), α̃ (`alpha_step_kernel`), the plant
(`rk4_profile_kernel`); around the law, what `GuardedLaw` adds (the PD + gravity
fall-back with its hysteresis, the effort limits) and the plant node's own clip.  It
keeps no trajectory, only the figures a certificate needs (`RESULT_COLUMNS`).

`batch_kernel` runs rows of a scenario table in parallel (numba threads, `prange`): no
vectorised numpy, whose SIMD sin and cos differ from libm in the last bits.

The functions are cached like `ac_common.compiled.kernel`'s, under a stamp that covers
the project's kernel sources and this file.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path
from typing import Any

import numba
import numpy as np
from numba import prange, types
from numba.core import caching

from ac_common.compiled import ARRAY, ARRAY2, B1, F8, I8, source_stamp
from ac_common.crane_model import F5, P6, U13, rk4_profile_kernel
from ac_common.stamps import NANOSECONDS_PER_SECOND
from ac_controller.adcbc import alpha_step_kernel
from ac_controller.baselines import law_step
from ac_controller.performance_bound import bound_kernel
from ac_trajectory.cycloid import cycloid_kernel

# What one scenario's run gives, in `scenario_kernel`'s order.  Ratios are max_t |e_i|/ϑ_i
# of the true error over all states; times in seconds; a crossing is the first state
# with |e_i| ≥ ϑ_i (NaN if none); TV is Σ|Δu_i| per second of the command's span, as
# `ac_analysis.metrics.chattering` computes it.
RESULT_COLUMNS = (
    'max_ratio_1',
    'max_ratio_2',
    'max_ratio_time_1',
    'max_ratio_time_2',
    'first_crossing_1',
    'first_crossing_2',
    'max_abs_u_1',
    'max_abs_u_2',
    'tv_u_1',
    'tv_u_2',
    'fallback_steps',
    'saturated_steps',
)
RESULT_WIDTH = len(RESULT_COLUMNS)

_HERE = Path(__file__).resolve()


def batch_stamp() -> bytes:
    """The cache key: the project's kernel sources and this file."""
    return hashlib.sha256(source_stamp() + _HERE.read_bytes()).digest()


class _BatchStamp:
    def get_source_stamp(self) -> bytes:
        return batch_stamp()


def _cache_class() -> Any:
    """A numba FunctionCache keyed by `batch_stamp` (None if this numba lacks the hooks)."""
    try:
        bases = (
            caching.UserProvidedCacheLocator,
            caching.InTreeCacheLocator,
            caching.UserWideCacheLocator,
        )
        impl_base, cache_base = caching.CompileResultCacheImpl, caching.FunctionCache
    except AttributeError:
        return None
    locators = [type(f'_Batch{b.__name__}', (_BatchStamp, b), {}) for b in bases]
    impl = type('_BatchCacheImpl', (impl_base,), {'_locator_classes': locators})
    return type('_BatchFunctionCache', (cache_base,), {'_impl_class': impl})


_CACHE = _cache_class()


def batch_compiled(*arg_types: Any, parallel: bool = False):
    """Compile for `arg_types` with IEEE arithmetic (as `kernel` does), cached by `batch_stamp`."""

    def compile_it(func):
        options = dict(fastmath=False, error_model='numpy', parallel=parallel)
        if _CACHE is None:
            return numba.njit([tuple(arg_types)], cache=True, **options)(func)
        dispatcher = numba.njit(**options)(func)
        dispatcher._cache = _CACHE(func)
        dispatcher.compile(tuple(arg_types))
        dispatcher.disable_compile()
        return dispatcher

    return compile_it


V2 = types.UniTuple(F8, 2)
V4 = types.UniTuple(F8, 4)
V6 = types.UniTuple(F8, 6)


@batch_compiled(
    I8, ARRAY, I8, ARRAY, B1, F8, F8, F8, F8, F8, F8,
    I8, P6, U13, F5, V4, V6, I8, I8, F8, F8, F8, F8, F8, F8, F8,
)  # fmt: skip
def scenario_kernel(
    kind, params, fb_kind, fb_params, guard, limit1, limit2, enter, leave, sim1, sim2,
    profile_code, base, coefficients, friction, trajectory, bound, dt_ns, n,
    q1, q2, v1, v2, al0, al1, al2,
):  # fmt: skip
    """One lockstep run of the node graph; the figures of `RESULT_COLUMNS` as a tuple.

    The law of `kind` with `params`; when `guard`, PD + gravity (`fb_kind`, `fb_params`)
    takes over at max_i |e_i|/ϑ_i ≥ `enter` and hands back below `leave` (`FallbackSwitch`);
    an output that is not finite goes to the fall-back too; the effort is clipped to
    ±(limit1, limit2) (`GuardedLaw`), then to ±(sim1, sim2) by the plant (`saturate`).
    """
    start, target, duration, rho = trajectory
    dt = dt_ns / NANOSECONDS_PER_SECOND
    r0, r1, r2 = 0.0, 0.0, 0.0
    active = False
    worst1, worst2, when1, when2 = -1.0, -1.0, 0.0, 0.0
    cross1, cross2 = math.nan, math.nan
    umax1, umax2, tv1, tv2 = 0.0, 0.0, 0.0, 0.0
    last1, last2 = 0.0, 0.0
    fallback_steps, saturated_steps = 0.0, 0.0
    for k in range(n + 1):
        stamp = k * dt_ns
        t = stamp / NANOSECONDS_PER_SECOND
        p1, p2, dp1, dp2, ddp1, ddp2 = cycloid_kernel(start, target, duration, rho, t)
        th = bound_kernel(bound, t)
        # The true error against the bound, as `ClosedLoopResult.max_bound_ratio` takes it.
        ratio1, ratio2 = abs(q1 - p1) / th[0], abs(q2 - p2) / th[1]
        if ratio1 > worst1:
            worst1, when1 = ratio1, t
        if ratio2 > worst2:
            worst2, when2 = ratio2, t
        if ratio1 >= 1.0 and math.isnan(cross1):
            cross1 = t
        if ratio2 >= 1.0 and math.isnan(cross2):
            cross2 = t
        if k == n:
            break
        if k > 0:
            gap = (stamp - (k - 1) * dt_ns) / NANOSECONDS_PER_SECOND
            (al0, al1, al2), _ = alpha_step_kernel(al0, al1, al2, r0, r1, r2, gap)
        tr, u, rate, _, _, _, _, _, _ = law_step(
            kind, params, t, q1, q2, v1, v2, p1, p2, dp1, dp2, ddp1, ddp2, al0, al1, al2
        )
        u1, u2 = u
        use_fallback = False
        if guard:
            # GuardedLaw: the ratio is 1 − margin, in the law's own e and ϑ.
            margin = 1.0 - max(abs(tr[4][0]) / tr[5][0], abs(tr[4][1]) / tr[5][1])
            ratio = 1.0 - margin
            if active:
                active = not ratio < leave
            else:
                active = ratio >= enter
            use_fallback = active
        if use_fallback or not (math.isfinite(u1) and math.isfinite(u2)):
            _, u, rate, _, _, _, _, _, _ = law_step(
                fb_kind, fb_params, t, q1, q2, v1, v2, p1, p2, dp1, dp2, ddp1, ddp2,
                al0, al1, al2,
            )  # fmt: skip
            u1, u2 = u
            use_fallback = True
            fallback_steps += 1.0
        c1, c2 = max(-limit1, min(limit1, u1)), max(-limit2, min(limit2, u2))
        if c1 != u1 or c2 != u2:
            saturated_steps += 1.0
        r0, r1, r2 = rate
        if k > 0:
            tv1 += abs(c1 - last1)
            tv2 += abs(c2 - last2)
        last1, last2 = c1, c2
        umax1, umax2 = max(umax1, abs(c1)), max(umax2, abs(c2))
        a1, a2 = max(-sim1, min(sim1, c1)), max(-sim2, min(sim2, c2))
        q1, q2, v1, v2 = rk4_profile_kernel(
            profile_code, base, coefficients, friction, t, dt, q1, q2, v1, v2, a1, a2
        )
    span = (n - 1) * dt if n > 1 else math.nan
    return (
        worst1, worst2, when1, when2, cross1, cross2,
        umax1, umax2, tv1 / span, tv2 / span, fallback_steps, saturated_steps,
    )  # fmt: skip


INT_ARRAY = types.Array(types.int64, 1, 'C')
BOOL_ARRAY = types.Array(types.boolean, 1, 'C')


@batch_compiled(
    INT_ARRAY, ARRAY2, INT_ARRAY, ARRAY2, BOOL_ARRAY, ARRAY2, ARRAY2, ARRAY2,
    INT_ARRAY, ARRAY2, ARRAY2, ARRAY2, ARRAY2, ARRAY2, I8, I8, ARRAY2, ARRAY2, ARRAY2,
    parallel=True,
)  # fmt: skip
def batch_kernel(
    kind, params, fb_kind, fb_params, guard, limits, ratios, sim_limits,
    profile_code, base, coefficients, friction, trajectory, bound, dt_ns, n, state, alpha, out,
):  # fmt: skip
    """`scenario_kernel` for every row, rows in parallel; row i of `out` is scenario i's."""
    for i in prange(kind.shape[0]):
        b, tr, bd, c, f = base[i], trajectory[i], bound[i], coefficients[i], friction[i]
        res = scenario_kernel(
            kind[i], params[i], fb_kind[i], fb_params[i], guard[i],
            limits[i, 0], limits[i, 1], ratios[i, 0], ratios[i, 1],
            sim_limits[i, 0], sim_limits[i, 1], profile_code[i],
            (b[0], b[1], b[2], b[3], b[4], b[5]),
            (c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9], c[10], c[11], c[12]),
            (f[0], f[1], f[2], f[3], f[4]), (tr[0], tr[1], tr[2], tr[3]),
            (bd[0], bd[1], bd[2], bd[3], bd[4], bd[5]), dt_ns, n,
            state[i, 0], state[i, 1], state[i, 2], state[i, 3],
            alpha[i, 0], alpha[i, 1], alpha[i, 2],
        )  # fmt: skip
        for j in range(RESULT_WIDTH):
            out[i, j] = res[j]


def empty_results(rows: int) -> np.ndarray:
    return np.full((rows, RESULT_WIDTH), np.nan)
