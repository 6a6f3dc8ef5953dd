"""The realtime loop's schedule without DDS: deadlines, the sleep/poll/spin split, catch-up.

A hand-driven clock stands for the steady clock: waiting for events advances it by what
the test says a wait (or a callback) took, and the tight loop advances it 1 µs a look.
"""

from __future__ import annotations

import itertools

import pytest
from test_supervisor import FakeGraph

from ac_common.interface import JOINT_NAMES
from ac_common.parameter_spec import resolve
from ac_sim.drivers import (
    MAX_CATCH_UP,
    POLL_GUARD_NS,
    SLEEP_MARGIN_NS,
    Housekeeping,
    PlantStepper,
    RealtimeLoop,
    RealtimeSchedule,
    WaitAction,
    wait_action,
)
from ac_sim.parameters import SIM_SPECS, build_options, build_plant
from ac_sim.plant_report import median_of_sorted, plant_report
from ac_sim.supervisor import PlantSupervisor, StateSample

DT_NS = 1_000_000
US = 1_000


class HandClock:
    """Steady time [ns] that moves only when the test (or a look at it) moves it."""

    def __init__(self, now_ns: int = 0, tick_ns: int = US):
        self.now_ns, self.tick_ns = now_ns, tick_ns

    def __call__(self) -> int:
        self.now_ns += self.tick_ns  # a look at the clock takes a little time
        return self.now_ns


@pytest.mark.parametrize('t0', [0, 123_456_789])
@pytest.mark.parametrize('k', [0, 1, 999])
def test_a_step_is_due_exactly_at_t0_plus_k_plus_one_dt(t0, k):
    schedule = RealtimeSchedule(DT_NS)
    schedule.start(t0)
    due = schedule.next_due_ns(k)
    assert due == t0 + (k + 1) * DT_NS
    assert not schedule.due(due - 1, k) and schedule.due(due, k)


@pytest.mark.parametrize(
    'left_ns, expected',
    [
        (DT_NS, (WaitAction.SLEEP, DT_NS - SLEEP_MARGIN_NS)),
        (SLEEP_MARGIN_NS + 1, (WaitAction.SLEEP, 1)),
        (SLEEP_MARGIN_NS, (WaitAction.POLL, 0)),
        (POLL_GUARD_NS + 1, (WaitAction.POLL, 0)),
        (POLL_GUARD_NS, (WaitAction.SPIN, POLL_GUARD_NS)),
        (1, (WaitAction.SPIN, 1)),
        (0, (WaitAction.STEP, 0)),
        (-5 * DT_NS, (WaitAction.STEP, 0)),
    ],
)
def test_the_wait_sleeps_to_the_margin_polls_to_the_guard_and_spins_the_rest(left_ns, expected):
    due = 50 * DT_NS
    assert wait_action(due - left_ns, due) == expected


def test_the_margins_leave_room_for_a_poll_between_sleeping_and_spinning():
    assert 0 < POLL_GUARD_NS < SLEEP_MARGIN_NS < DT_NS


def realtime_supervisor():
    values = resolve(SIM_SPECS, {'duration': 1.0, 'mode': 'realtime', 'command_timeout': 0.5})
    sup = PlantSupervisor(
        PlantStepper(build_plant(values), build_options(values)), 1000, FakeGraph(), 0
    )
    sup.try_start(True, 0)
    sup.on_command(0, list(JOINT_NAMES), [1.0, 2.0], [], [], 0)  # t0 = 0
    assert sup.wall_clock
    return sup


class Loop:
    """The node's loop around a supervisor, on a hand clock.

    A sleep ends `late_wakeups_ns` (in turn) after what it asked for, a poll takes
    `poll_ns`; `stalls_ns` {steps taken: ns} adds a stall to the first wait after that step.
    """

    def __init__(self, sup, late_wakeups_ns=(0,), poll_ns=40 * US, stalls_ns=None):
        self.sup, self.clock = sup, HandClock()
        self.late = itertools.cycle(late_wakeups_ns)
        self.poll_ns, self.stalls = poll_ns, dict(stalls_ns or {})
        self.loop = RealtimeLoop()
        self.actions = []
        self.step_times = []  # clock when each step was taken
        self.waited = []  # the waits asked for [s]

    def wait_for_events(self, seconds: float) -> None:
        self.waited.append(seconds)
        cost = round(seconds * 1e9) + next(self.late) if seconds > 0 else self.poll_ns
        self.clock.now_ns += cost + self.stalls.pop(len(self.step_times), 0)

    def step(self) -> None:
        at = self.clock.now_ns
        outputs = self.sup.realtime_tick(self.clock).outputs
        self.step_times += [at] * sum(isinstance(o, StateSample) for o in outputs)

    def run(self, steps: int) -> None:
        while len(self.step_times) < steps:
            due = self.sup.schedule.next_due_ns(self.sup.plant.step_index)
            self.actions.append(
                self.loop.pass_once(self.clock, due, self.wait_for_events, self.step)
            )


def test_every_step_is_taken_at_its_deadline_when_the_wake_ups_are_within_the_margin():
    sup = realtime_supervisor()
    # Sleeps end 0–150 µs late and polls take 40 µs: within the margin and the guard.
    loop = Loop(sup, late_wakeups_ns=(0, 50 * US, 150 * US, 20 * US))
    loop.run(100)
    assert loop.step_times == [(k + 1) * DT_NS for k in range(100)]
    # The step reads the clock once more (1 µs on the hand clock): lateness 1 µs, jitter 0.
    assert set(sup.window.lateness) == {1.0} and set(sup.window.jitter) == {0.0}
    assert sup.schedule.overruns == 0
    assert {WaitAction.SLEEP, WaitAction.POLL, WaitAction.SPIN} <= set(loop.actions)
    assert WaitAction.STEP not in loop.actions  # never late, so never a step straight away
    assert max(loop.waited) <= (DT_NS - SLEEP_MARGIN_NS) / 1e9
    # The 1 Hz report carries the window's median besides mean, p99 and max.
    values = dict(plant_report(sup, loop.clock.now_ns).values)
    assert values['period_jitter_p50_us'] == '0.0' and values['step_lateness_p50_us'] == '1.0'


@pytest.mark.parametrize(
    'samples, median',
    [([], None), ([5.0], 5.0), ([1.0, 2.0, 3.0, 4.0], 2.0), ([1.0, 9.0, 9.5], 9.0)],
)
def test_the_median_is_the_nearest_rank_50th_percentile(samples, median):
    assert median_of_sorted(samples) == median


def test_a_wake_up_later_than_the_margin_makes_that_step_late_and_no_other():
    sup = realtime_supervisor()
    # The tenth sleep ends 200 µs after the deadline; the others on time.
    loop = Loop(sup, late_wakeups_ns=(0,) * 9 + (SLEEP_MARGIN_NS + 200 * US,) + (0,) * 100)
    loop.run(30)
    lateness = [t - (k + 1) * DT_NS for k, t in enumerate(loop.step_times)]
    late = [d for d in lateness if d]
    assert len(late) == 1 and 200 * US < late[0] < 210 * US  # plus two looks at the clock
    assert sup.schedule.overruns == 0


def test_a_stall_is_caught_up_at_once_and_the_schedule_does_not_move():
    sup = realtime_supervisor()
    # The wait after step 3 (a sleep to 3.7 ms) takes 5.1 ms more: a long callback.
    loop = Loop(sup, stalls_ns={3: 5_100 * US})
    loop.run(12)
    # At 8.8 ms the steps due at 4, 5, 6, 7 and 8 ms are taken at once, in one catch-up.
    caught_up = loop.step_times[3:8]
    assert len(set(caught_up)) == 1 and 8_800 * US <= caught_up[0] < 9 * DT_NS
    # The schedule did not move: the steps after it are at t0 + (k+1)·dt again.
    assert loop.step_times[8:] == [(k + 1) * DT_NS for k in range(8, 12)]
    assert sup.schedule.overruns == 0 and sup.schedule.dropped_steps == 0


def test_a_late_step_first_takes_the_events_that_came_meanwhile():
    loop, clock = RealtimeLoop(), HandClock()
    calls = []
    due = DT_NS
    clock.now_ns = due + 400 * US  # the deadline passed while the last step ran
    loop.polled = False
    action = loop.pass_once(clock, due, lambda s: calls.append(s), lambda: calls.append('step'))
    assert action is WaitAction.POLL and calls == [0.0]
    action = loop.pass_once(clock, due, lambda s: calls.append(s), lambda: calls.append('step'))
    assert action is WaitAction.STEP and calls == [0.0, 'step'] and not loop.polled


def test_a_lag_beyond_max_catch_up_is_dropped_and_counted_as_one_overrun():
    sup = realtime_supervisor()
    loop = Loop(sup, stalls_ns={1: (MAX_CATCH_UP + 7) * DT_NS})
    loop.run(1 + MAX_CATCH_UP + 3)
    assert sup.schedule.overruns == 1 and sup.schedule.dropped_steps == 7
    # The schedule moved by the dropped steps; the loop steps on the new grid, exactly.
    t0 = sup.schedule.t0_ns
    assert t0 == 7 * DT_NS
    k = sup.plant.step_index
    assert loop.step_times[-3:] == [t0 + j * DT_NS for j in (k - 2, k - 1, k)]


def test_housekeeping_runs_the_most_overdue_task_once_and_books_it_a_period_later():
    work = Housekeeping([100 * DT_NS, 125 * DT_NS, 1000 * DT_NS], now_ns=0)
    assert work.take_due(100 * DT_NS - 1) is None
    assert work.take_due(100 * DT_NS) == 0
    assert work.take_due(100 * DT_NS) is None  # one task per step
    # Both due at 1000 ms: the one due earlier goes first, the other a step later.
    assert work.next_ns[1] == 125 * DT_NS
    assert work.take_due(1000 * DT_NS) == 1
    assert work.next_ns[1] == 1125 * DT_NS
    assert work.take_due(1000 * DT_NS + DT_NS) == 0
    assert work.take_due(1000 * DT_NS + 2 * DT_NS) == 2
    assert work.take_due(1000 * DT_NS + 3 * DT_NS) is None
