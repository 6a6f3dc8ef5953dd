"""α̃ stays positive (Eq. 34 discretised): the rule k2·dt < 1, its checks, and the floor.

The Euler step is α̃_{k+1} = (1 − k2·dt) α̃_k + dt·k1 Z̃ ‖ε‖ with k1 Z̃ ‖ε‖ ≥ 0.  With the
state exactly on the reference, ε = 0 and the step is the pure decay (1 − k2·dt) α̃_k:
positive for k2·dt < 1, and ≤ 0 for k2·dt ≥ 1, where the floor has to hold it.
"""

from __future__ import annotations

import math

import pytest
from controller_states import random_states

from ac_common.parameter_spec import ParameterValueError, resolve
from ac_controller.adcbc import (
    ALPHA_FLOOR,
    AdaptiveController,
    AdcbcLaw,
    ControllerGains,
    check_decay_step,
)
from ac_controller.baselines import CbcLaw, PdGravityLaw
from ac_controller.parameters import (
    ADAPTIVE_LAWS,
    CONTROLLER_SPECS,
    build_law,
    check_adaptation_step,
)
from ac_trajectory.cycloid import CycloidTrajectory

TRAJECTORY = CycloidTrajectory()
MS = 1_000_000


def on_reference(controller, stamps_ns):
    """Drive `controller` with the state exactly on the reference (ε = 0); α̃ used at each stamp."""
    used = []
    for stamp in stamps_ns:
        ref = TRAJECTORY.sample(stamp / 1e9)
        controller.update(stamp, ref.position, ref.velocity, ref)
        used.append(controller.alpha)
    return used


def law_with_decay(decay, law_class=AdcbcLaw):
    return law_class(gains=ControllerGains(adaptation_decay=decay))


def test_pure_decay_below_the_rule_is_geometric_and_positive():
    """k2·dt = 0.5: α̃_k = 0.5^k α̃_0 (to rounding), never clamped."""
    controller = AdaptiveController(law_with_decay(500.0))
    used = on_reference(controller, [k * MS for k in range(20)])
    for k, alpha in enumerate(used):
        assert alpha == pytest.approx(tuple(0.1 * 0.5**k for _ in range(3)), rel=1e-9)
        assert min(alpha) > 0.0
    assert controller.floor_steps == 0 and controller.decay_rule_steps == 0
    assert controller.take_alpha_report() is None


def test_at_or_above_the_rule_alpha_is_held_at_the_floor():
    """k2·dt = 2: the unclamped step would give α̃_1 = (1 − 2)·0.1 = −0.1; the floor holds it."""
    controller = AdaptiveController(law_with_decay(2000.0))
    used = on_reference(controller, [0, MS, 2 * MS, 3 * MS])
    assert used[0] == (0.1, 0.1, 0.1)
    for alpha in used[1:]:
        assert alpha == (ALPHA_FLOOR,) * 3
    assert ALPHA_FLOOR > 0.0
    assert controller.decay_rule_steps == 3 and controller.floor_steps == 3
    report = controller.take_alpha_report()
    assert 'k2·dt = 2' in report and 'adaptation_decay' in report and '3 steps' in report
    assert controller.take_alpha_report() is None  # counted since the last report only
    on_reference(controller, [4 * MS])
    assert '1 steps' in controller.take_alpha_report() and controller.floor_steps == 4


def test_the_rule_is_checked_against_the_actual_gap():
    """k2 = 600 keeps k2·dt < 1 at 1 ms, breaks it over a 2 ms gap (a stamp skipped)."""
    controller = AdaptiveController(law_with_decay(600.0))
    on_reference(controller, [0, MS, 2 * MS])
    assert controller.decay_rule_steps == 0 and controller.last_gap == pytest.approx(1e-3)
    on_reference(controller, [4 * MS])
    assert controller.decay_rule_steps == 1 and controller.last_gap == pytest.approx(2e-3)
    assert '0.002' in controller.take_alpha_report()


@pytest.mark.parametrize('seed', [1, 2])
def test_under_the_rule_the_step_is_exactly_forward_euler(seed):
    """Off the reference (ε ≠ 0) and k2·dt < 1: α̃_{k+1} = α̃_k + dt·dα̃/dt|_k, bit for bit."""
    law = AdcbcLaw()
    controller = AdaptiveController(law)
    previous = None
    for k, (_, q, dq, ref) in enumerate(random_states(seed, count=20)):
        out = controller.update(k * MS, q, dq, ref)
        if previous is not None:
            alpha, rate = previous
            assert controller.alpha == tuple(a + 1e-3 * r for a, r in zip(alpha, rate))
        assert min(controller.alpha) > 0.0
        previous = (controller.alpha, out.alpha_rate)
    assert controller.floor_steps == 0 and controller.decay_rule_steps == 0


@pytest.mark.parametrize('law_class', [CbcLaw, PdGravityLaw])
def test_laws_without_adaptation_ignore_the_rule(law_class):
    """dα̃/dt = 0 for them, so k2 plays no part and α̃ stays α̃(t0)."""
    controller = AdaptiveController(law_with_decay(2000.0, law_class))
    used = on_reference(controller, [0, MS, 2 * MS])
    assert used[-1] == (0.1, 0.1, 0.1) and controller.decay_rule_steps == 0
    controller.check_law(controller.law)  # a retune is not refused either


def test_check_decay_step_boundary_names_the_parameters():
    check_decay_step(999.0, 1e-3)
    with pytest.raises(ValueError) as info:
        check_decay_step(1000.0, 1e-3)  # k2·dt = 1: the step gives α̃ = 0 when ε = 0
    assert (
        'adaptation_decay' in str(info.value)
        and 'dt' in str(info.value)
        and 'k2·dt < 1' in str(info.value)
    )
    with pytest.raises(ValueError):
        check_decay_step(math.nan, 1e-3)


def test_check_law_uses_the_last_gap():
    controller = AdaptiveController(AdcbcLaw())
    controller.check_law(law_with_decay(2000.0))  # no gap seen yet: the step check will report it
    on_reference(controller, [0, MS])
    with pytest.raises(ValueError, match='adaptation_decay'):
        controller.check_law(law_with_decay(1000.0))
    controller.check_law(law_with_decay(999.0))


def test_check_adaptation_step_for_the_adaptive_laws_only():
    assert set(ADAPTIVE_LAWS) == {'adcbc', 'acbc'}
    values = resolve(CONTROLLER_SPECS, {'adaptation_decay': 2000.0})
    with pytest.raises(ParameterValueError) as info:
        check_adaptation_step(values, 0.001)
    assert "'adaptation_decay'" in str(info.value) and "'dt'" in str(info.value)
    check_adaptation_step(values, 0.0004)  # k2·dt = 0.8
    for kind in ('cbc', 'lqr', 'smc', 'pd_gravity'):
        check_adaptation_step(dict(values, controller_type=kind), 0.001)
    build_law(values)  # the node itself accepts it: only the run knows dt
