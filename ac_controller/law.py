"""The one interface every control law and the safety layer offer (no ROS import)."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from ac_common.crane_model import CraneParameters
from ac_common.types import ReferenceSample, Vector2, Vector3
from ac_controller.adcbc import ControllerGains, ControlOutput
from ac_controller.performance_bound import PerformanceBound

__all__ = ['ControlLaw']


@runtime_checkable
class ControlLaw(Protocol):
    """A control law: one evaluation per step, retuned by swapping its gains.

    Attributes
    ----------
    model
        The nominal crane model (superscript N in the paper).
    bound
        The performance bound ϑ(t) (Eq. 8), for the margin and the diagnostics.
    gains
        The constraint-based gains (Eqs. 16–34); `initial_adaptive_gain` gives α̃(t0).
    adaptive
        Whether the law advances α̃ (Eq. 34); only then does k2·dt < 1 matter.
    """

    model: CraneParameters
    bound: PerformanceBound
    gains: ControllerGains
    adaptive: bool

    def __call__(
        self, t: float, q: Vector2, dq: Vector2, ref: ReferenceSample, alpha: Vector3
    ) -> ControlOutput:
        """The effort and every inner quantity at time `t` [s] for the state (q, q̇)."""
        ...

    def retune(self, gains: ControllerGains) -> None:
        """Use `gains` from the next evaluation on; ValueError (naming the gain) if invalid."""
        ...
