"""Parameters of the cycloid trajectory node (no ROS import)."""

from __future__ import annotations

import math
from typing import Any, List, Mapping

from ac_common.parameter_spec import ParameterSpec
from ac_trajectory.cycloid import CycloidTrajectory

TRAJECTORY_SPECS: List[ParameterSpec] = [
    ParameterSpec('main_boom_start_deg', 5.0, 'q01: main boom start angle [deg] (Sec. 5)', -360.0, 360.0),
    ParameterSpec('main_boom_target_deg', 75.0, 'qd1: main boom target angle [deg] (Sec. 5)', -360.0, 360.0),
    ParameterSpec('move_duration', 60.0, 'td: duration of the luffing move [s] (Sec. 5)', 1e-3, 1e6),
    ParameterSpec('rho_deg', 120.0,
                  'ρ: nominal auxiliary-boom-to-container angle [deg]; P2 = ρ − P1 (Eq. 3)',
                  -360.0, 360.0),
]


def build_trajectory(values: Mapping[str, Any]) -> CycloidTrajectory:
    trajectory = CycloidTrajectory(
        start=math.radians(values['main_boom_start_deg']),
        target=math.radians(values['main_boom_target_deg']),
        duration=values['move_duration'],
        rho=math.radians(values['rho_deg']))
    trajectory.validate()
    return trajectory
