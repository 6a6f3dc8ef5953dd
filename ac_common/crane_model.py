"""Two-boom articulating crane dynamics (paper Eq. 1 and Appendix A), no ROS import.

    M(q, δ) q̈ + C(q̇, q, δ) q̇ + G(q, δ) = u

q1 is the main boom luffing angle, q2 the auxiliary boom angle, both in radians.
The formulas follow the paper as written (EQUATIONS.md §1).  One oddity is kept on
purpose: the container term of M11 is m((l − L)² + 2L(L − l c2)), which exceeds the
point-mass-at-the-tip term m(L² + l² − 2Ll c2) by 2L(L − l)m.  The tests check that the
model is nevertheless consistent (C from Christoffel symbols, G = ∂V/∂q, M ≻ 0).

ρ (auxiliary boom to container angle) enters no term of M, C or G.  The paper's
ρΔ = 1.01 ρᴺ therefore changes nothing in the dynamics; the trajectory is always
defined with the nominal ρ (a tracking target measured against 1.01 ρ would add a fixed
1.2° offset, more than ϑ2∞ = 1°, that no controller could remove).

Each equation is written once, as a compiled kernel (`ac_common.compiled`) on plain
floats; a parameter set is the tuple `CraneParameters.vector`, (m, m1, m2, L, l, g).  The
functions taking `CraneParameters` call those kernels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Tuple, Union

from ac_common.compiled import F8, I8, floats, kernel, vector
from ac_common.stamps import NANOSECONDS_PER_SECOND, stamp_seconds
from ac_common.types import Matrix2, Vector2

STANDARD_GRAVITY = 9.81  # m/s²; the paper does not state g

P6 = vector(6)  # (m, m1, m2, L, l, g)
ParameterVector = Tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class CraneParameters:
    """Physical parameters (Table 1 nominal values by default), SI units."""

    container_mass: float = 200.0  # m   [kg]
    main_boom_mass: float = 1000.0  # m1  [kg]
    aux_boom_mass: float = 400.0  # m2  [kg]
    main_boom_length: float = 15.0  # L   [m]
    aux_boom_length: float = 4.0  # l   [m]
    gravity: float = STANDARD_GRAVITY  # g [m/s²]

    @property
    def vector(self) -> ParameterVector:
        """(m, m1, m2, L, l, g) as floats: the parameter set the kernels take."""
        return (
            float(self.container_mass),
            float(self.main_boom_mass),
            float(self.aux_boom_mass),
            float(self.main_boom_length),
            float(self.aux_boom_length),
            float(self.gravity),
        )

    def validate(self) -> None:
        """Raise ValueError naming the first parameter that is not a positive finite number."""
        for name in (
            'container_mass',
            'main_boom_mass',
            'aux_boom_mass',
            'main_boom_length',
            'aux_boom_length',
            'gravity',
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be a positive finite number, got {value!r}')
        # The paper's container term of M11, m((l − L)² + 2L(L − l c2)), keeps M positive
        # definite for l ≤ L only (with l > L, det M < 0 at some q2).
        if self.aux_boom_length > self.main_boom_length:
            raise ValueError(
                f'aux_boom_length ({self.aux_boom_length!r} m) must not exceed '
                f'main_boom_length ({self.main_boom_length!r} m): the model\'s M is '
                f'not positive definite then'
            )


NOMINAL_PARAMETERS = CraneParameters()


# --- the equations (compiled) -----------------------------------------------------------


@kernel(P6, F8)
def mass_matrix_kernel(p, q2):
    """M(q) of Appendix A, row-major (M11, M12, M21, M22); see `mass_matrix`."""
    m, m1, m2, L, l, _ = p
    c2 = math.cos(q2)
    m11 = (
        m * ((l - L) * (l - L) + 2.0 * L * (L - l * c2))
        + L * L * m1 / 3.0
        + m2 * (2.0 * l * l + 6.0 * L * (L - l * c2)) / 6.0
    )
    m12 = l * (2.0 * l * (3.0 * m + m2) - 3.0 * L * c2 * (2.0 * m + m2)) / 6.0
    m22 = l * l * (3.0 * m + m2) / 3.0
    return (m11, m12, m12, m22)


@kernel(P6, F8, F8, F8)
def coriolis_kernel(p, q2, dq1, dq2):
    """C(q̇, q) of Appendix A, row-major; see `coriolis_matrix`."""
    m, _, m2, L, l, _ = p
    ks2 = l * L * (2.0 * m + m2) * math.sin(q2)
    return (ks2 * dq2, 0.5 * ks2 * dq2, -0.5 * ks2 * dq1, 0.0)


@kernel(P6, F8, F8)
def gravity_kernel(p, q1, q2):
    """G(q) of Appendix A, the gradient of V; see `gravity_vector`."""
    m, m1, m2, L, l, g = p
    # s1 s2 − c1 c2 = −cos(q1 + q2)
    aux = -0.5 * g * l * (2.0 * m + m2) * math.cos(q1 + q2)
    return (g * L * math.cos(q1) * (m + 0.5 * m1 + m2) + aux, aux)


@kernel(P6, F8, F8)
def potential_energy_kernel(p, q1, q2):
    """V(q) = gLs1(m + m1/2 + m2) − ½gl(2m + m2)sin(q1 + q2) (EQUATIONS.md §1)."""
    m, m1, m2, L, l, g = p
    return g * L * math.sin(q1) * (m + 0.5 * m1 + m2) - 0.5 * g * l * (2.0 * m + m2) * math.sin(
        q1 + q2
    )


@kernel(P6, F8, F8, F8, F8)
def bias_kernel(p, q1, q2, dq1, dq2):
    """C(q̇, q) q̇ + G(q); see `bias_forces`."""
    c11, c12, c21, _ = coriolis_kernel(p, q2, dq1, dq2)
    g1, g2 = gravity_kernel(p, q1, q2)
    return (c11 * dq1 + c12 * dq2 + g1, c21 * dq1 + g2)


@kernel(*floats(6))
def solve2_kernel(a11, a12, a21, a22, b1, b2):
    """Solve the 2×2 system a·x = b by Cramer's rule."""
    det = a11 * a22 - a12 * a21
    return ((a22 * b1 - a12 * b2) / det, (a11 * b2 - a21 * b1) / det)


@kernel(P6, *floats(6))
def acceleration_kernel(p, q1, q2, dq1, dq2, u1, u2):
    """q̈ = M⁻¹ (u − C q̇ − G) (Eq. 1); see `acceleration`."""
    h1, h2 = bias_kernel(p, q1, q2, dq1, dq2)
    m11, m12, m21, m22 = mass_matrix_kernel(p, q2)
    return solve2_kernel(m11, m12, m21, m22, u1 - h1, u2 - h2)


# The uncertainty profiles by code (`UncertaintyProfile.code`).
PROFILE_NOMINAL = 0
PROFILE_PAPER_SEC52 = 1


@kernel(I8, P6, F8)
def profile_kernel(code, base, t):
    """The true parameters at time t [s] of profile `code` around `base` (EQUATIONS.md §6).

    nominal: `base` at every time.  paper_sec52: m = mᴺ(1 + 0.02 sin t), m1 = 1.02 m1ᴺ,
    m2 = 1.01 m2ᴺ, L = Lᴺ(1 + 0.02 sin(t + π/4)), l = lᴺ(1 + 0.01 sin(t + π/3)).
    ρ = 1.01 ρᴺ has no effect on M, C, G (see the module docstring).
    """
    m, m1, m2, L, l, g = base
    if code == PROFILE_PAPER_SEC52:
        return (
            m * (1.0 + 0.02 * math.sin(t)),
            1.02 * m1,
            1.01 * m2,
            L * (1.0 + 0.02 * math.sin(t + math.pi / 4.0)),
            l * (1.0 + 0.01 * math.sin(t + math.pi / 3.0)),
            g,
        )
    return base


@kernel(P6, P6, P6, *floats(7))
def rk4_kernel(p0, ph, p1, dt, q1, q2, v1, v2, u1, u2):
    """One RK4 step with the parameters p0, ph, p1 at t, t + dt/2, t + dt; see `rk4_step`."""
    h = 0.5 * dt
    a1, a2 = acceleration_kernel(p0, q1, q2, v1, v2, u1, u2)
    k1q1, k1q2, k1v1, k1v2 = v1, v2, a1, a2

    b1, b2 = acceleration_kernel(
        ph, q1 + h * k1q1, q2 + h * k1q2, v1 + h * k1v1, v2 + h * k1v2, u1, u2
    )
    k2q1, k2q2, k2v1, k2v2 = v1 + h * k1v1, v2 + h * k1v2, b1, b2

    c1, c2 = acceleration_kernel(
        ph, q1 + h * k2q1, q2 + h * k2q2, v1 + h * k2v1, v2 + h * k2v2, u1, u2
    )
    k3q1, k3q2, k3v1, k3v2 = v1 + h * k2v1, v2 + h * k2v2, c1, c2

    d1, d2 = acceleration_kernel(
        p1, q1 + dt * k3q1, q2 + dt * k3q2, v1 + dt * k3v1, v2 + dt * k3v2, u1, u2
    )
    k4q1, k4q2, k4v1, k4v2 = v1 + dt * k3v1, v2 + dt * k3v2, d1, d2

    s = dt / 6.0
    return (
        q1 + s * (k1q1 + 2.0 * k2q1 + 2.0 * k3q1 + k4q1),
        q2 + s * (k1q2 + 2.0 * k2q2 + 2.0 * k3q2 + k4q2),
        v1 + s * (k1v1 + 2.0 * k2v1 + 2.0 * k3v1 + k4v1),
        v2 + s * (k1v2 + 2.0 * k2v2 + 2.0 * k3v2 + k4v2),
    )


@kernel(I8, P6, *floats(8))
def rk4_profile_kernel(code, base, t, dt, q1, q2, v1, v2, u1, u2):
    """`rk4_kernel` with the parameters of profile `code` at the stage times."""
    p0 = profile_kernel(code, base, t)
    ph = profile_kernel(code, base, t + 0.5 * dt)
    p1 = profile_kernel(code, base, t + dt)
    return rk4_kernel(p0, ph, p1, dt, q1, q2, v1, v2, u1, u2)


# --- the functions on CraneParameters ---------------------------------------------------


def mass_matrix(p: CraneParameters, q2: float) -> Matrix2:
    """M(q) of Appendix A; depends on q2 only.

    Parameters
    ----------
    p
        The crane's parameters (true or nominal).
    q2
        Auxiliary boom angle [rad].

    Returns
    -------
    Matrix2
        (M11, M12, M21, M22) [kg·m²], row-major; M21 = M12.

    References
    ----------
    Eq. 1 and Appendix A; EQUATIONS.md §1.
    """
    return mass_matrix_kernel(p.vector, q2)


def coriolis_matrix(p: CraneParameters, q2: float, dq1: float, dq2: float) -> Matrix2:
    """C(q̇, q) of Appendix A (a valid, non-skew-symmetric factorisation).

    Parameters
    ----------
    p
        The crane's parameters.
    q2
        Auxiliary boom angle [rad].
    dq1, dq2
        Joint velocities [rad/s].

    Returns
    -------
    Matrix2
        C row-major [kg·m²/s].

    References
    ----------
    Eq. 1 and Appendix A; EQUATIONS.md §1.
    """
    return coriolis_kernel(p.vector, q2, dq1, dq2)


def gravity_vector(p: CraneParameters, q1: float, q2: float) -> Vector2:
    """G(q) of Appendix A, the gradient of `potential_energy`.

    Parameters
    ----------
    p
        The crane's parameters.
    q1, q2
        Main and auxiliary boom angles [rad].

    Returns
    -------
    Vector2
        (G1, G2) [N·m].

    References
    ----------
    Eq. 1 and Appendix A; V = gLs1(m + m1/2 + m2) − ½gl(2m + m2)sin(q1 + q2), EQUATIONS.md §1.
    """
    return gravity_kernel(p.vector, q1, q2)


def potential_energy(p: CraneParameters, q1: float, q2: float) -> float:
    """V(q) whose gradient is G (EQUATIONS.md §1)."""
    return potential_energy_kernel(p.vector, q1, q2)


def kinetic_energy(p: CraneParameters, q2: float, dq1: float, dq2: float) -> float:
    """½ q̇ᵀ M q̇."""
    m11, m12, _, m22 = mass_matrix(p, q2)
    return 0.5 * (m11 * dq1 * dq1 + 2.0 * m12 * dq1 * dq2 + m22 * dq2 * dq2)


def bias_forces(p: CraneParameters, q1: float, q2: float, dq1: float, dq2: float) -> Vector2:
    """C(q̇, q) q̇ + G(q)."""
    return bias_kernel(p.vector, q1, q2, dq1, dq2)


def solve2(a: Matrix2, b1: float, b2: float) -> Vector2:
    """Solve the 2×2 system a·x = b by Cramer's rule."""
    return solve2_kernel(a[0], a[1], a[2], a[3], b1, b2)


def acceleration(
    p: CraneParameters, q1: float, q2: float, dq1: float, dq2: float, u1: float, u2: float
) -> Vector2:
    """Joint acceleration q̈ = M⁻¹ (u − C q̇ − G).

    Parameters
    ----------
    p
        The crane's parameters.
    q1, q2
        Joint angles [rad].
    dq1, dq2
        Joint velocities [rad/s].
    u1, u2
        Joint torques [N·m].

    Returns
    -------
    Vector2
        (q̈1, q̈2) [rad/s²].

    References
    ----------
    Eq. 1.
    """
    return acceleration_kernel(p.vector, q1, q2, dq1, dq2, u1, u2)


# --- model uncertainty ------------------------------------------------------------------


@dataclass(frozen=True)
class UncertaintyProfile:
    """The true parameters as a function of time: `profile(t)` → CraneParameters.

    `code` names the compiled profile (`profile_kernel`); `base` is the parameter set it
    varies around.  The plant and the compiled loop evaluate it inside the RK4 step.
    """

    code: int
    base: CraneParameters = NOMINAL_PARAMETERS
    base_vector: ParameterVector = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, 'base_vector', self.base.vector)

    def __call__(self, t: float) -> CraneParameters:
        return CraneParameters(*profile_kernel(self.code, self.base_vector, t))


# Any callable t → CraneParameters is a profile; an `UncertaintyProfile` is stepped in
# compiled code, another callable is evaluated in Python at the stage times.
ParameterProfile = Union[UncertaintyProfile, Callable[[float], CraneParameters]]


def nominal_profile(base: CraneParameters = NOMINAL_PARAMETERS) -> UncertaintyProfile:
    """The nominal plant: the true parameters are the base parameters at every time."""
    return UncertaintyProfile(PROFILE_NOMINAL, base)


def paper_sec52_profile(base: CraneParameters = NOMINAL_PARAMETERS) -> UncertaintyProfile:
    """Sec. 5.2 time-varying uncertainty (EQUATIONS.md §6, `profile_kernel`).

    m = mᴺ(1 + 0.02 sin t), m1 = 1.02 m1ᴺ, m2 = 1.01 m2ᴺ,
    L = Lᴺ(1 + 0.02 sin(t + π/4)), l = lᴺ(1 + 0.01 sin(t + π/3)).
    ρ = 1.01 ρᴺ has no effect on M, C, G (see the module docstring).
    """
    return UncertaintyProfile(PROFILE_PAPER_SEC52, base)


UNCERTAINTY_PROFILES = {
    'nominal': nominal_profile,
    'paper_sec52': paper_sec52_profile,
}


def make_profile(name: str, base: CraneParameters = NOMINAL_PARAMETERS) -> UncertaintyProfile:
    """Look a profile up by name; ValueError lists the known names."""
    try:
        factory = UNCERTAINTY_PROFILES[name]
    except KeyError:
        raise ValueError(
            f'unknown uncertainty profile {name!r}; '
            f'known: {", ".join(sorted(UNCERTAINTY_PROFILES))}'
        ) from None
    return factory(base)


# --- integration ------------------------------------------------------------------------


@dataclass(frozen=True)
class CraneState:
    """Joint positions [rad] and velocities [rad/s]."""

    q1: float
    q2: float
    dq1: float
    dq2: float


def rk4_step(
    profile: ParameterProfile, t: float, dt: float, state: CraneState, u1: float, u2: float
) -> CraneState:
    """One classical RK4 step with u held over [t, t + dt].

    Parameters
    ----------
    profile
        The true parameters as a function of time [s].
    t, dt
        Step start and length [s]; the parameters are evaluated at each stage's time
        (t, t + dt/2, t + dt), the discretisation every loop shares, so that every
        implementation agrees bit for bit.
    state
        q, q̇ at t.
    u1, u2
        Joint torques held over the step [N·m].

    Returns
    -------
    CraneState
        q, q̇ at t + dt.

    References
    ----------
    Eq. 1; EQUATIONS.md §6 for the Sec. 5.2 profile.
    """
    s = state
    if isinstance(profile, UncertaintyProfile):
        return CraneState(
            *rk4_profile_kernel(
                profile.code, profile.base_vector, t, dt, s.q1, s.q2, s.dq1, s.dq2, u1, u2
            )
        )
    p0, ph, p1 = profile(t), profile(t + 0.5 * dt), profile(t + dt)
    return CraneState(
        *rk4_kernel(p0.vector, ph.vector, p1.vector, dt, s.q1, s.q2, s.dq1, s.dq2, u1, u2)
    )


TRUTH_KEYS = (
    'container_mass',
    'main_boom_mass',
    'aux_boom_mass',
    'main_boom_length',
    'aux_boom_length',
    'M11',
    'M12',
    'M22',
)


def ground_truth(params: CraneParameters, q2: float) -> Tuple[Tuple[str, float], ...]:
    """What only the plant knows at a state: its true parameters and true M(q).

    Published on /ac/plant_truth so that analysis can evaluate Assumption 1's W
    (Eqs. 24–27), which needs the true Θ = M·diag(d).
    """
    m11, m12, _, m22 = mass_matrix(params, q2)
    return tuple(
        zip(
            TRUTH_KEYS,
            (
                params.container_mass,
                params.main_boom_mass,
                params.aux_boom_mass,
                params.main_boom_length,
                params.aux_boom_length,
                m11,
                m12,
                m22,
            ),
        )
    )


class CranePlant:
    """The simulated crane: integer-nanosecond time, state, and one RK4 step per command.

    Both the offline loop and the `ac_sim` node step this class (the compiled offline loop
    calls the same `rk4_profile_kernel`), so they agree bit for bit.
    """

    def __init__(self, profile: ParameterProfile, dt_ns: int, initial_state: CraneState):
        if dt_ns <= 0:
            raise ValueError(f'dt must be > 0, got {dt_ns} ns')
        self.profile = profile
        self.dt_ns = int(dt_ns)
        self.dt = self.dt_ns / NANOSECONDS_PER_SECOND
        self.step_index = 0
        self.state = initial_state

    @property
    def stamp_ns(self) -> int:
        return self.step_index * self.dt_ns

    def ground_truth(self) -> Tuple[Tuple[str, float], ...]:
        """True parameters and M at the current state (see `ground_truth`)."""
        return ground_truth(self.profile(stamp_seconds(self.stamp_ns)), self.state.q2)

    def step(self, u1: float, u2: float) -> CraneState:
        """Hold u over [t_k, t_k + dt] and advance to t_{k+1}."""
        t = stamp_seconds(self.stamp_ns)
        self.state = rk4_step(self.profile, t, self.dt, self.state, u1, u2)
        self.step_index += 1
        return self.state
