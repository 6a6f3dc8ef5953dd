"""The plant's pure guards: safe effort, saturation, disturbance, command rules, options."""

from __future__ import annotations

import math

import pytest

from ac_common.crane_model import (
    NOMINAL_PARAMETERS,
    CranePlant,
    CraneState,
    gravity_vector,
    kinetic_energy,
    nominal_profile,
)
from ac_common.parameter_spec import ParameterValueError, resolve
from ac_sim.parameters import SIM_SPECS, build_options
from ac_sim.plant_guard import (
    REJECT_ANSWERED,
    REJECT_FUTURE,
    REJECT_JOINTS,
    REJECT_LENGTH,
    REJECT_NON_FINITE,
    REJECT_NOT_A_STATE,
    REJECT_TOO_OLD,
    UNKNOWN_NODE_NAME,
    CommandError,
    Disturbance,
    add,
    controller_conflict,
    lockstep_stamp_rule,
    parse_effort,
    realtime_stamp_rule,
    safe_effort,
    saturate,
    window_stats,
)

DAMPING = build_options(resolve(SIM_SPECS, {})).safe_damping
DT_NS = 1_000_000


def run_safe(state: CraneState, steps: int):
    plant = CranePlant(nominal_profile(), DT_NS, state)
    states = [plant.state]
    for _ in range(steps):
        s = plant.state
        plant.step(*safe_effort(NOMINAL_PARAMETERS, (s.q1, s.q2), (s.dq1, s.dq2), DAMPING))
        states.append(plant.state)
    return states


@pytest.mark.parametrize('q', [(math.radians(10.0), math.radians(118.0)), (0.3, 1.2), (-0.2, 2.5)])
def test_safe_effort_holds_the_nominal_plant_at_rest(q):
    """At rest u = Gᴺ(q) cancels gravity exactly: q̈ = 0, the state does not move."""
    state = CraneState(q[0], q[1], 0.0, 0.0)
    assert safe_effort(NOMINAL_PARAMETERS, q, (0.0, 0.0), DAMPING) == gravity_vector(
        NOMINAL_PARAMETERS, *q
    )
    assert run_safe(state, 200)[-1] == state


def test_safe_effort_dissipates_kinetic_energy():
    """dT/dt = −q̇ᵀDq̇ < 0 while moving (nominal plant): T falls every step and the booms stop."""
    states = run_safe(CraneState(math.radians(10.0), math.radians(118.0), 0.05, -0.05), 3000)
    energy = [kinetic_energy(NOMINAL_PARAMETERS, s.q2, s.dq1, s.dq2) for s in states]
    assert all(b <= a for a, b in zip(energy, energy[1:]))
    assert all(
        b < a for a, b in zip(energy, energy[1:]) if a > 1e-12 * energy[0]
    )  # above rounding
    # Decay time about M_ii/d_i ≈ 0.05 s (module docstring): after 3 s nothing is left.
    assert energy[-1] < 1e-6 * energy[0]
    assert abs(states[-1].dq1) < 1e-5 and abs(states[-1].dq2) < 1e-5


def test_safe_effort_brakes_against_the_velocity():
    q, dq = (0.3, 1.2), (0.1, -0.2)
    g = gravity_vector(NOMINAL_PARAMETERS, *q)
    u = safe_effort(NOMINAL_PARAMETERS, q, dq, (10.0, 20.0))
    assert u == (g[0] - 1.0, g[1] + 4.0)


def test_saturate_clips_and_leaves_values_inside_untouched():
    assert saturate((5.0, -7.0), (4.0, 6.0)) == ((4.0, -6.0), (True, True))
    u = (1.234567890123, -0.5)
    clipped, hit = saturate(u, (4.0, 6.0))
    assert clipped == u and hit == (False, False)
    assert saturate((-4.0, 6.0), (4.0, 6.0)) == ((-4.0, 6.0), (False, False))


def test_disturbance_step_is_held_over_whole_steps_and_averaged_over_partial_ones():
    d = Disturbance((100.0, -10.0), start_ns=2_500_000, duration_ns=3_000_000)  # [2.5 ms, 5.5 ms)
    torques = [d.over_step(k * DT_NS, DT_NS) for k in range(8)]
    assert torques[:2] == [None, None]
    assert torques[2] == (50.0, -5.0)
    assert torques[3] == torques[4] == (100.0, -10.0)
    assert torques[5] == (50.0, -5.0)
    assert torques[6:] == [None, None]
    assert d.first_step(DT_NS) == 2


def test_short_disturbance_is_an_impulse_of_torque_times_duration():
    d = Disturbance((1e4, 0.0), start_ns=3_200_000, duration_ns=100_000)
    w = [d.over_step(k * DT_NS, DT_NS) for k in range(10)]
    impulse = sum(x[0] * DT_NS / 1e9 for x in w if x is not None)
    assert [k for k, x in enumerate(w) if x is not None] == [3]
    assert impulse == pytest.approx(1e4 * 1e-4, rel=1e-12)


def test_disturbance_off_by_default_and_adds_nothing():
    assert not Disturbance().enabled
    assert Disturbance().over_step(0, DT_NS) is None
    assert Disturbance((1.0, 1.0), 0, 0).over_step(0, DT_NS) is None
    u = (1.0, 2.0)
    assert add(u, None) is u and add(u, (0.5, -1.0)) == (1.5, 1.0)


def test_lockstep_stamp_rule():
    assert lockstep_stamp_rule(5, 5) is None
    assert lockstep_stamp_rule(6, 5)[0] == REJECT_FUTURE
    assert lockstep_stamp_rule(4, 5)[0] == REJECT_ANSWERED


@pytest.mark.parametrize(
    'stamp, newest, category',
    [
        (10 * DT_NS, 5 * DT_NS, None),  # the current state
        (7 * DT_NS, 5 * DT_NS, None),  # a recent one, newer than the last accepted
        (10 * DT_NS, None, None),  # the first command
        (11 * DT_NS, 5 * DT_NS, REJECT_FUTURE),
        (7 * DT_NS + 1, 5 * DT_NS, REJECT_NOT_A_STATE),
        (5 * DT_NS, 5 * DT_NS, REJECT_ANSWERED),
        (4 * DT_NS, 5 * DT_NS, REJECT_ANSWERED),
        (6 * DT_NS, None, REJECT_TOO_OLD),  # 4 steps old, max age 3 steps
    ],
)
def test_realtime_stamp_rule(stamp, newest, category):
    rule = realtime_stamp_rule(stamp, 10 * DT_NS, newest, DT_NS, 3 * DT_NS)
    assert (rule and rule[0]) == category or (rule is None and category is None)


def test_parse_effort_by_name_and_every_reason():
    assert parse_effort(['aux_boom_joint', 'main_boom_joint'], [2.0, 1.0]) == (1.0, 2.0)
    for names, effort, category in [
        (['main_boom_joint'], [1.0], REJECT_JOINTS),
        (['main_boom_joint', 'aux_boom_joint'], [1.0], REJECT_LENGTH),
        (['main_boom_joint', 'aux_boom_joint'], [1.0, math.nan], REJECT_NON_FINITE),
    ]:
        with pytest.raises(CommandError) as info:
            parse_effort(names, effort)
        assert info.value.category == category


def test_controller_conflict_needs_two_node_names():
    assert controller_conflict([('/', 'ac_controller')]) is None
    # A restarted node's old endpoint lingers until its lease expires: not a conflict.
    assert controller_conflict([('/', 'ac_controller'), ('/', 'ac_controller')]) is None
    assert controller_conflict([('/', 'ac_controller'), ('/', UNKNOWN_NODE_NAME)]) is None
    assert controller_conflict(
        [('/', 'ac_controller'), ('/ns', 'ac_controller'), ('/', 'smc')]
    ) == ['/ac_controller', '/ns/ac_controller', '/smc']


def test_window_stats_nearest_rank_p99():
    assert window_stats([]) is None
    mean, p99, top = window_stats([float(i) for i in range(1, 201)])
    assert (mean, p99, top) == (100.5, 198.0, 200.0)
    assert window_stats([3.0]) == (3.0, 3.0, 3.0)


@pytest.mark.parametrize(
    'overrides, name, rule',
    [
        ({'mode': 'realtime', 'command_timeout': 0.001}, 'command_timeout', '2·dt'),
        ({'mode': 'realtime', 'dt': 0.01, 'command_timeout': 0.015}, 'command_timeout', '2·dt'),
        ({'mode': 'realtime', 'safe_damping': (1e9, 0.0)}, 'safe_damping', 'dt·d/M_ii'),
        ({'disturbance_duration': 1e-10}, 'disturbance_duration', '1 ns'),
    ],
)
def test_options_refuse_inconsistent_values_naming_the_parameter(overrides, name, rule):
    with pytest.raises(ParameterValueError) as info:
        build_options(resolve(SIM_SPECS, overrides))
    assert f"'{name}'" in str(info.value) and rule in str(info.value)


def test_default_options_do_not_touch_the_sec52_run():
    opts = build_options(resolve(SIM_SPECS, {}))
    assert opts.mode == 'lockstep' and not opts.disturbance.enabled
    # The Sec. 5.2 run's max |u| is 1.85e5 / 9.33e3 N·m (ADCBC, 60 s).
    assert opts.effort_limit[0] > 5 * 1.85e5 and opts.effort_limit[1] > 10 * 9.33e3
