"""Parameters of the controller node and how they build a control law (no ROS import).

The regression check of `ac_analyze` builds the law from a params file through the same
functions, so it evaluates exactly the controller the node runs.
"""

from __future__ import annotations

import math
from typing import Any, List, Mapping

from ac_common.parameter_spec import ParameterSpec, ParameterValueError
from ac_controller.adcbc import AdcbcLaw, ConstraintBasedLaw, ControllerGains, check_decay_step
from ac_controller.baselines import (START_CONFIGURATION_DEG, AcbcLaw, CbcLaw, LqrLaw, LqrWeights, PdGains,
                                     PdGravityLaw, SlidingModeLaw, SmcGains)
from ac_controller.performance_bound import PerformanceBound
from ac_controller.safety import GuardedLaw, SafetyLimits
from ac_common.crane_specs import crane_parameter_specs, crane_parameters

CONTROLLER_TYPES = ('adcbc', 'acbc', 'cbc', 'lqr', 'smc', 'pd_gravity')

PD_DEFAULTS = PdGains()
SMC_DEFAULTS = SmcGains()
LQR_DEFAULTS = LqrWeights()

# Gains a user may retune while the loop runs; everything else is fixed at start-up.
RUNTIME_TUNABLE = ('servo_gain', 'kappa', 'adaptation_gain', 'adaptation_decay', 'phi')

CONTROLLER_SPECS: List[ParameterSpec] = [
    ParameterSpec('controller_type', 'adcbc',
                  'control law: adcbc (the paper\'s), acbc (adaptive CBC on e, no diffeomorphism, Sec. 5.2), '
                  'cbc (τ1 + τ2 only, Sec. 5.1), lqr, smc (sign, chatters) or pd_gravity; '
                  'the constraint-based gains below serve adcbc, acbc and cbc',
                  choices=CONTROLLER_TYPES),
    ParameterSpec('bound_initial_deg', (10.0, 8.0), 'ϑ0: performance bound at t = 0 [deg] (Eq. 8, Sec. 5)',
                  1e-9, 180.0),
    ParameterSpec('bound_final_deg', (2.0, 1.0), 'ϑ∞: performance bound as t → ∞ [deg] (Eq. 8, Sec. 5)',
                  1e-9, 180.0),
    ParameterSpec('bound_decay_rate', (0.1, 0.1), 'λ: decay rate of the bound [1/s] (Eq. 8; not in the paper)',
                  0.0, 1e3),
    ParameterSpec('servo_gain', (5.0, 5.0), 'ξ: servo constraint ẋ + ξx = 0 (Eq. 16; ξ ≈ 5 reproduces the paper)',
                  1e-9, 1e6, read_only=False),
    ParameterSpec('kappa', 0.1, 'κ: gain of τ2 (Eq. 23, Sec. 5.2)', 1e-12, 1e6, read_only=False),
    ParameterSpec('adaptation_gain', 0.1, 'k1: adaptive law gain (Eq. 34, Sec. 5.2)', 1e-12, 1e6, read_only=False),
    ParameterSpec('adaptation_decay', 1.0, 'k2: adaptive law leakage (Eq. 34, Sec. 5.2)', 1e-12, 1e6,
                  read_only=False),
    ParameterSpec('phi', 0.01, 'φ: threshold of η (Eq. 33; much smaller values chatter)', 1e-12, 1e6,
                  read_only=False),
    ParameterSpec('weight_matrix', (1.0, 0.0, 0.0, 1.0), 'Q, row-major, positive definite (Eqs. 23, 31)',
                  -1e12, 1e12),
    ParameterSpec('initial_adaptive_gain', (0.1, 0.1, 0.1), 'α̃(t0) > 0 (Eq. 34)', 1e-12, 1e12),
    ParameterSpec('pd_stiffness', PD_DEFAULTS.stiffness,
                  'pd_gravity: Kp of u = Gᴺ(q) − Kp e − Kd ė [N·m/rad]; default Mᴺ_ii ω² at q(0), ω = 2 rad/s',
                  1e-9, 1e12),
    ParameterSpec('pd_damping', PD_DEFAULTS.damping,
                  'pd_gravity: Kd [N·m·s/rad]; default 2 Mᴺ_ii ω at q(0) (critically damped, ω = 2 rad/s)',
                  1e-9, 1e12),
    ParameterSpec('smc_surface_gain', SMC_DEFAULTS.surface_gain,
                  'smc: Λ of the sliding surface s = ė + Λe [1/s]', 1e-9, 1e6),
    ParameterSpec('smc_switching_gain', SMC_DEFAULTS.switching_gain,
                  'smc: K of the switching term −Mᴺ K sign(s) [rad/s²]; must exceed the model\'s acceleration error',
                  1e-9, 1e6),
    ParameterSpec('lqr_state_weight', LQR_DEFAULTS.state_weight,
                  'lqr: diagonal of Q for (e1, e2, ė1, ė2) [1/rad², s²/rad²]; default (1, 1, 2/ω², 2/ω²)',
                  0.0, 1e12),
    ParameterSpec('lqr_input_weight', LQR_DEFAULTS.input_weight,
                  'lqr: diagonal of R [1/(N·m)²]; default 1/(Mᴺ_ii ω²)² at q(0), ω = 2 rad/s', 1e-30, 1e12),
    ParameterSpec('lqr_linearization_deg', START_CONFIGURATION_DEG,
                  'lqr: q_lin where the model is linearised and gravity held [deg]; default P(0) of Sec. 5',
                  -360.0, 360.0),
    ParameterSpec('effort_limit', SafetyLimits().effort_limit,
                  'commands are clipped to ± this [N·m]; default ≈ 5× the largest torque of Sec. 5.2',
                  1e-9, 1e12),
    ParameterSpec('fallback_enter_ratio', SafetyLimits().enter_ratio,
                  'adcbc/cbc: PD+gravity takes over when max|e_i|/ϑ_i reaches this (the diffeomorphism '
                  'is undefined at 1)', 1e-6, 1.0),
    ParameterSpec('fallback_exit_ratio', SafetyLimits().exit_ratio,
                  'adcbc/cbc: control returns to the law once max|e_i|/ϑ_i is below this', 1e-6, 1.0),
    ParameterSpec('margin_warning', 0.1,
                  '/diagnostics is WARN when 1 − max|e_i|/ϑ_i falls below this', 0.0, 1.0),
] + crane_parameter_specs('nominal model the controller uses')


def build_bound(values: Mapping[str, Any]) -> PerformanceBound:
    initial = values['bound_initial_deg']
    final = values['bound_final_deg']
    for i in range(2):
        if initial[i] < final[i]:
            raise ParameterValueError(
                f"parameter 'bound_initial_deg'[{i}] = {initial[i]!r} must be ≥ "
                f"'bound_final_deg'[{i}] = {final[i]!r}: the bound shrinks")
    return PerformanceBound(tuple(math.radians(v) for v in initial),
                            tuple(math.radians(v) for v in final),
                            tuple(values['bound_decay_rate']))


def build_gains(values: Mapping[str, Any]) -> ControllerGains:
    gains = ControllerGains(
        servo_gain=tuple(values['servo_gain']), kappa=values['kappa'],
        adaptation_gain=values['adaptation_gain'], adaptation_decay=values['adaptation_decay'],
        phi=values['phi'], weight_matrix=tuple(values['weight_matrix']),
        initial_adaptive_gain=tuple(values['initial_adaptive_gain']))
    try:
        gains.validate()
    except ValueError as exc:
        raise ParameterValueError(str(exc)) from None
    return gains


def build_pd(values: Mapping[str, Any]) -> PdGains:
    return PdGains(tuple(values['pd_stiffness']), tuple(values['pd_damping']))


def build_smc(values: Mapping[str, Any]) -> SmcGains:
    return SmcGains(tuple(values['smc_surface_gain']), tuple(values['smc_switching_gain']))


def build_lqr(values: Mapping[str, Any]) -> LqrWeights:
    return LqrWeights(tuple(values['lqr_state_weight']), tuple(values['lqr_input_weight']),
                      tuple(math.radians(v) for v in values['lqr_linearization_deg']))


# controller_type → (law class, builder of its own gains or None); every law also takes the
# nominal model, the bound and the constraint-based gains.
LAWS = {
    'adcbc': (AdcbcLaw, None),
    'acbc': (AcbcLaw, None),
    'cbc': (CbcLaw, None),
    'lqr': (LqrLaw, build_lqr),
    'smc': (SlidingModeLaw, build_smc),
    'pd_gravity': (PdGravityLaw, build_pd),
}


# The laws whose transform is undefined on the bound; the guard hands them to the fall-back.
DIFFEOMORPHISM_LAWS = ('adcbc', 'cbc')

# The laws that advance α̃ (Eq. 34); for them adaptation_decay must keep k2·dt < 1.
ADAPTIVE_LAWS = tuple(kind for kind, (law_class, _) in LAWS.items()
                      if issubclass(law_class, ConstraintBasedLaw) and law_class.robust)


def check_adaptation_step(values: Mapping[str, Any], dt: float) -> None:
    """ParameterValueError unless k2·dt < 1 for the plant's step dt (adaptive laws only).

    Only a whole run knows both: the plant's `dt` and the controller's `adaptation_decay`.
    """
    if values['controller_type'] not in ADAPTIVE_LAWS:
        return
    try:
        check_decay_step(values['adaptation_decay'], dt, "the plant's parameter 'dt'")
    except ValueError as exc:
        raise ParameterValueError(str(exc)) from None


def build_law(values: Mapping[str, Any]):
    """The law the parameters describe (`controller_type` picks it), inside its `GuardedLaw`."""
    kind = values['controller_type']
    if kind not in LAWS:
        raise ParameterValueError(
            f"parameter 'controller_type' = {kind!r} must be one of: {', '.join(CONTROLLER_TYPES)}")
    law_class, own_gains = LAWS[kind]
    args = (crane_parameters(values), build_bound(values), build_gains(values))
    try:
        law = law_class(*args) if own_gains is None else law_class(*args, own_gains(values))
        limits = SafetyLimits(tuple(values['effort_limit']), values['fallback_enter_ratio'],
                              values['fallback_exit_ratio'])
        return GuardedLaw(law, PdGravityLaw(*args, build_pd(values)), limits,
                          guard_bound=kind in DIFFEOMORPHISM_LAWS)
    except ValueError as exc:  # the message names the parameter
        raise ParameterValueError(str(exc)) from None
