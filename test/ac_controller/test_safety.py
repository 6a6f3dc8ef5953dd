"""The safety layer: fall-back near the bound with hysteresis, effort limits, finite output."""

import math

import numpy as np
import pytest

from ac_common.crane_model import CraneState
from ac_common.parameter_spec import resolve
from ac_controller.adcbc import AdcbcLaw, ControlOutput
from ac_controller.baselines import PdGravityLaw
from ac_controller.parameters import CONTROLLER_SPECS, build_law
from ac_controller.safety import GuardedLaw, SafetyLimits
from ac_loop.closed_loop import Scenario, paper_initial_state, run_closed_loop
from ac_trajectory.cycloid import CycloidTrajectory

ALPHA = (0.1, 0.1, 0.1)
T = 20.0
REF = CycloidTrajectory().sample(T)
THETA = AdcbcLaw().bound.evaluate(T)[0]


def at_ratio(ratio):
    """A state whose main-boom error is `ratio`·ϑ1 at time T."""
    return (REF.position[0] + ratio * THETA[0], REF.position[1]), REF.velocity


def guarded(limits=SafetyLimits()):
    return GuardedLaw(AdcbcLaw(), PdGravityLaw(), limits)


def test_fallback_takes_over_near_the_bound_with_hysteresis():
    law, plain, fallback = guarded(), AdcbcLaw(), PdGravityLaw()
    sequence = [
        (0.5, False),
        (0.995, True),
        (1.7, True),
        (0.95, True),
        (0.85, False),
        (0.95, False),
    ]
    for ratio, expect_fallback in sequence:
        q, dq = at_ratio(ratio)
        out = law(T, q, dq, REF, ALPHA)
        assert out.fallback_active is expect_fallback, ratio
        source = fallback if expect_fallback else plain
        assert out.effort == source(T, q, dq, REF, ALPHA).effort
        assert all(math.isfinite(u) for u in out.effort)
        if expect_fallback:
            assert out.alpha_rate == (0.0, 0.0, 0.0)  # α̃ frozen while the fall-back acts


def test_effort_is_clipped_to_the_limits():
    limits = SafetyLimits(effort_limit=(1000.0, 50.0))
    q, dq = at_ratio(0.3)
    out = guarded(limits)(T, q, dq, REF, ALPHA)
    raw = AdcbcLaw()(T, q, dq, REF, ALPHA).effort
    assert out.saturated
    assert out.effort == tuple(math.copysign(lim, u) for u, lim in zip(raw, limits.effort_limit))


def test_non_finite_law_output_is_replaced_by_the_fallback():
    class Broken(AdcbcLaw):
        def __call__(self, *args):
            out = super().__call__(*args)
            return ControlOutput(
                (math.nan, 1.0),
                *[
                    getattr(out, f)
                    for f in (
                        'alpha_rate',
                        'transformed',
                        'epsilon',
                        'uncertainty_bound',
                        'eta',
                        'tau1',
                        'tau2',
                        'tau3',
                    )
                ],
            )

    q, dq = at_ratio(0.3)
    out = GuardedLaw(Broken(), PdGravityLaw())(T, q, dq, REF, ALPHA)
    assert out.fallback_active and out.effort == PdGravityLaw()(T, q, dq, REF, ALPHA).effort


@pytest.mark.parametrize(
    'kind, guarded_bound', [('adcbc', True), ('cbc', True), ('acbc', False), ('lqr', False)]
)
def test_only_the_diffeomorphism_laws_hand_over_at_the_bound(kind, guarded_bound):
    law = build_law(resolve(CONTROLLER_SPECS, {'controller_type': kind}))
    q, dq = at_ratio(1.5)
    assert law(T, q, dq, REF, ALPHA).fallback_active is guarded_bound


@pytest.mark.parametrize(
    'overrides, named',
    [
        ({'fallback_exit_ratio': 0.995}, 'fallback_exit_ratio'),
        ({'effort_limit': (1e6, 0.0)}, 'effort_limit'),
    ],
)
def test_invalid_limits_name_the_parameter(overrides, named):
    with pytest.raises(ValueError, match=named):
        build_law(resolve(CONTROLLER_SPECS, overrides))


def test_start_outside_the_bound_recovers_and_then_keeps_it():
    """|e(0)| > ϑ0: the DDCP cannot hold at t = 0.  The fall-back brings the error back,
    ADCBC takes over below the exit ratio and keeps the bound from then on.
    """
    start = paper_initial_state()
    scenario = Scenario(
        duration=20.0,
        initial_state=CraneState(math.radians(5.0 + 12.0), start.q2, start.dq1, start.dq2),
    )
    result = run_closed_loop(scenario, build_law(resolve(CONTROLLER_SPECS, {})), keep_outputs=True)
    fallback = np.array([o.fallback_active for o in result.outputs])
    assert fallback[0] and not fallback[-1]
    handover = int(np.argmin(fallback))
    assert not fallback[handover:].any(), 'no return to the fall-back once ADCBC has taken over'
    ratio = np.max(np.abs(result.error) / result.bound, axis=1)
    assert ratio[0] > 1.0 and ratio[handover] < 0.9
    assert np.all(ratio[handover:] < 1.0)
    assert np.all(np.isfinite(result.effort))


def test_sec52_never_needs_the_guard():
    result = run_closed_loop(
        Scenario(), build_law(resolve(CONTROLLER_SPECS, {})), keep_outputs=True
    )
    assert not any(o.fallback_active or o.saturated for o in result.outputs)
    plain = run_closed_loop(Scenario(), AdcbcLaw())
    assert np.array_equal(result.position, plain.position)


def test_absurd_finite_inputs_give_a_finite_clipped_command():
    """q̇ = 1e200 overflows inside the law: the fall-back answers, clipped to the limits."""
    law = build_law(resolve(CONTROLLER_SPECS, {}))
    q, _ = at_ratio(0.3)
    out = law(T, q, (1e200, -1e200), REF, ALPHA)
    assert out.fallback_active and all(math.isfinite(u) for u in out.effort)
    assert all(abs(u) <= lim for u, lim in zip(out.effort, SafetyLimits().effort_limit))
