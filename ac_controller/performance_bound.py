"""Prescribed performance bound ϑ(t) (paper Eq. 8), no ROS import.

    ϑi(t) = (ϑi0 − ϑi∞) e^(−λi t) + ϑi∞

The DDCP (Eq. 9) asks −ϑi(t) < qi(t) − Pi(t) < ϑi(t) for all t.  The paper calls the
decay rate λi "hi"; it does not give a value.  λ = 0.1 s⁻¹ makes the bound reach
ϑ∞ + 0.25 % of the span by the end of the 60 s move, and matters little for the result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Tuple

from ac_common.compiled import F8, kernel, vector

B6 = vector(6)  # (ϑ10, ϑ20, ϑ1∞, ϑ2∞, λ1, λ2)
BoundVector = Tuple[float, float, float, float, float, float]


@kernel(B6, F8)
def bound_kernel(b, t):
    """(ϑ1, ϑ2, ϑ̇1, ϑ̇2, ϑ̈1, ϑ̈2) at time t [s]: Eq. 8 and its derivatives, compiled."""
    i1, i2, f1, f2, r1, r2 = b
    x1 = (i1 - f1) * math.exp(-r1 * t)
    x2 = (i2 - f2) * math.exp(-r2 * t)
    return (x1 + f1, x2 + f2, -r1 * x1, -r2 * x2, r1 * r1 * x1, r2 * r2 * x2)


@dataclass(frozen=True)
class PerformanceBound:
    """Per-joint shrinking bound; angles in radians, rates in s⁻¹."""

    initial: Tuple[float, float] = (math.radians(10.0), math.radians(8.0))  # ϑ0
    final: Tuple[float, float] = (math.radians(2.0), math.radians(1.0))  # ϑ∞
    decay_rate: Tuple[float, float] = (0.1, 0.1)  # λ

    def validate(self) -> None:
        for i in range(2):
            final, initial, rate = self.final[i], self.initial[i], self.decay_rate[i]
            if not (math.isfinite(final) and final > 0.0):
                raise ValueError(f'bound final value ϑ∞[{i}] must be > 0, got {final!r}')
            if not (math.isfinite(initial) and initial >= final):
                raise ValueError(
                    f'bound initial value ϑ0[{i}] must be ≥ ϑ∞[{i}] = {final!r}, got {initial!r}'
                )
            if not (math.isfinite(rate) and rate >= 0.0):
                raise ValueError(f'bound decay rate λ[{i}] must be ≥ 0, got {rate!r}')

    def evaluate(
        self, t: float
    ) -> Tuple[Tuple[float, float], Tuple[float, float], Tuple[float, float]]:
        """The bound and its derivatives at time t.

        Parameters
        ----------
        t
            Time [s].

        Returns
        -------
        tuple
            (ϑ, ϑ̇, ϑ̈), each a pair over the joints [rad, rad/s, rad/s²].

        References
        ----------
        Eq. 8: ϑ(t) = (ϑ0 − ϑ∞) e^(−λt) + ϑ∞.
        """
        v = bound_kernel(bound_vector(self), t)
        return (v[0], v[1]), (v[2], v[3]), (v[4], v[5])


def bound_vector(bound: PerformanceBound) -> BoundVector:
    """(ϑ10, ϑ20, ϑ1∞, ϑ2∞, λ1, λ2) as floats: the bound as `bound_kernel` takes it."""
    (i1, i2), (f1, f2), (r1, r2) = bound.initial, bound.final, bound.decay_rate
    return (float(i1), float(i2), float(f1), float(f2), float(r1), float(r2))
