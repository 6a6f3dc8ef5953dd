"""Parameters of the controller node and how they build a control law (no ROS import).

The regression check of `ac_analyze` builds the law from a params file through the same
functions, so it evaluates exactly the controller the node runs.
"""

from __future__ import annotations

import math
from typing import Any, List, Mapping

from ac_common.parameter_spec import ParameterSpec, ParameterValueError
from ac_controller.adcbc import AdcbcLaw, ControllerGains
from ac_controller.performance_bound import PerformanceBound
from ac_sim.parameters import crane_parameter_specs, crane_parameters

CONTROLLER_TYPES = ('adcbc',)

# Gains a user may retune while the loop runs; everything else is fixed at start-up.
RUNTIME_TUNABLE = ('servo_gain', 'kappa', 'adaptation_gain', 'adaptation_decay', 'phi')

CONTROLLER_SPECS: List[ParameterSpec] = [
    ParameterSpec('controller_type', 'adcbc', 'control law', choices=CONTROLLER_TYPES),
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


def build_law(values: Mapping[str, Any]):
    """The control law the parameters describe (only ADCBC so far)."""
    return AdcbcLaw(crane_parameters(values), build_bound(values), build_gains(values))
