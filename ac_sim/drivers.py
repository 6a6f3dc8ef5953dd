"""How the plant steps: one physics step, the lockstep report schedule, the real-time schedule.

No ROS import.  Times are steady-clock nanoseconds passed in by the caller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

from ac_common.crane_model import CranePlant
from ac_common.types import Vector2
from ac_sim.parameters import PlantOptions
from ac_sim.plant_guard import add, saturate

REPORT_PERIOD_NS = 1_000_000_000  # /diagnostics period (wall in realtime, simulated in lockstep)
MAX_CATCH_UP = 50  # realtime: steps run at once after a late tick; more lag is dropped (overrun)


@dataclass(frozen=True)
class StepOutcome:
    """What one step did: the applied (clipped) effort, and why it failed if it did."""

    applied: Vector2
    saturated: bool
    disturbed: bool
    diverged: Optional[str] = None  # the run must stop: the state would not be finite


class PlantStepper:
    """Clip, add the disturbance, integrate one RK4 step; never leaves a non-finite state.

    Parameters
    ----------
    plant
        The integrated plant (its state and step index advance here).
    options
        Effort limits and disturbance.
    """

    def __init__(self, plant: CranePlant, options: PlantOptions):
        self.plant = plant
        self.options = options

    def advance(self, command: Vector2) -> StepOutcome:
        """Apply `command` over one step.

        Returns
        -------
        StepOutcome
            On divergence the plant is put back to the state before the step.
        """
        plant = self.plant
        u, hit = saturate(command, self.options.effort_limit)
        w = self.options.disturbance.over_step(plant.stamp_ns, plant.dt_ns)
        previous = plant.state
        try:
            plant.step(*add(u, w))
            s = plant.state
            finite = all(math.isfinite(v) for v in (s.q1, s.q2, s.dq1, s.dq2))
        except (ValueError, ArithmeticError):  # sin/cos of inf, overflow inside a stage
            finite = False
        diverged = None
        if not finite:
            plant.state, plant.step_index = previous, plant.step_index - 1
            diverged = (
                f'the integration diverged at t = {plant.stamp_ns / 1e9:.3f} s '
                f'under u = {u!r} N·m; the run is stopped'
            )
        return StepOutcome(u, hit[0] or hit[1], w is not None, diverged)


class LockstepReports:
    """When the last report went out; lockstep reports follow simulated seconds, and the last."""

    def __init__(self, now_ns: int) -> None:
        self.next_stamp_ns = REPORT_PERIOD_NS
        self.last_wall_ns = now_ns

    def due(self, stamp_ns: int, finished: bool) -> bool:
        """True when the state at `stamp_ns` should be followed by a report (and books it).

        Parameters
        ----------
        stamp_ns
            Stamp of the state just published.
        finished
            True when it is the last state.
        """
        if stamp_ns < self.next_stamp_ns and not finished:
            return False
        self.next_stamp_ns = (stamp_ns // REPORT_PERIOD_NS + 1) * REPORT_PERIOD_NS
        return True


@dataclass
class ZeroOrderHold:
    """The last accepted command: its stamp; realtime: the effort held and when it arrived."""

    command: Optional[Vector2] = None
    since_ns: int = 0  # steady ns it arrived (or the loop started)
    stamp_ns: Optional[int] = None  # stamp of the newest accepted command

    def hold(self, command: Vector2, now_ns: int) -> None:
        self.command, self.since_ns = command, now_ns

    def age_ns(self, now_ns: int) -> int:
        return now_ns - self.since_ns


class RealtimeSchedule:
    """Step k → k+1 is due at t0 + (k+1)·dt; drift does not accumulate, lag is caught up.

    A lag beyond MAX_CATCH_UP steps is dropped (the schedule moves) and counted as an overrun.

    Parameters
    ----------
    dt_ns
        The step [ns].
    """

    def __init__(self, dt_ns: int):
        self.dt_ns = dt_ns
        self.t0_ns = 0
        self.last_exec_ns: Optional[int] = None
        self.overruns = 0
        self.dropped_steps = 0

    def start(self, now_ns: int) -> None:
        """State 0's command arrived at `now_ns`: step 0 → 1 is due one dt later."""
        self.t0_ns = now_ns

    def pause(self, now_ns: int, step_index: int) -> None:
        """Move the schedule with the wall clock, so that nothing is caught up after a pause."""
        self.t0_ns = now_ns - step_index * self.dt_ns
        self.last_exec_ns = None

    def due(self, now_ns: int, step_index: int) -> bool:
        """True when step `step_index` → `step_index` + 1 is due at `now_ns`."""
        return step_index < (now_ns - self.t0_ns) // self.dt_ns

    def record(self, now_ns: int, step_index: int) -> Tuple[float, Optional[float]]:
        """Book a step run at `now_ns`.

        Returns
        -------
        tuple
            (lateness, jitter) in µs; jitter is None for the first step after a start or pause.
        """
        scheduled = self.t0_ns + (step_index + 1) * self.dt_ns
        jitter = None
        if self.last_exec_ns is not None:
            jitter = abs(now_ns - self.last_exec_ns - self.dt_ns) / 1e3
        self.last_exec_ns = now_ns
        return (now_ns - scheduled) / 1e3, jitter

    def drop_lag(self, now_ns: int, step_index: int) -> int:
        """Steps still behind after a catch-up: dropped and counted.  Returns how many."""
        behind = (now_ns - self.t0_ns) // self.dt_ns - step_index
        if behind <= 0:
            return 0
        self.overruns += 1
        self.dropped_steps += behind
        self.t0_ns += behind * self.dt_ns
        return behind
