"""How the plant steps: one physics step, the lockstep report schedule, the real-time schedule.

No ROS import.  Times are steady-clock nanoseconds passed in by the caller.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass
from typing import Callable, Optional, Sequence, Tuple

from ac_common.crane_model import CranePlant
from ac_common.plant_effects import PlantCore
from ac_common.types import Vector2
from ac_sim.parameters import PlantOptions

REPORT_PERIOD_NS = 1_000_000_000  # /diagnostics period (wall in realtime, simulated in lockstep)
MAX_CATCH_UP = 50  # realtime: steps run at once after a late tick; more lag is dropped (overrun)
# Realtime: a timed wait wakes 50–150 µs late here (timer slack 1 ns), so the plant sleeps
# until SLEEP_MARGIN_NS before a step is due, then polls its executor (a poll and the
# callback it runs take 30–100 µs) until POLL_GUARD_NS before, and waits out the rest in a
# tight loop.  A wider margin burns CPU the other nodes need: 300 µs made the latency
# worse on a busy 2-core machine, and no better under SCHED_FIFO.
SLEEP_MARGIN_NS = 200_000
POLL_GUARD_NS = 100_000


@dataclass(frozen=True)
class StepOutcome:
    """What one step did: the applied (clipped) effort, and why it failed if it did."""

    applied: Vector2
    saturated: bool
    disturbed: bool
    diverged: Optional[str] = None  # the run must stop: the state would not be finite


class PlantStepper:
    """The core's step and measurement (`PlantCore`); never leaves a non-finite state.

    The step is the actuator, the effort limit, the disturbance and RK4 with friction.

    Parameters
    ----------
    plant
        The integrated plant (its state and step index advance here).
    options
        The plant's effects (`options.effects`).
    """

    def __init__(self, plant: CranePlant, options: PlantOptions):
        self.plant = plant
        self.options = options
        # The options' limit and disturbance are the ones the node reports on.
        effects = dataclasses.replace(
            options.effects, effort_limit=options.effort_limit, disturbance=options.disturbance
        )
        self.core = PlantCore(plant, effects)

    def measured(self) -> Tuple[float, float, float, float]:
        """What /joint_states says of the current state (the same reading for a re-send)."""
        return self.core.measured()

    def advance(self, command: Vector2) -> StepOutcome:
        """Apply `command` over one step.

        Returns
        -------
        StepOutcome
            On divergence the plant is put back to the state before the step.
        """
        plant = self.plant
        diverged = None
        try:
            applied = self.core.step(command)
            s = plant.state
            finite = all(math.isfinite(v) for v in (s.q1, s.q2, s.dq1, s.dq2))
        except (ValueError, ArithmeticError):  # sin/cos of inf, overflow inside a stage
            applied, finite = self.core.actuate(command)[0], False
        if not finite:
            self.core.restore()
            diverged = (
                f'the integration diverged at t = {plant.stamp_ns / 1e9:.3f} s '
                f'under u = {applied.effort!r} N·m; the run is stopped'
            )
        return StepOutcome(applied.effort, applied.saturated, applied.disturbed, diverged)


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

    def next_due_ns(self, step_index: int) -> int:
        """The steady time step `step_index` → `step_index` + 1 is due: t0 + (k+1)·dt."""
        return self.t0_ns + (step_index + 1) * self.dt_ns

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


class WaitAction(enum.Enum):
    """What the realtime loop does next to take a step exactly when it is due."""

    SLEEP = 'sleep'  # wait for events, at most the time given
    POLL = 'poll'  # handle the events already there, without waiting
    SPIN = 'spin'  # wait in a tight loop, events left for after the step
    STEP = 'step'  # the step is due: take it now


def wait_action(
    now_ns: int,
    due_ns: int,
    sleep_margin_ns: int = SLEEP_MARGIN_NS,
    poll_guard_ns: int = POLL_GUARD_NS,
) -> Tuple[WaitAction, int]:
    """The sleep/poll/spin split before a deadline.

    Parameters
    ----------
    now_ns, due_ns
        Steady time now and when the next step is due [ns].
    sleep_margin_ns
        Stop sleeping this long before the deadline (a wake-up comes late).
    poll_guard_ns
        Stop polling this long before it (a poll, or the callback it runs, takes time).

    Returns
    -------
    tuple
        (action, ns): for SLEEP how long to sleep at most, for SPIN how long to spin;
        0 otherwise.
    """
    left = due_ns - now_ns
    if left <= 0:
        return WaitAction.STEP, 0
    if left > sleep_margin_ns:
        return WaitAction.SLEEP, left - sleep_margin_ns
    if left > poll_guard_ns:
        return WaitAction.POLL, 0
    return WaitAction.SPIN, left


class Housekeeping:
    """Periodic work the realtime loop runs right after a step, where the period has slack.

    An rclpy timer fires at its own phase, and a callback of a few hundred µs that starts
    just before a deadline makes that step late; 10 graph checks a second are 1 % of the
    steps.  Here at most one task runs per step, the most overdue first.

    Parameters
    ----------
    periods_ns
        The tasks' periods [ns], by task index.
    now_ns
        Steady time the tasks start from: each is first due one period later.
    """

    def __init__(self, periods_ns: Sequence[int], now_ns: int):
        self.periods_ns = list(periods_ns)
        self.next_ns = [now_ns + p for p in self.periods_ns]

    def take_due(self, now_ns: int) -> Optional[int]:
        """The index of the task to run now (booked again a period later), or None."""
        due = [i for i, at in enumerate(self.next_ns) if at <= now_ns]
        if not due:
            return None
        task = min(due, key=lambda i: self.next_ns[i])
        self.next_ns[task] = now_ns + self.periods_ns[task]
        return task


class RealtimeLoop:
    """The realtime loop's passes towards each step (`wait_action`), and one rule besides.

    Between two steps the loop always handles the events that came meanwhile: a late
    step (the deadline passed during the last one) first polls once, so that a loop that
    runs behind still takes the commands in, rather than stepping on stale ones.
    """

    def __init__(self) -> None:
        self.polled = True  # events were handled since the last step

    def pass_once(
        self,
        clock: Callable[[], int],
        due_ns: int,
        wait_for_events: Callable[[float], None],
        step: Callable[[], None],
    ) -> WaitAction:
        """One pass towards the step due at `due_ns`.

        Parameters
        ----------
        clock
            Steady time [ns].
        due_ns
            When the next step is due.
        wait_for_events
            Handle events, waiting for them at most this long [s] (0: only those there).
        step
            Take the step; called once the clock has reached `due_ns`.

        Returns
        -------
        WaitAction
            What the pass did.
        """
        action, ns = wait_action(clock(), due_ns)
        if action is WaitAction.STEP and not self.polled:
            action, ns = WaitAction.POLL, 0
        if action is WaitAction.SLEEP or action is WaitAction.POLL:
            wait_for_events(ns / 1e9)
            self.polled = True
            return action
        while clock() < due_ns:
            pass  # the last stretch: a sleep would wake too late
        step()
        self.polled = False
        return action
