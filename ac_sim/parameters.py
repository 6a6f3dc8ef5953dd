"""Parameters of the crane model and the simulator node (no ROS import)."""

from __future__ import annotations

import math
from typing import Any, List, Mapping

from ac_common.parameter_spec import ParameterSpec, ParameterValueError
from ac_sim.crane_model import (CranePlant, CraneParameters, CraneState, NOMINAL_PARAMETERS,
                                UNCERTAINTY_PROFILES, make_profile)

MAX_LENGTH = 1e3
MAX_MASS = 1e6


def crane_parameter_specs(what: str) -> List[ParameterSpec]:
    """Masses, lengths and g (Table 1 defaults); `what` says whose values they are."""
    n = NOMINAL_PARAMETERS
    return [
        ParameterSpec('container_mass', n.container_mass, f'{what}: container mass m [kg]', 1e-6, MAX_MASS),
        ParameterSpec('main_boom_mass', n.main_boom_mass, f'{what}: main boom mass m1 [kg]', 1e-6, MAX_MASS),
        ParameterSpec('aux_boom_mass', n.aux_boom_mass, f'{what}: auxiliary boom mass m2 [kg]', 1e-6, MAX_MASS),
        ParameterSpec('main_boom_length', n.main_boom_length, f'{what}: main boom length L [m]', 1e-6, MAX_LENGTH),
        ParameterSpec('aux_boom_length', n.aux_boom_length, f'{what}: auxiliary boom length l [m]', 1e-6, MAX_LENGTH),
        ParameterSpec('gravity', n.gravity, f'{what}: gravitational acceleration g [m/s²]', 1e-6, 100.0),
    ]


def crane_parameters(values: Mapping[str, Any]) -> CraneParameters:
    """CraneParameters from parameter values; ParameterValueError when they are inconsistent."""
    params = CraneParameters(
        container_mass=values['container_mass'], main_boom_mass=values['main_boom_mass'],
        aux_boom_mass=values['aux_boom_mass'], main_boom_length=values['main_boom_length'],
        aux_boom_length=values['aux_boom_length'], gravity=values['gravity'])
    try:
        params.validate()
    except ValueError as exc:
        raise ParameterValueError(str(exc)) from None
    return params


SIM_SPECS: List[ParameterSpec] = [
    ParameterSpec('dt', 0.001, 'integration and control step [s]; stamps are k·dt in integer ns',
                  1e-6, 1.0),
    ParameterSpec('duration', 60.0, 'simulated time to run [s]; the run has duration/dt + 1 states',
                  1e-6, 1e6),
    ParameterSpec('initial_position_deg', (10.0, 118.0),
                  'q(0) of (main_boom_joint, aux_boom_joint) [deg], Sec. 5.2', -360.0, 360.0),
    ParameterSpec('initial_velocity_deg_per_s', (0.01, 0.01),
                  'q̇(0) of (main_boom_joint, aux_boom_joint) [deg/s], Sec. 5.2', -1e3, 1e3),
    ParameterSpec('uncertainty_profile', 'paper_sec52',
                  'how the true parameters deviate from the nominal ones over time',
                  choices=tuple(sorted(UNCERTAINTY_PROFILES))),
] + crane_parameter_specs('nominal plant the uncertainty profile starts from')


def build_plant(values: Mapping[str, Any]) -> CranePlant:
    """The CranePlant the parameters describe."""
    dt_ns = int(round(values['dt'] * 1e9))
    if dt_ns <= 0:
        raise ParameterValueError(f"parameter 'dt' = {values['dt']!r} is below 1 ns")
    q0 = values['initial_position_deg']
    v0 = values['initial_velocity_deg_per_s']
    state = CraneState(math.radians(q0[0]), math.radians(q0[1]), math.radians(v0[0]), math.radians(v0[1]))
    return CranePlant(make_profile(values['uncertainty_profile'], crane_parameters(values)), dt_ns, state)
