"""What stands between a control law and the actuators (no ROS import).

`GuardedLaw` wraps any law of this package and guarantees three things:

- **The bound left, or about to be.**  The diffeomorphism (Eq. 10) is undefined at
  |e_i| = ϑ_i, and Θᴺ = Mᴺ·diag(ϑs) vanishes there, so near the bound the ADCBC input is
  finite only through clamping and is not a usable command.  For the laws built on the
  diffeomorphism (adcbc, cbc), when max_i |e_i|/ϑ_i reaches `enter_ratio` the guard hands
  control to the fall-back law — PD with nominal gravity compensation, defined for any
  error — until the ratio is back below `exit_ratio` (hysteresis, so it does not chatter
  between the two).  α̃ is frozen meanwhile (the fall-back's dα̃/dt is 0) and the
  adaptation resumes from where it stopped.  Every output says whether it came from the
  fall-back (`fallback_active`), so the event is visible on /ac/controller_state and in a
  bag.  The Sec. 5.2 run never comes near: its largest ratio is 0.65.
- **Actuator limits.**  The effort is clipped to ±`effort_limit` (`saturated` says so).
- **Never a non-finite command.**  Should a law return NaN or ±inf, or overflow, for
  finite inputs, the fall-back law's output is used instead, and the clipping maps what
  is left (an infinite PD term) onto the limits.

The guard is part of the law the node and the offline tools build (`build_law`), so the
regression check replays it exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ac_controller.adcbc import ControlOutput
from ac_common.types import Vector2, Vector3
from ac_common.types import ReferenceSample


@dataclass(frozen=True)
class SafetyLimits:
    """Effort limits [N·m] and the bound ratios where the fall-back law takes over and hands back.

    Default limits are about five and eight times the largest torques of the paper's
    comparison among the laws that keep the bound (2.2e5 and 1.2e4 N·m, SMC's).
    """

    effort_limit: Vector2 = (1e6, 1e5)
    enter_ratio: float = 0.99
    exit_ratio: float = 0.9

    def validate(self) -> None:
        for i, limit in enumerate(self.effort_limit):
            if not (math.isfinite(limit) and limit > 0.0):
                raise ValueError(f'effort_limit[{i}] must be a positive finite torque, got {limit!r}')
        if not (0.0 < self.exit_ratio < self.enter_ratio <= 1.0):
            raise ValueError(f'fallback ratios need 0 < fallback_exit_ratio ({self.exit_ratio!r}) < '
                             f'fallback_enter_ratio ({self.enter_ratio!r}) ≤ 1')


class GuardedLaw:
    """A law with a fall-back near the bound, effort limits and a finite-output guarantee."""

    def __init__(self, law, fallback, limits: SafetyLimits = SafetyLimits(), guard_bound: bool = True):
        limits.validate()
        self.law = law
        self.fallback = fallback
        self.limits = limits
        self.guard_bound = guard_bound
        self.model, self.bound, self.gains = law.model, law.bound, law.gains
        self.adaptive = getattr(law, 'adaptive', False)  # the fall-back never adapts
        self.fallback_active = False

    def __call__(self, t: float, q: Vector2, dq: Vector2, ref: ReferenceSample,
                 alpha: Vector3) -> ControlOutput:
        # The law runs first: it is finite up to the bound (the ratio is clamped below 1
        # there), and its own e and ϑ give the ratio without evaluating ϑ(t) twice.
        try:
            out = self.law(t, q, dq, ref, alpha)
        except ArithmeticError:  # absurd but finite inputs (overflow): the fall-back is defined
            out = None
        use_fallback = False
        if out is None:
            self.fallback_active = use_fallback = self.guard_bound
        elif self.guard_bound:
            ratio = 1.0 - out.margin
            if self.fallback_active:
                self.fallback_active = not ratio < self.limits.exit_ratio
            else:
                self.fallback_active = ratio >= self.limits.enter_ratio
            use_fallback = self.fallback_active
        if out is None or use_fallback or not (math.isfinite(out.effort[0]) and math.isfinite(out.effort[1])):
            out = self.fallback(t, q, dq, ref, alpha)
            use_fallback = True
        u1, u2 = out.effort
        l1, l2 = self.limits.effort_limit
        clipped = (max(-l1, min(l1, u1)), max(-l2, min(l2, u2)))
        saturated = clipped != (u1, u2)
        if use_fallback or saturated:
            return replace(out, effort=clipped, fallback_active=use_fallback, saturated=saturated)
        return out
