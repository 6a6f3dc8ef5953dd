"""Offline closed loop: plant + trajectory + controller in one loop, no DDS.

The ground truth the node graph must reproduce; it fixes the discretisation every loop
shares (docs/design.md): t_k = k·dt in integer ns, u_k held over [t_k, t_k + dt], RK4 with
stage-time parameters, forward-Euler α̃.

A law with a compiled step (`LawBase.compiled_step`) runs in `loop_kernel`, one compiled
loop over the very kernels the nodes call one step at a time (reference, law, α̃, RK4);
any other law (the safety layer's `GuardedLaw`, a test's stand-in) is stepped from Python
(`run_stepwise`).  Both give the same numbers, bit for bit.
"""

from __future__ import annotations

import gc
import math
from dataclasses import dataclass, field
from typing import List, Optional

import numpy as np

from ac_common.compiled import ARRAY, ARRAY2, B1, F8, I8, floats, kernel, record, vector
from ac_common.crane_model import (
    F5,
    NOMINAL_PARAMETERS,
    P6,
    U13,
    CraneParameters,
    CranePlant,
    CraneState,
    ProfileCoefficients,
    UncertaintyProfile,
    check_container_mass,
    make_profile,
    profile_coefficients,
    rk4_profile_kernel,
)
from ac_common.plant_effects import (
    A4,
    S6,
    PlantCore,
    PlantEffects,
    actuator_kernel,
    actuator_vector,
    delayed_index,
    disturbance_kernel,
    measure_row_kernel,
    noise_matrix,
)
from ac_common.stamps import NANOSECONDS_PER_SECOND, stamp_seconds, step_count
from ac_controller.adcbc import AdaptiveController, ControlOutput, Transformed, alpha_step_kernel
from ac_controller.baselines import law_step
from ac_controller.performance_bound import B6, bound_kernel, bound_vector
from ac_trajectory.cycloid import CycloidTrajectory, cycloid_kernel


def paper_initial_state() -> CraneState:
    """Sec. 5.2: q(0) = (10°, 118°), q̇(0) = (0.01, 0.01) °/s."""
    return CraneState(
        math.radians(10.0), math.radians(118.0), math.radians(0.01), math.radians(0.01)
    )


@dataclass(frozen=True)
class Scenario:
    """A closed-loop run: plant, initial state, reference, step and length."""

    dt_ns: int = 1_000_000
    duration: float = 60.0
    initial_state: CraneState = field(default_factory=paper_initial_state)
    uncertainty_profile: str = 'paper_sec52'
    plant: CraneParameters = NOMINAL_PARAMETERS
    # The sinusoid's values and the payload (`profile_coefficients`).
    coefficients: ProfileCoefficients = profile_coefficients()
    # Friction, actuator, effort limit, disturbance and sensors (all off by default).
    effects: PlantEffects = PlantEffects()
    trajectory: CycloidTrajectory = CycloidTrajectory()

    @property
    def step_count(self) -> int:
        """Number of control steps; the run has step_count + 1 states."""
        return step_count(self.duration, self.dt_ns)

    def validate(self) -> None:
        if self.dt_ns <= 0:
            raise ValueError(f'dt must be > 0, got {self.dt_ns} ns')
        if not (math.isfinite(self.duration) and self.duration > 0.0):
            raise ValueError(f'duration must be > 0, got {self.duration!r}')
        s = self.initial_state
        if not all(math.isfinite(v) for v in (s.q1, s.q2, s.dq1, s.dq2)):
            raise ValueError(f'initial state must be finite, got {s!r}')
        self.plant.validate()
        self.trajectory.validate()
        self.effects.validate()
        check_container_mass(self.profile(), self.dt_ns, self.step_count)

    def profile(self) -> UncertaintyProfile:
        """The true parameters over time (ValueError for an unknown profile)."""
        return make_profile(self.uncertainty_profile, self.plant, self.coefficients)


@dataclass
class ClosedLoopResult:
    """Arrays over the run: states have step_count + 1 rows, commands step_count."""

    stamp_ns: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    reference: np.ndarray
    bound: np.ndarray
    effort: np.ndarray
    alpha: np.ndarray  # α̃ used at each control step
    outputs: List[ControlOutput]
    # What /joint_states carries (delayed, noisy, quantised); the true state by default.
    measured_position: Optional[np.ndarray] = None
    measured_velocity: Optional[np.ndarray] = None
    applied_effort: Optional[np.ndarray] = None  # a_k held over step k (the actuator's)

    def __post_init__(self) -> None:
        if self.measured_position is None:
            self.measured_position = self.position
        if self.measured_velocity is None:
            self.measured_velocity = self.velocity
        if self.applied_effort is None:
            self.applied_effort = self.effort

    @property
    def time(self) -> np.ndarray:
        return self.stamp_ns / NANOSECONDS_PER_SECOND

    @property
    def error(self) -> np.ndarray:
        """The true tracking error q − P (the crane's, which the bound is about)."""
        return self.position - self.reference

    @property
    def measured_error(self) -> np.ndarray:
        """The error the controller saw: measured q − P."""
        return self.measured_position - self.reference

    def max_bound_ratio(self) -> np.ndarray:
        """Max over t of the true |e_i|/ϑ_i per joint (< 1 means the DDCP held)."""
        return np.max(np.abs(self.error) / self.bound, axis=0)

    def max_measured_bound_ratio(self) -> np.ndarray:
        """Max over t of the measured |e_i|/ϑ_i per joint."""
        return np.max(np.abs(self.measured_error) / self.bound, axis=0)


def run_closed_loop(
    scenario: Scenario, law, keep_outputs: bool = False, steps: Optional[int] = None
) -> ClosedLoopResult:
    """Simulate `scenario` under a control law, in the discretisation every loop shares.

    Parameters
    ----------
    scenario
        Plant, uncertainty profile, initial state, trajectory, dt and duration.
    law
        A control law, called as `law(t, q, dq, reference, alpha)` (`ControlLaw`).
    keep_outputs
        Keep every step's ControlOutput too.
    steps
        Stop after this many steps (default: the scenario's duration).

    Returns
    -------
    ClosedLoopResult
        Stamps, states, references, bounds, efforts and α̃ of every step.
    """
    compiled = getattr(law, 'compiled_step', None)
    step = compiled() if compiled is not None else None
    if step is None:
        return run_stepwise(scenario, law, keep_outputs, steps)
    scenario.validate()
    profile = scenario.profile()
    n = scenario.step_count if steps is None else steps
    s = scenario.initial_state
    kind, params = step
    pos, vel, mpos, mvel, ref, bnd, eff, applied, alphas, rows = loop_kernel(
        kind, params, profile.code, profile.base_vector, profile.coefficients,
        *effect_arguments(scenario.effects, scenario.dt_ns, n + 1),
        scenario.trajectory.vector, bound_vector(law.bound), scenario.dt_ns, n,
        s.q1, s.q2, s.dq1, s.dq2, *law.gains.initial_adaptive_gain, keep_outputs,
    )  # fmt: skip
    stamps = np.arange(n + 1, dtype=np.int64) * scenario.dt_ns
    outputs = _outputs_of_rows(rows) if keep_outputs else []
    return ClosedLoopResult(stamps, pos, vel, ref, bnd, eff, alphas, outputs, mpos, mvel, applied)


def effect_arguments(effects: PlantEffects, dt_ns: int, states: int) -> tuple:
    """`loop_kernel`'s plant-effect arguments, from `friction` to `noise`, in its order.

    (friction F5, actuator A4, effort limit V2, disturbance torque V2, disturbance start
    and duration [ns], sensor S6, measurement delay [steps], noise (states × 4 or 0 × 4)).
    """
    d = effects.disturbance
    return (
        tuple(float(v) for v in effects.friction),
        actuator_vector(effects, dt_ns / NANOSECONDS_PER_SECOND),
        (float(effects.effort_limit[0]), float(effects.effort_limit[1])),
        (float(d.torque[0]), float(d.torque[1])),
        int(d.start_ns),
        int(d.duration_ns),
        effects.sensor_vector,
        int(effects.measurement_delay_steps),
        noise_matrix(effects, states),
    )


def run_stepwise(
    scenario: Scenario, law, keep_outputs: bool = False, steps: Optional[int] = None
) -> ClosedLoopResult:
    """`run_closed_loop` one call at a time from Python, as the node graph steps the law.

    The plant (`CranePlant`), the reference and `AdaptiveController` are the objects the
    nodes drive; parameters and result as for `run_closed_loop`.
    """
    scenario.validate()
    plant = CranePlant(scenario.profile(), scenario.dt_ns, scenario.initial_state)
    core = PlantCore(plant, scenario.effects)
    controller = AdaptiveController(law)
    trajectory = scenario.trajectory
    bound = law.bound
    n = scenario.step_count if steps is None else steps

    stamps = np.arange(n + 1, dtype=np.int64) * scenario.dt_ns
    pos, vel = np.empty((n + 1, 2)), np.empty((n + 1, 2))
    mpos, mvel = np.empty((n + 1, 2)), np.empty((n + 1, 2))
    ref = np.empty((n + 1, 2))
    bnd = np.empty((n + 1, 2))
    eff, applied = np.empty((n, 2)), np.empty((n, 2))
    alphas = np.empty((n, 3))
    outputs: List[ControlOutput] = []

    for k in range(n + 1):
        stamp = plant.stamp_ns
        t = stamp_seconds(stamp)
        sample = trajectory.sample(t)
        state = plant.state
        q1, q2, v1, v2 = core.measured()
        pos[k] = (state.q1, state.q2)
        vel[k] = (state.dq1, state.dq2)
        mpos[k], mvel[k] = (q1, q2), (v1, v2)
        ref[k] = sample.position
        bnd[k] = bound.evaluate(t)[0]
        if k == n:
            break
        out = controller.update(stamp, (q1, q2), (v1, v2), sample)
        if keep_outputs:
            outputs.append(out)
        eff[k] = out.effort
        alphas[k] = controller.alpha
        applied[k] = core.step(out.effort).effort
    return ClosedLoopResult(stamps, pos, vel, ref, bnd, eff, alphas, outputs, mpos, mvel, applied)


# A ControlOutput as a row of `loop_kernel`'s output matrix: the Transformed fields
# (x, ẋ, d, a, e, ϑ, inside), then u, dα̃/dt, ε, Z, η, τ1, τ2, τ3.
OUTPUT_WIDTH = 28


def _outputs_of_rows(rows: np.ndarray) -> List[ControlOutput]:
    # The objects hold no cycles; without the collector's passes over the growing list
    # building them takes a fifth of the time.
    enabled = gc.isenabled()
    gc.disable()
    try:
        return [_output_of_row(row) for row in rows.tolist()]
    finally:
        if enabled:
            gc.enable()


def _output_of_row(r: List[float]) -> ControlOutput:
    tr = Transformed(
        (r[0], r[1]), (r[2], r[3]), (r[4], r[5]), (r[6], r[7]), (r[8], r[9]), (r[10], r[11]),
        r[12] != 0.0,
    )  # fmt: skip
    return ControlOutput(
        (r[13], r[14]), (r[15], r[16], r[17]), tr, (r[18], r[19]), r[20], r[21],
        (r[22], r[23]), (r[24], r[25]), (r[26], r[27]),
    )  # fmt: skip


V2, V3 = vector(2), vector(3)
TRANSFORMED = record(V2, V2, V2, V2, V2, V2, B1)  # the Transformed fields


@kernel(ARRAY2, I8, TRANSFORMED, V2, V3, V2, F8, F8, V2, V2, V2)
def _store_output(rows, k, tr, u, rate, eps, z, eta, tau1, tau2, tau3):
    """Row k of the output matrix in `_output_of_row`'s layout."""
    row = rows[k]
    row[0], row[1] = tr[0]
    row[2], row[3] = tr[1]
    row[4], row[5] = tr[2]
    row[6], row[7] = tr[3]
    row[8], row[9] = tr[4]
    row[10], row[11] = tr[5]
    row[12] = 1.0 if tr[6] else 0.0
    row[13], row[14] = u
    row[15], row[16], row[17] = rate
    row[18], row[19] = eps
    row[20], row[21] = z, eta
    row[22], row[23] = tau1
    row[24], row[25] = tau2
    row[26], row[27] = tau3


@kernel(
    I8, ARRAY, I8, P6, U13, F5, A4, V2, V2, I8, I8, S6, I8, ARRAY2,
    vector(4), B6, I8, I8, *floats(7), B1,
)  # fmt: skip
def loop_kernel(
    kind, params, profile_code, base, coefficients,
    friction, actuator, limit, torque, dist_start_ns, dist_duration_ns, sensor, delay, noise,
    trajectory, bound, dt_ns, n, q1, q2, v1, v2, al0, al1, al2, keep,
):  # fmt: skip
    """The whole run in compiled code, step by step as `run_stepwise` does it.

    Signature, in order: law kind (int64) and parameters (float64 array); the profile's
    code, base P6 and coefficients U13 (`UncertaintyProfile`); the plant's effects as
    `effect_arguments` gives them (friction F5, actuator A4 (β1, β2, R1·dt, R2·dt), effort
    limit V2, disturbance torque V2, its start and duration [ns] int64, sensor S6
    (σq1, σq2, σv1, σv2, r1, r2), delay [steps] int64, noise (n+1)×4 or 0×4); the
    trajectory's vector, the bound's B6, dt_ns and n (int64); q(0), q̇(0), α̃(0); keep.

    Returns (true q, true q̇, measured q, measured q̇, P, ϑ: (n+1)×2; u commanded,
    a applied: n×2; α̃: n×3; output rows).

    The reference (`cycloid_kernel`), the measurement (`measure_row_kernel`), the law
    (`law_step`), the Euler step of α̃ (`alpha_step_kernel`), the actuator
    (`actuator_kernel`), the disturbance (`disturbance_kernel`) and the plant's RK4 step
    with friction (`rk4_profile_kernel`) are the kernels the nodes call; the times are the
    same integer-nanosecond quotients.
    """
    pos = np.empty((n + 1, 2))
    vel = np.empty((n + 1, 2))
    mpos = np.empty((n + 1, 2))
    mvel = np.empty((n + 1, 2))
    ref = np.empty((n + 1, 2))
    bnd = np.empty((n + 1, 2))
    eff = np.empty((n, 2))
    applied = np.empty((n, 2))
    alphas = np.empty((n, 3))
    rows = np.empty((n if keep else 0, OUTPUT_WIDTH))
    start, target, duration, rho = trajectory
    dt = dt_ns / NANOSECONDS_PER_SECOND
    r0, r1, r2 = 0.0, 0.0, 0.0
    a1, a2 = 0.0, 0.0
    for k in range(n + 1):
        stamp = k * dt_ns
        t = stamp / NANOSECONDS_PER_SECOND
        p1, p2, dp1, dp2, ddp1, ddp2 = cycloid_kernel(start, target, duration, rho, t)
        th = bound_kernel(bound, t)
        pos[k, 0], pos[k, 1], vel[k, 0], vel[k, 1] = q1, q2, v1, v2
        j = delayed_index(k, delay)
        m1, m2, mv1, mv2 = measure_row_kernel(
            noise, k, sensor, pos[j, 0], pos[j, 1], vel[j, 0], vel[j, 1]
        )
        mpos[k, 0], mpos[k, 1], mvel[k, 0], mvel[k, 1] = m1, m2, mv1, mv2
        ref[k, 0], ref[k, 1], bnd[k, 0], bnd[k, 1] = p1, p2, th[0], th[1]
        if k == n:
            break
        if k > 0:
            gap = (stamp - (k - 1) * dt_ns) / NANOSECONDS_PER_SECOND
            (al0, al1, al2), _ = alpha_step_kernel(al0, al1, al2, r0, r1, r2, gap)
        tr, u, rate, eps, z, eta, tau1, tau2, tau3 = law_step(
            kind, params, t, m1, m2, mv1, mv2, p1, p2, dp1, dp2, ddp1, ddp2, al0, al1, al2
        )
        r0, r1, r2 = rate
        eff[k, 0], eff[k, 1] = u
        alphas[k, 0], alphas[k, 1], alphas[k, 2] = al0, al1, al2
        if keep:
            _store_output(rows, k, tr, u, rate, eps, z, eta, tau1, tau2, tau3)
        a1, a2, _, _ = actuator_kernel(actuator, limit, a1, a2, u[0], u[1], k == 0)
        applied[k, 0], applied[k, 1] = a1, a2
        w1, w2, acts = disturbance_kernel(torque, dist_start_ns, dist_duration_ns, stamp, dt_ns)
        t1, t2 = (a1 + w1, a2 + w2) if acts else (a1, a2)
        q1, q2, v1, v2 = rk4_profile_kernel(
            profile_code, base, coefficients, friction, t, dt, q1, q2, v1, v2, t1, t2
        )
    return pos, vel, mpos, mvel, ref, bnd, eff, applied, alphas, rows
