"""One law protocol, typed parameters, and retuning by swapping gains."""

from __future__ import annotations

import dataclasses

import pytest

from ac_common.parameter_spec import field_mismatches, resolve
from ac_controller.adcbc import AdaptiveController, AdcbcLaw, ControllerGains
from ac_controller.baselines import AcbcLaw, CbcLaw, LqrLaw, PdGravityLaw, SlidingModeLaw
from ac_controller.law import ControlLaw
from ac_controller.parameters import (
    CONTROLLER_SPECS,
    CONTROLLER_TYPES,
    ControllerParameters,
    build_gains,
    build_law,
    controller_parameters,
)
from ac_controller.performance_bound import PerformanceBound
from ac_controller.safety import FallbackSwitch, GuardedLaw, SafetyLimits
from ac_trajectory.cycloid import CycloidTrajectory
from ac_trajectory.parameters import TRAJECTORY_SPECS, TrajectoryParameters, build_trajectory

REF = CycloidTrajectory().sample(10.0)
ALPHA = (0.1, 0.1, 0.1)


@pytest.mark.parametrize(
    'law_class', [AdcbcLaw, AcbcLaw, CbcLaw, PdGravityLaw, SlidingModeLaw, LqrLaw]
)
def test_every_law_satisfies_the_protocol(law_class):
    assert isinstance(law_class(), ControlLaw)


@pytest.mark.parametrize('kind', CONTROLLER_TYPES)
def test_the_guarded_law_satisfies_the_protocol(kind):
    assert isinstance(build_law(resolve(CONTROLLER_SPECS, {'controller_type': kind})), ControlLaw)


def test_typed_parameters_match_the_specs():
    assert field_mismatches(ControllerParameters, CONTROLLER_SPECS) == []
    assert field_mismatches(TrajectoryParameters, TRAJECTORY_SPECS) == []


def test_typed_and_mapping_parameters_build_the_same_objects():
    values = resolve(CONTROLLER_SPECS, {'kappa': 0.3})
    params = controller_parameters(values)
    assert params.kappa == 0.3 and dataclasses.is_dataclass(params)
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.kappa = 1.0  # type: ignore[misc]
    assert build_gains(params) == build_gains(values)
    tv = resolve(TRAJECTORY_SPECS, {'move_duration': 30.0})
    assert build_trajectory(tv) == build_trajectory(TrajectoryParameters(**tv))


def test_hysteresis_enters_at_enter_ratio_and_leaves_below_exit_ratio():
    switch = FallbackSwitch(SafetyLimits(enter_ratio=0.99, exit_ratio=0.9))
    # Between the thresholds the state is what it was: that is the hysteresis.
    assert [switch.update(r) for r in (0.95, 0.99, 0.95, 0.9, 0.899, 0.95)] == [
        False,
        True,
        True,
        True,
        False,
        False,
    ]


def _run(controller, stamps_ms, q_of):
    outs = []
    for k in stamps_ms:
        q = q_of(k)
        outs.append(controller.update(k * 1_000_000, q, (0.0, 0.0), REF))
    return outs


def test_retuning_swaps_gains_like_a_rebuilt_law_and_keeps_the_fallback_state():
    """A retuned law computes exactly what a law built with the new gains does, from the same α̃."""
    values = resolve(CONTROLLER_SPECS, {})
    bound_1 = PerformanceBound().evaluate(0.01)[0][0]
    near = (REF.position[0] + 0.995 * bound_1, REF.position[1])  # |e1|/ϑ1 = 0.995 ≥ enter_ratio
    retuned = AdaptiveController(build_law(values))
    _run(retuned, [10], lambda k: near)
    assert retuned.law.fallback_active
    law = retuned.law
    retuned.retune(build_gains(dict(values, kappa=0.5)))
    assert retuned.law is law and law.fallback_active  # not rebuilt: the hand-back state is kept
    assert (
        law.gains.kappa == 0.5 and law.law.gains.kappa == 0.5 and law.fallback.gains.kappa == 0.5
    )
    fresh = build_law(dict(values, kappa=0.5))
    q = (REF.position[0] + 0.01, REF.position[1] - 0.01)
    assert law.law(10.02, q, (0.0, 0.0), REF, retuned.alpha) == fresh.law(
        10.02, q, (0.0, 0.0), REF, retuned.alpha
    )


def test_retune_refuses_invalid_gains_and_keeps_the_old_ones():
    controller = AdaptiveController(build_law(resolve(CONTROLLER_SPECS, {})))
    with pytest.raises(ValueError, match='kappa'):
        controller.retune(ControllerGains(kappa=-1.0))
    assert controller.law.gains.kappa == 0.1


def test_retune_refuses_a_decay_that_breaks_k2_dt_for_the_last_gap():
    controller = AdaptiveController(build_law(resolve(CONTROLLER_SPECS, {})))
    _run(controller, [0, 1], lambda k: REF.position)  # gap 1 ms
    with pytest.raises(ValueError, match='adaptation_decay'):
        controller.retune(ControllerGains(adaptation_decay=1000.0))  # k2·dt = 1
    controller.retune(ControllerGains(adaptation_decay=999.0))


def test_guarded_law_fallback_flag_is_read_only():
    law = GuardedLaw(AdcbcLaw(), PdGravityLaw())
    with pytest.raises(AttributeError):
        law.fallback_active = True  # type: ignore[misc]
