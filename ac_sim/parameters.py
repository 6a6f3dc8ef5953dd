"""Parameters of the crane model and the simulator node (no ROS import)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, List, Mapping, Tuple, Union

from ac_common.crane_model import (
    UNCERTAINTY_PROFILES,
    CraneParameters,
    CranePlant,
    CraneState,
    make_profile,
    mass_matrix,
)
from ac_common.crane_specs import crane_parameter_specs, crane_parameters
from ac_common.parameter_spec import ParameterSpec, ParameterValueError, typed
from ac_common.realtime_setup import realtime_parameter_specs, realtime_settings
from ac_common.timeline import REFERENCE_LEAD_MAX_STEPS
from ac_sim.plant_guard import Disturbance

MODES = ('lockstep', 'realtime')
# 100 Hz of sim time at the default dt: sim-time timers and recorder log times stay within
# 10 ms, and the trajectory's default lead (20 steps) covers two periods.
DEFAULT_CLOCK_PERIOD_STEPS = 10
MAX_TORQUE = 1e9  # N·m; far above any crane, keeps typos from passing as numbers

SIM_SPECS: List[ParameterSpec] = [
    ParameterSpec(
        'dt', 0.001, 'integration and control step [s]; stamps are k·dt in integer ns', 1e-6, 1.0
    ),
    ParameterSpec(
        'duration',
        60.0,
        'simulated time to run [s]; the run has duration/dt + 1 states',
        1e-6,
        1e6,
    ),
    ParameterSpec(
        'initial_position_deg',
        (10.0, 118.0),
        'q(0) of (main_boom_joint, aux_boom_joint) [deg], Sec. 5.2',
        -360.0,
        360.0,
    ),
    ParameterSpec(
        'initial_velocity_deg_per_s',
        (0.01, 0.01),
        'q̇(0) of (main_boom_joint, aux_boom_joint) [deg/s], Sec. 5.2',
        -1e3,
        1e3,
    ),
    ParameterSpec(
        'uncertainty_profile',
        'paper_sec52',
        'how the true parameters deviate from the nominal ones over time',
        choices=tuple(sorted(UNCERTAINTY_PROFILES)),
    ),
    ParameterSpec(
        'mode',
        'lockstep',
        'lockstep: one step per command stamped like the pending state (deterministic); '
        'realtime: one step per dt of wall time with the latest accepted command held',
        choices=MODES,
    ),
    ParameterSpec(
        'command_timeout',
        0.05,
        'realtime: wall time without a fresh command after which the watchdog applies the safe '
        'effort Gᴺ(q) − D q̇, and the oldest state a command may answer [s]; at least 2·dt',
        1e-6,
        10.0,
    ),
    ParameterSpec(
        'clock_period_steps',
        DEFAULT_CLOCK_PERIOD_STEPS,
        'publish /clock every this many steps (the first and last state and every state sent '
        'again too), as gazebo_ros publishes it at a rate of its own; 1: every step.  Sim time '
        'then advances in steps of this many dt',
        1,
        REFERENCE_LEAD_MAX_STEPS,
    ),
    ParameterSpec(
        'safe_damping',
        (6e6, 1.1e5),
        'D of the watchdog\'s safe effort Gᴺ(q) − D q̇ [N·m·s/rad]; the default stops the joints '
        'with a time constant of about 0.05 s at the Sec. 5.2 inertias; dt·d_i/M_ii ≤ 1',
        0.0,
        MAX_TORQUE,
    ),
    ParameterSpec(
        'effort_limit',
        (1e6, 1e5),
        'applied torque is clipped to ±limit [N·m]; the default is about 5x / 10x the Sec. 5.2 '
        'run\'s peak torque (1.9e5 / 9.3e3 N·m), so that run never saturates',
        1e-6,
        MAX_TORQUE,
    ),
    ParameterSpec(
        'disturbance_torque',
        (0.0, 0.0),
        'external torque w added to the applied effort inside the integration on '
        '[disturbance_start, disturbance_start + disturbance_duration) [N·m]; not in '
        'JointState.effort',
        -MAX_TORQUE,
        MAX_TORQUE,
    ),
    ParameterSpec('disturbance_start', 0.0, 'simulated time the disturbance starts [s]', 0.0, 1e6),
    ParameterSpec(
        'disturbance_duration',
        0.0,
        'how long the disturbance lasts [s]; 0 disables it; shorter than dt makes it an impulse '
        'of disturbance_torque·duration within one step',
        0.0,
        1e6,
    ),
    ParameterSpec(
        'wait_for_observers',
        0,
        'hold the start until this many subscribers outside the loop (a recorder, say) are '
        'matched on every per-step topic, then give them OBSERVED_FINISH_SEC (10 s) at the end '
        'to acknowledge the run; 0: start as soon as a controller matched',
        0,
        64,
    ),
    ParameterSpec(
        'observer_wait_timeout',
        30.0,
        'wait_for_observers: how long to hold the start at most before starting anyway, with '
        'a warning [s of wall time]',
        0.0,
        3600.0,
    ),
] + crane_parameter_specs('nominal plant the uncertainty profile starts from')
SIM_SPECS += realtime_parameter_specs()  # realtime_priority, cpu_affinity


@dataclass(frozen=True)
class SimParameters:
    """The plant node's parameters, one typed field per spec of SIM_SPECS."""

    dt: float
    duration: float
    initial_position_deg: Tuple[float, float]
    initial_velocity_deg_per_s: Tuple[float, float]
    uncertainty_profile: str
    mode: str
    command_timeout: float
    clock_period_steps: int
    safe_damping: Tuple[float, float]
    effort_limit: Tuple[float, float]
    disturbance_torque: Tuple[float, float]
    disturbance_start: float
    disturbance_duration: float
    wait_for_observers: int
    observer_wait_timeout: float
    container_mass: float
    main_boom_mass: float
    aux_boom_mass: float
    main_boom_length: float
    aux_boom_length: float
    gravity: float
    realtime_priority: int
    cpu_affinity: str


Values = Union[SimParameters, Mapping[str, Any]]


def sim_parameters(values: Values) -> SimParameters:
    """SimParameters from checked values by name (or the SimParameters themselves)."""
    return values if isinstance(values, SimParameters) else typed(SimParameters, values)


def build_plant(values: Values) -> CranePlant:
    """The CranePlant the parameters describe."""
    p = sim_parameters(values)
    dt_ns = int(round(p.dt * 1e9))
    if dt_ns <= 0:
        raise ParameterValueError(f"parameter 'dt' = {p.dt!r} is below 1 ns")
    q0, v0 = p.initial_position_deg, p.initial_velocity_deg_per_s
    state = CraneState(
        math.radians(q0[0]), math.radians(q0[1]), math.radians(v0[0]), math.radians(v0[1])
    )
    nominal = crane_parameters(dataclasses.asdict(p))
    return CranePlant(make_profile(p.uncertainty_profile, nominal), dt_ns, state)


@dataclass(frozen=True)
class PlantOptions:
    """How the node runs the plant: mode, watchdog, limits, disturbance (see `plant_guard`)."""

    mode: str
    command_timeout_ns: int
    safe_damping: Tuple[float, float]
    effort_limit: Tuple[float, float]
    disturbance: Disturbance
    nominal: CraneParameters


def _pair(values: Tuple[float, float]) -> Tuple[float, float]:
    return (values[0], values[1])  # a tuple even when a caller passed a list


def build_options(values: Values) -> PlantOptions:
    """PlantOptions from parameter values; ParameterValueError naming the parameter and rule."""
    p = sim_parameters(values)
    realtime_settings(p.realtime_priority, p.cpu_affinity)  # refused here, at start-up
    dt = p.dt
    timeout = p.command_timeout
    realtime = p.mode == 'realtime'
    if realtime and timeout < 2.0 * dt:
        raise ParameterValueError(
            f"parameter 'command_timeout' = {timeout!r} s must be at least 2·dt = {2.0 * dt!r} s: "
            f"a command answering state k arrives after it and is applied over step k"
        )
    nominal = crane_parameters(dataclasses.asdict(p))
    # M11 is smallest at q2 = 0 (its cos q2 terms have negative coefficients); M22 is constant.
    m11, _, _, m22 = mass_matrix(nominal, 0.0)
    for i, (d, m) in enumerate(zip(p.safe_damping, (m11, m22))):
        if realtime and dt * d / m > 1.0:  # the safe effort acts in realtime only
            raise ParameterValueError(
                f"parameter 'safe_damping'[{i}] = {d!r} N·m·s/rad must keep dt·d/M_ii ≤ 1 "
                f"(here M_ii ≥ {m:.6g} kg·m², so d ≤ {m / dt:.6g}): a stiffer brake is not "
                f"integrated stably"
            )
    start_ns = int(round(p.disturbance_start * 1e9))
    duration_ns = int(round(p.disturbance_duration * 1e9))
    if p.disturbance_duration > 0.0 and duration_ns < 1:
        raise ParameterValueError(
            f"parameter 'disturbance_duration' = {p.disturbance_duration!r} s is below 1 ns; "
            f"use 0 to disable the disturbance"
        )
    return PlantOptions(
        mode=p.mode,
        command_timeout_ns=int(round(timeout * 1e9)),
        safe_damping=_pair(p.safe_damping),
        effort_limit=_pair(p.effort_limit),
        disturbance=Disturbance(_pair(p.disturbance_torque), start_ns, duration_ns),
        nominal=nominal,
    )
