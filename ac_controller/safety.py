"""What stands between a control law and the actuators (no ROS import).

`GuardedLaw` hands control to PD + gravity near the bound (with hysteresis,
`FallbackSwitch`), clips the effort to the limits and never returns a non-finite
command.  Design notes in docs/notes_controller.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ac_common.types import ReferenceSample, Vector2, Vector3
from ac_controller.adcbc import ControlOutput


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
                raise ValueError(
                    f'effort_limit[{i}] must be a positive finite torque, got {limit!r}'
                )
        if not (0.0 < self.exit_ratio < self.enter_ratio <= 1.0):
            raise ValueError(
                f'fallback ratios need 0 < fallback_exit_ratio ({self.exit_ratio!r}) < '
                f'fallback_enter_ratio ({self.enter_ratio!r}) ≤ 1'
            )


class FallbackSwitch:
    """The one place of the fall-back hysteresis: on at `enter_ratio`, off below `exit_ratio`.

    The ratio is max_i |e_i|/ϑ_i; the gap between the two thresholds keeps control from
    chattering between the law and the fall-back.
    """

    def __init__(self, limits: SafetyLimits):
        self.limits = limits
        self.active = False

    def update(self, ratio: float) -> bool:
        """Whether the fall-back is in control at this `ratio`."""
        if self.active:
            self.active = not ratio < self.limits.exit_ratio
        else:
            self.active = ratio >= self.limits.enter_ratio
        return self.active

    def engage(self) -> None:
        """The law failed (overflow): the fall-back takes over until the ratio is low again."""
        self.active = True


class GuardedLaw:
    """A law with a fall-back near the bound, effort limits and a finite-output guarantee.

    Parameters
    ----------
    law
        The guarded `ControlLaw`.
    fallback
        The law used near the bound or when `law` fails (PD + gravity).
    limits
        Effort limits and the fall-back ratios.
    guard_bound
        Whether the fall-back takes over near the bound (the laws built on the
        diffeomorphism of Eq. 10, which is undefined at |e_i| = ϑ_i).
    """

    def __init__(
        self, law, fallback, limits: SafetyLimits = SafetyLimits(), guard_bound: bool = True
    ):
        limits.validate()
        self.law = law
        self.fallback = fallback
        self.limits = limits
        self.guard_bound = guard_bound
        self.switch = FallbackSwitch(limits)
        self.model, self.bound, self.gains = law.model, law.bound, law.gains
        self.adaptive = getattr(law, 'adaptive', False)  # the fall-back never adapts

    @property
    def fallback_active(self) -> bool:
        """Whether the fall-back law is in control (the hysteresis state)."""
        return self.switch.active

    def retune(self, gains) -> None:
        """Swap the gains of the law and of the fall-back; the hysteresis state is kept."""
        self.law.retune(gains)
        self.fallback.retune(gains)
        self.gains = gains

    def __call__(
        self, t: float, q: Vector2, dq: Vector2, ref: ReferenceSample, alpha: Vector3
    ) -> ControlOutput:
        # The law runs first: it is finite up to the bound (the ratio is clamped below 1
        # there), and its own e and ϑ give the ratio without evaluating ϑ(t) twice.
        try:
            out = self.law(t, q, dq, ref, alpha)
        except ArithmeticError:  # absurd but finite inputs (overflow): the fall-back is defined
            out = None
        use_fallback = False
        if out is None:
            if self.guard_bound:
                self.switch.engage()
                use_fallback = True
        elif self.guard_bound:
            use_fallback = self.switch.update(1.0 - out.margin)
        if out is None or use_fallback or not _finite_effort(out):
            out = self.fallback(t, q, dq, ref, alpha)
            use_fallback = True
        u1, u2 = out.effort
        l1, l2 = self.limits.effort_limit
        if not use_fallback and -l1 <= u1 <= l1 and -l2 <= u2 <= l2:
            return out  # the common case: the law's own output, inside the limits
        clipped = (max(-l1, min(l1, u1)), max(-l2, min(l2, u2)))
        saturated = clipped != (u1, u2)
        if use_fallback or saturated:
            return replace(out, effort=clipped, fallback_active=use_fallback, saturated=saturated)
        return out


def _finite_effort(out: ControlOutput) -> bool:
    return math.isfinite(out.effort[0]) and math.isfinite(out.effort[1])
