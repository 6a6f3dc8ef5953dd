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

Everything here works on plain floats: 2×2 algebra written out beats numpy by an order
of magnitude at this size, and the control loop calls it a few times per millisecond.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Tuple

from ac_common.stamps import NANOSECONDS_PER_SECOND, stamp_seconds
from ac_common.types import Matrix2, Vector2

STANDARD_GRAVITY = 9.81  # m/s²; the paper does not state g


@dataclass(frozen=True)
class CraneParameters:
    """Physical parameters (Table 1 nominal values by default), SI units."""

    container_mass: float = 200.0  # m   [kg]
    main_boom_mass: float = 1000.0  # m1  [kg]
    aux_boom_mass: float = 400.0  # m2  [kg]
    main_boom_length: float = 15.0  # L   [m]
    aux_boom_length: float = 4.0  # l   [m]
    gravity: float = STANDARD_GRAVITY  # g [m/s²]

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
    m, m1, m2, L, l = (
        p.container_mass,
        p.main_boom_mass,
        p.aux_boom_mass,
        p.main_boom_length,
        p.aux_boom_length,
    )
    c2 = math.cos(q2)
    m11 = (
        m * ((l - L) ** 2 + 2.0 * L * (L - l * c2))
        + L * L * m1 / 3.0
        + m2 * (2.0 * l * l + 6.0 * L * (L - l * c2)) / 6.0
    )
    m12 = l * (2.0 * l * (3.0 * m + m2) - 3.0 * L * c2 * (2.0 * m + m2)) / 6.0
    m22 = l * l * (3.0 * m + m2) / 3.0
    return (m11, m12, m12, m22)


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
    k = p.aux_boom_length * p.main_boom_length * (2.0 * p.container_mass + p.aux_boom_mass)
    ks2 = k * math.sin(q2)
    return (ks2 * dq2, 0.5 * ks2 * dq2, -0.5 * ks2 * dq1, 0.0)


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
    g = p.gravity
    # s1 s2 − c1 c2 = −cos(q1 + q2)
    aux = (
        -0.5
        * g
        * p.aux_boom_length
        * (2.0 * p.container_mass + p.aux_boom_mass)
        * math.cos(q1 + q2)
    )
    g1 = (
        g
        * p.main_boom_length
        * math.cos(q1)
        * (p.container_mass + 0.5 * p.main_boom_mass + p.aux_boom_mass)
        + aux
    )
    return (g1, aux)


def potential_energy(p: CraneParameters, q1: float, q2: float) -> float:
    """V(q) whose gradient is G (EQUATIONS.md §1)."""
    g = p.gravity
    return g * p.main_boom_length * math.sin(q1) * (
        p.container_mass + 0.5 * p.main_boom_mass + p.aux_boom_mass
    ) - 0.5 * g * p.aux_boom_length * (2.0 * p.container_mass + p.aux_boom_mass) * math.sin(
        q1 + q2
    )


def kinetic_energy(p: CraneParameters, q2: float, dq1: float, dq2: float) -> float:
    """½ q̇ᵀ M q̇."""
    m11, m12, _, m22 = mass_matrix(p, q2)
    return 0.5 * (m11 * dq1 * dq1 + 2.0 * m12 * dq1 * dq2 + m22 * dq2 * dq2)


def bias_forces(p: CraneParameters, q1: float, q2: float, dq1: float, dq2: float) -> Vector2:
    """C(q̇, q) q̇ + G(q)."""
    k = p.aux_boom_length * p.main_boom_length * (2.0 * p.container_mass + p.aux_boom_mass)
    ks2 = k * math.sin(q2)
    g1, g2 = gravity_vector(p, q1, q2)
    return (ks2 * dq2 * dq1 + 0.5 * ks2 * dq2 * dq2 + g1, -0.5 * ks2 * dq1 * dq1 + g2)


def solve2(a: Matrix2, b1: float, b2: float) -> Vector2:
    """Solve the 2×2 system a·x = b by Cramer's rule."""
    a11, a12, a21, a22 = a
    det = a11 * a22 - a12 * a21
    return ((a22 * b1 - a12 * b2) / det, (a11 * b2 - a21 * b1) / det)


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
    h1, h2 = bias_forces(p, q1, q2, dq1, dq2)
    return solve2(mass_matrix(p, q2), u1 - h1, u2 - h2)


# --- model uncertainty ------------------------------------------------------------------

ParameterProfile = Callable[[float], CraneParameters]


def nominal_profile(base: CraneParameters = NOMINAL_PARAMETERS) -> ParameterProfile:
    """The nominal plant: the true parameters are the base parameters at every time."""

    def at(_t: float) -> CraneParameters:
        return base

    return at


def paper_sec52_profile(base: CraneParameters = NOMINAL_PARAMETERS) -> ParameterProfile:
    """Sec. 5.2 time-varying uncertainty (EQUATIONS.md §6).

    m = mᴺ(1 + 0.02 sin t), m1 = 1.02 m1ᴺ, m2 = 1.01 m2ᴺ,
    L = Lᴺ(1 + 0.02 sin(t + π/4)), l = lᴺ(1 + 0.01 sin(t + π/3)).
    ρ = 1.01 ρᴺ has no effect on M, C, G (see the module docstring).
    """
    m1 = 1.02 * base.main_boom_mass
    m2 = 1.01 * base.aux_boom_mass

    def at(t: float) -> CraneParameters:
        return CraneParameters(
            container_mass=base.container_mass * (1.0 + 0.02 * math.sin(t)),
            main_boom_mass=m1,
            aux_boom_mass=m2,
            main_boom_length=base.main_boom_length * (1.0 + 0.02 * math.sin(t + math.pi / 4.0)),
            aux_boom_length=base.aux_boom_length * (1.0 + 0.01 * math.sin(t + math.pi / 3.0)),
            gravity=base.gravity,
        )

    return at


UNCERTAINTY_PROFILES = {
    'nominal': nominal_profile,
    'paper_sec52': paper_sec52_profile,
}


def make_profile(name: str, base: CraneParameters = NOMINAL_PARAMETERS) -> ParameterProfile:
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
    h = 0.5 * dt
    p0 = profile(t)
    ph = profile(t + h)
    p1 = profile(t + dt)
    q1, q2, v1, v2 = state.q1, state.q2, state.dq1, state.dq2

    a1, a2 = acceleration(p0, q1, q2, v1, v2, u1, u2)
    k1q1, k1q2, k1v1, k1v2 = v1, v2, a1, a2

    b1, b2 = acceleration(ph, q1 + h * k1q1, q2 + h * k1q2, v1 + h * k1v1, v2 + h * k1v2, u1, u2)
    k2q1, k2q2, k2v1, k2v2 = v1 + h * k1v1, v2 + h * k1v2, b1, b2

    c1, c2 = acceleration(ph, q1 + h * k2q1, q2 + h * k2q2, v1 + h * k2v1, v2 + h * k2v2, u1, u2)
    k3q1, k3q2, k3v1, k3v2 = v1 + h * k2v1, v2 + h * k2v2, c1, c2

    d1, d2 = acceleration(
        p1, q1 + dt * k3q1, q2 + dt * k3q2, v1 + dt * k3v1, v2 + dt * k3v2, u1, u2
    )
    k4q1, k4q2, k4v1, k4v2 = v1 + dt * k3v1, v2 + dt * k3v2, d1, d2

    s = dt / 6.0
    return CraneState(
        q1 + s * (k1q1 + 2.0 * k2q1 + 2.0 * k3q1 + k4q1),
        q2 + s * (k1q2 + 2.0 * k2q2 + 2.0 * k3q2 + k4q2),
        v1 + s * (k1v1 + 2.0 * k2v1 + 2.0 * k3v1 + k4v1),
        v2 + s * (k1v2 + 2.0 * k2v2 + 2.0 * k3v2 + k4v2),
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

    Both the offline loop and the `ac_sim` node step this class, so they agree bit for bit.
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
