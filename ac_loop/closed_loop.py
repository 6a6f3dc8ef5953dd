"""Offline closed loop: plant + trajectory + controller in one loop, no DDS.

The ground truth the node graph must reproduce; it fixes the discretisation every loop
shares (docs/design.md): t_k = k·dt in integer ns, u_k held over [t_k, t_k + dt], RK4 with
stage-time parameters, forward-Euler α̃.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import List, Optional

import numpy as np

from ac_common.crane_model import (
    NOMINAL_PARAMETERS,
    CraneParameters,
    CranePlant,
    CraneState,
    make_profile,
)
from ac_common.stamps import NANOSECONDS_PER_SECOND, stamp_seconds, step_count
from ac_controller.adcbc import AdaptiveController, ControlOutput
from ac_trajectory.cycloid import CycloidTrajectory


def paper_initial_state() -> CraneState:
    """Sec. 5.2: q(0) = (10°, 118°), q̇(0) = (0.01, 0.01) °/s."""
    return CraneState(
        math.radians(10.0), math.radians(118.0), math.radians(0.01), math.radians(0.01)
    )


@dataclass(frozen=True)
class Scenario:
    """A closed-loop run: plant, initial state, reference, step and length."""

    dt_ns: int = 1_000_000
    duration: float = 60.0
    initial_state: CraneState = field(default_factory=paper_initial_state)
    uncertainty_profile: str = 'paper_sec52'
    plant: CraneParameters = NOMINAL_PARAMETERS
    trajectory: CycloidTrajectory = CycloidTrajectory()

    @property
    def step_count(self) -> int:
        """Number of control steps; the run has step_count + 1 states."""
        return step_count(self.duration, self.dt_ns)

    def validate(self) -> None:
        if self.dt_ns <= 0:
            raise ValueError(f'dt must be > 0, got {self.dt_ns} ns')
        if not (math.isfinite(self.duration) and self.duration > 0.0):
            raise ValueError(f'duration must be > 0, got {self.duration!r}')
        s = self.initial_state
        if not all(math.isfinite(v) for v in (s.q1, s.q2, s.dq1, s.dq2)):
            raise ValueError(f'initial state must be finite, got {s!r}')
        self.plant.validate()
        self.trajectory.validate()
        make_profile(self.uncertainty_profile, self.plant)


@dataclass
class ClosedLoopResult:
    """Arrays over the run: states have step_count + 1 rows, commands step_count."""

    stamp_ns: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    reference: np.ndarray
    bound: np.ndarray
    effort: np.ndarray
    alpha: np.ndarray  # α̃ used at each control step
    outputs: List[ControlOutput]

    @property
    def time(self) -> np.ndarray:
        return self.stamp_ns / NANOSECONDS_PER_SECOND

    @property
    def error(self) -> np.ndarray:
        return self.position - self.reference

    def max_bound_ratio(self) -> np.ndarray:
        """Max over t of |e_i|/ϑ_i per joint (< 1 means the DDCP held)."""
        return np.max(np.abs(self.error) / self.bound, axis=0)


def run_closed_loop(
    scenario: Scenario, law, keep_outputs: bool = False, steps: Optional[int] = None
) -> ClosedLoopResult:
    """Simulate `scenario` under a control law, in the discretisation every loop shares.

    Parameters
    ----------
    scenario
        Plant, uncertainty profile, initial state, trajectory, dt and duration.
    law
        A control law, called as `law(t, q, dq, reference, alpha)` (`ControlLaw`).
    keep_outputs
        Keep every step's ControlOutput too.
    steps
        Stop after this many steps (default: the scenario's duration).

    Returns
    -------
    ClosedLoopResult
        Stamps, states, references, bounds, efforts and α̃ of every step.
    """
    scenario.validate()
    plant = CranePlant(
        make_profile(scenario.uncertainty_profile, scenario.plant),
        scenario.dt_ns,
        scenario.initial_state,
    )
    controller = AdaptiveController(law)
    trajectory = scenario.trajectory
    bound = law.bound
    n = scenario.step_count if steps is None else steps

    stamps = np.arange(n + 1, dtype=np.int64) * scenario.dt_ns
    pos = np.empty((n + 1, 2))
    vel = np.empty((n + 1, 2))
    ref = np.empty((n + 1, 2))
    bnd = np.empty((n + 1, 2))
    eff = np.empty((n, 2))
    alphas = np.empty((n, 3))
    outputs: List[ControlOutput] = []

    for k in range(n + 1):
        stamp = plant.stamp_ns
        t = stamp_seconds(stamp)
        sample = trajectory.sample(t)
        state = plant.state
        pos[k] = (state.q1, state.q2)
        vel[k] = (state.dq1, state.dq2)
        ref[k] = sample.position
        bnd[k] = bound.evaluate(t)[0]
        if k == n:
            break
        out = controller.update(stamp, (state.q1, state.q2), (state.dq1, state.dq2), sample)
        if keep_outputs:
            outputs.append(out)
        eff[k] = out.effort
        alphas[k] = controller.alpha
        plant.step(*out.effort)
    return ClosedLoopResult(stamps, pos, vel, ref, bnd, eff, alphas, outputs)
