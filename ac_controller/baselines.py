"""The baseline controllers the paper compares ADCBC with (Sec. 5), no ROS import.

Every law here has the interface of `AdcbcLaw`: attributes `.model` (nominal model),
`.bound` (the performance bound, for the margin and the diagnostics whether or not the law
uses it) and `.gains` (`ControllerGains`; `AdaptiveController` reads α̃(t0) from it), and
`law(t, q, q̇, P, α̃) -> ControlOutput`, so the node publishes the same topics and state
fields for every `controller_type`:

- `acbc` (`AcbcLaw`) — Sec. 5.2's conventional adaptive CBC [28–30]: the same τ1, τ2, τ3
  and adaptive law (Eqs. 21–34) on e = q − P itself, no diffeomorphism;
- `cbc` (`CbcLaw`) — Sec. 5.1's CBC: τ1 + τ2 on the nominal model, no τ3, no adaptation;
- `lqr` (`LqrLaw`) — LQR on the model linearised at the start configuration;
- `smc` (`SlidingModeLaw`) — sliding-mode control with a sign function, the paper's
  chattering reference [23];
- `pd_gravity` (`PdGravityLaw`) — PD plus nominal gravity compensation, what cranes use today.

The constraint-based laws differ from ADCBC only in the transform (`identity_transform`
instead of `diffeomorphism`) or in `robust`; they reuse `constraint_based_effort`.

For the laws that are not constraint-based, `ControlOutput` is filled as follows, so the
published fields keep a meaning: `transformed` is `identity_transform` (x = e, ẋ = ė,
d = (1, 1), a = P̈, with ϑ for the margin); τ1 is the model feedforward (gravity and, for
SMC, Mᴺ P̈ + Cᴺ q̇), τ2 the feedback part, τ3 the switching part (SMC) or zero; ε is the
sliding variable s for SMC and the servo-constraint residual ė + ξe (Eq. 16 applied to e)
otherwise; Z = η = 0 and dα̃/dt = 0.

Default gains of PD and LQR come from one design rule: the nominal inertia Mᴺ at the start
configuration q(0) = P(0) = (5°, 115°) of the Sec. 5 task and a critically damped natural
frequency ω = 2 rad/s per joint.  That is twenty times the bound's decay rate λ = 0.1 s⁻¹,
so the Sec. 5.2 initial deviation dies out well before ϑ shrinks onto it, and it keeps the
feedback torques a fraction of the gravity torque.  For the PD this gives the gains
directly; for the LQR it gives the weights (`_lqr_defaults`), and the CARE then adds what
the linear model knows at q_lin (the coupling of Mᴺ and ∂G/∂q).  What the two do with
gravity differs: PD compensates Gᴺ(q) where the boom is, LQR holds G(q_lin) of the start.
That is the nonlinearity the paper blames LQR's failure on.

Per-step code is plain floats (2×2 algebra written out), as in `adcbc`; numpy and scipy are
used at construction only (the LQR gain).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Tuple

from ac_common.crane_model import (
    NOMINAL_PARAMETERS,
    CraneParameters,
    bias_forces,
    gravity_vector,
    mass_matrix,
)
from ac_common.types import Matrix2, ReferenceSample, Vector2, Vector3
from ac_controller.adcbc import (
    ConstraintBasedLaw,
    ControllerGains,
    ControlOutput,
    LawBase,
    Transformed,
)
from ac_controller.performance_bound import PerformanceBound

Vector4 = Tuple[float, float, float, float]

ZERO2: Vector2 = (0.0, 0.0)
ZERO3: Vector3 = (0.0, 0.0, 0.0)

# The design rule of the PD and LQR defaults (module docstring).
DESIGN_FREQUENCY = 2.0  # ω [rad/s], critically damped
START_CONFIGURATION_DEG: Vector2 = (5.0, 115.0)  # q(0) = P(0) of the Sec. 5 task [deg]


def _three_digits(value: float) -> float:
    """Round a derived default to three significant digits, so it reads well in a table."""
    return float(f'{value:.3g}')


def _start_inertia() -> Vector2:
    m11, _, _, m22 = mass_matrix(NOMINAL_PARAMETERS, math.radians(START_CONFIGURATION_DEG[1]))
    return (m11, m22)


_START_INERTIA = _start_inertia()


def identity_transform(
    t: float, q: Vector2, dq: Vector2, ref: ReferenceSample, bound: PerformanceBound
) -> Transformed:
    """The servo constraint on e = q − P itself: x = e, ẋ = ė, d = (1, 1), a = P̈.

    Then Θ = M (Eq. 15 with diag(d) = I) and q̈ = ẍ + P̈.  The bound is only evaluated for the
    diagnostics (error, bound, inside_bound); nothing here divides by it, so the transform is
    finite for every finite input.
    """
    (v1, v2), _, _ = bound.evaluate(t)
    e1, e2 = q[0] - ref.position[0], q[1] - ref.position[1]
    de1, de2 = dq[0] - ref.velocity[0], dq[1] - ref.velocity[1]
    return Transformed(
        (e1, e2),
        (de1, de2),
        (1.0, 1.0),
        ref.acceleration,
        (e1, e2),
        (v1, v2),
        abs(e1) < v1 and abs(e2) < v2,
    )


# --- the constraint-based baselines -----------------------------------------------------


class AcbcLaw(ConstraintBasedLaw):
    """Conventional adaptive CBC (Sec. 5.2, [28–30]): Eqs. 16–34 with x = e, no diffeomorphism.

    The servo constraint is ė + ξe = 0 (so the target is ë = −ξė), Z̃ is built from e and ė
    and Θᴺ = Mᴺ.  Nothing in it knows ϑ, so nothing keeps |e| < ϑ: the paper's Fig. 7 shows
    it tracking but leaving the bound under the Sec. 5.2 uncertainty.
    """

    transform = staticmethod(identity_transform)


class CbcLaw(ConstraintBasedLaw):
    """CBC for the nominal crane (Sec. 5.1): u = τ1 + τ2 (Eqs. 21, 23), no τ3, no adaptation.

    Sec. 5.1 compares "CBC" on the nominal crane; the CBC the paper defines for the nominal
    crane is Sec. 3.2's, titled "Guaranteeing the DDCP for a nominal AC", which acts on the
    nominal *transformed* plant (Eq. 20) and so uses the diffeomorphism of Eq. 10.  Sec. 5.1
    plots ϑ with its errors and is titled "Benefits of constraint-based control", i.e. it
    shows the paper's own design without the robust term.  This law therefore keeps the
    diffeomorphism; the version without it is the subject of Sec. 5.2 (`AcbcLaw`).  τ2 is
    kept because the comparison is run with the Sec. 5.2 initial deviation (EQUATIONS.md §6);
    on a plant that starts on the reference, τ2 is zero anyway.
    """

    robust = False


# --- the laws that are not constraint-based ---------------------------------------------


def servo_residual(tr: Transformed, servo_gain: Vector2) -> Vector2:
    """ė + ξe: how far the motion is from the servo constraint of Eq. 16 applied to e."""
    return (tr.dx[0] + servo_gain[0] * tr.x[0], tr.dx[1] + servo_gain[1] * tr.x[1])


def fixed_gain_output(
    tr: Transformed, feedforward: Vector2, feedback: Vector2, switching: Vector2, epsilon: Vector2
) -> ControlOutput:
    """A ControlOutput of a non-adaptive law: u = τ1 + τ2 + τ3, dα̃/dt = 0, Z = η = 0."""
    effort = (
        feedforward[0] + feedback[0] + switching[0],
        feedforward[1] + feedback[1] + switching[1],
    )
    return ControlOutput(effort, ZERO3, tr, epsilon, 0.0, 0.0, feedforward, feedback, switching)


def _positive_pair(name: str, symbol: str, values: Vector2) -> None:
    for i, v in enumerate(values):
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError(f'{name}[{i}] ({symbol}) must be a positive finite number, got {v!r}')


@dataclass(frozen=True)
class PdGains:
    """Kp, Kd of u = Gᴺ(q) − Kp e − Kd ė, per joint [N·m/rad, N·m·s/rad].

    Defaults: Kp_i = Mᴺ_ii ω², Kd_i = 2 Mᴺ_ii ω at the start configuration, ω = 2 rad/s
    (module docstring), to three digits.
    """

    stiffness: Vector2 = tuple(_three_digits(m * DESIGN_FREQUENCY**2) for m in _START_INERTIA)
    damping: Vector2 = tuple(_three_digits(2.0 * m * DESIGN_FREQUENCY) for m in _START_INERTIA)

    def validate(self) -> None:
        _positive_pair('pd_stiffness', 'Kp', self.stiffness)
        _positive_pair('pd_damping', 'Kd', self.damping)


class PdGravityLaw(LawBase):
    """PD with nominal gravity compensation: u = Gᴺ(q) − Kp e − Kd ė.

    With e = ė = 0 the effort is exactly Gᴺ(q), so on the nominal plant a boom at rest on a
    resting reference stays there.  Along the move the error is driven only by what it leaves
    out, Mᴺ P̈ + Cᴺ q̇ (small for a 60 s cycloid), so it tracks the nominal crane well; it has no
    mechanism that knows ϑ.  τ1 = Gᴺ(q), τ2 = −Kp e − Kd ė, τ3 = 0, ε = ė + ξe.
    """

    def __init__(
        self,
        model: CraneParameters = NOMINAL_PARAMETERS,
        bound: PerformanceBound = PerformanceBound(),
        gains: ControllerGains = ControllerGains(),
        pd: PdGains = PdGains(),
    ):
        super().__init__(model, bound, gains)
        pd.validate()
        self.pd = pd

    def __call__(
        self, t: float, q: Vector2, dq: Vector2, ref: ReferenceSample, alpha: Vector3
    ) -> ControlOutput:
        tr = identity_transform(t, q, dq, ref, self.bound)
        (kp1, kp2), (kd1, kd2) = self.pd.stiffness, self.pd.damping
        (e1, e2), (de1, de2) = tr.x, tr.dx
        feedback = (-kp1 * e1 - kd1 * de1, -kp2 * e2 - kd2 * de2)
        return fixed_gain_output(
            tr,
            gravity_vector(self.model, q[0], q[1]),
            feedback,
            ZERO2,
            servo_residual(tr, self.gains.servo_gain),
        )


@dataclass(frozen=True)
class SmcGains:
    """Λ of the sliding surface s = ė + Λe [1/s] and K of the switching term [rad/s²].

    Defaults: Λ = 1 s⁻¹, ten times the bound's decay rate, so on the surface e decays much
    faster than ϑ shrinks.  K = 0.1 rad/s² exceeds the largest acceleration error of the
    nominal model under the Sec. 5.2 uncertainty along the reference (about 0.02 and
    0.05 rad/s² for the two joints), as the switching gain of an SMC must, and reaches the
    surface from the Sec. 5.2 initial deviation (s(0) ≈ 0.09 rad/s) in about a second.
    """

    surface_gain: Vector2 = (1.0, 1.0)
    switching_gain: Vector2 = (0.1, 0.1)

    def validate(self) -> None:
        _positive_pair('smc_surface_gain', 'Λ', self.surface_gain)
        _positive_pair('smc_switching_gain', 'K', self.switching_gain)


def sign(value: float) -> float:
    """Return −1, 0 or 1: the discontinuous switch (no boundary layer, on purpose)."""
    return 1.0 if value > 0.0 else (-1.0 if value < 0.0 else 0.0)


class SlidingModeLaw(LawBase):
    """Sliding-mode control with a sign function: the paper's chattering reference.

    Sec. 5.1, [23]:

        s = ė + Λe,   u = Mᴺ(P̈ − Λė) + Cᴺ q̇ + Gᴺ − Mᴺ K sign(s)

    [23] is an adaptive integral SMC for a tower crane; the paper gives no formula for the SMC
    it compares, so this is the plain first-order SMC on the nominal model.  On the nominal
    plant it gives ṡ = −K sign(s): s reaches 0 in |s(0)|/K and then e decays as e^(−Λt).  In
    discrete time with u held over each step, s cannot stay on 0: sign(s) flips about every
    step and u jumps by 2 Mᴺ K each time.  That chattering is the point of this law in the
    comparison (Fig. 6), so there is deliberately no saturation or boundary layer.

    τ1 = Mᴺ P̈ + Cᴺ q̇ + Gᴺ, τ2 = −Mᴺ Λ ė, τ3 = −Mᴺ K sign(s), ε = s.
    """

    def __init__(
        self,
        model: CraneParameters = NOMINAL_PARAMETERS,
        bound: PerformanceBound = PerformanceBound(),
        gains: ControllerGains = ControllerGains(),
        smc: SmcGains = SmcGains(),
    ):
        super().__init__(model, bound, gains)
        smc.validate()
        self.smc = smc

    def __call__(
        self, t: float, q: Vector2, dq: Vector2, ref: ReferenceSample, alpha: Vector3
    ) -> ControlOutput:
        tr = identity_transform(t, q, dq, ref, self.bound)
        (lam1, lam2), (k1, k2) = self.smc.surface_gain, self.smc.switching_gain
        (e1, e2), (de1, de2) = tr.x, tr.dx
        s1, s2 = de1 + lam1 * e1, de2 + lam2 * e2
        m11, m12, m21, m22 = mass_matrix(self.model, q[1])
        h1, h2 = bias_forces(self.model, q[0], q[1], dq[0], dq[1])
        pa1, pa2 = ref.acceleration
        feedforward = (m11 * pa1 + m12 * pa2 + h1, m21 * pa1 + m22 * pa2 + h2)
        r1, r2 = lam1 * de1, lam2 * de2
        feedback = (-(m11 * r1 + m12 * r2), -(m21 * r1 + m22 * r2))
        w1, w2 = k1 * sign(s1), k2 * sign(s2)
        switching = (-(m11 * w1 + m12 * w2), -(m21 * w1 + m22 * w2))
        return fixed_gain_output(tr, feedforward, feedback, switching, (s1, s2))


# --- LQR --------------------------------------------------------------------------------


def gravity_jacobian(p: CraneParameters, q1: float, q2: float) -> Matrix2:
    """∂G/∂q, the Hessian of V = gLs1(m + m1/2 + m2) − ½gl(2m + m2)sin(q1 + q2) (symmetric)."""
    g = p.gravity
    aux = (
        0.5
        * g
        * p.aux_boom_length
        * (2.0 * p.container_mass + p.aux_boom_mass)
        * math.sin(q1 + q2)
    )
    main = (
        -g
        * p.main_boom_length
        * math.sin(q1)
        * (p.container_mass + 0.5 * p.main_boom_mass + p.aux_boom_mass)
    )
    return (main + aux, aux, aux, aux)


def _lqr_defaults() -> Tuple[Vector4, Vector2]:
    """Q = diag(1, 1, 2/ω², 2/ω²), R = diag(1/(Mᴺ_ii ω²)²): stiffness Mᴺ_ii ω², damping 2Mᴺ_ii ω.

    For one joint, M z̈ = u with these weights gives K = [√(Q_e/R), √(Q_v/R + 2M√(Q_e/R))]
    = [Mω², 2Mω]: the PD defaults.  The coupling and ∂G/∂q shift the gains a little.
    """
    w = DESIGN_FREQUENCY
    state = (1.0, 1.0, 2.0 / w**2, 2.0 / w**2)
    return state, tuple(_three_digits(1.0 / (m * w * w) ** 2) for m in _START_INERTIA)


@dataclass(frozen=True)
class LqrWeights:
    """Weights of J = ∫ zᵀQz + uᵀRu dt, z = (e1, e2, ė1, ė2), and where to linearise.

    state_weight: diagonal of Q [1/rad², 1/rad², s²/rad², s²/rad²]; input_weight: diagonal of
    R [1/(N·m)²]; linearization: q_lin [rad], by default the start P(0) = (5°, 115°) of the
    Sec. 5 task.  Default weights: `_lqr_defaults` (the PD's stiffness and damping).
    """

    state_weight: Vector4 = _lqr_defaults()[0]
    input_weight: Vector2 = _lqr_defaults()[1]
    linearization: Vector2 = tuple(math.radians(v) for v in START_CONFIGURATION_DEG)

    def validate(self) -> None:
        for i, v in enumerate(self.state_weight):
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(
                    f'lqr_state_weight[{i}] (Q) must be a finite number ≥ 0, got {v!r}'
                )
        _positive_pair('lqr_input_weight', 'R', self.input_weight)
        for i, v in enumerate(self.linearization):
            if not math.isfinite(v):
                raise ValueError(f'lqr_linearization_deg[{i}] (q_lin) must be finite, got {v!r}')


def linearized_model(model: CraneParameters, q_lin: Vector2):
    """(A, B) of ż = Az + B u_lqr, z = (δq, δq̇): M(q_lin) δq̈ + ∂G/∂q(q_lin) δq = u − G(q_lin).

    The Coriolis term is quadratic in q̇ and drops out at rest.  numpy arrays (construction only).
    """
    import numpy as np

    m = np.array(mass_matrix(model, q_lin[1])).reshape(2, 2)
    dg = np.array(gravity_jacobian(model, q_lin[0], q_lin[1])).reshape(2, 2)
    m_inv = np.linalg.inv(m)
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-m_inv @ dg, np.zeros((2, 2))]])
    b = np.vstack([np.zeros((2, 2)), m_inv])
    return a, b


class LqrLaw(LawBase):
    """LQR on the crane linearised at q_lin, gravity held there: u = G(q_lin) − K [e; ė].

    K = R⁻¹BᵀP with P the stabilising solution of the CARE AᵀP + PA − PBR⁻¹BᵀP + Q = 0
    for (A, B) of `linearized_model`, solved once here (scipy.linalg.solve_continuous_are).
    The regulator acts on e = q − P as if the reference stayed at q_lin: no feedforward of P̈,
    and gravity compensated with G(q_lin) wherever the boom is.

    Why it fails (Sec. 5.1, "LQR fails (nonlinearity)"): as the main boom luffs from 5° to
    75°, the true gravity torque on it falls by gL(m + m1/2 + m2)(cos 5° − cos 75°) ≈ 1.2·10⁵ N·m
    (the auxiliary boom's term depends on q1 + q2 = ρ and stays put on the reference), and the
    held G(q_lin) pushes the boom up by that much.  Meanwhile the gain, computed for M(q_lin)
    and ∂G/∂q(q_lin), meets a different plant: Mᴺ12 changes sign as q2 goes from 115° to 45°,
    and ∂G1/∂q1 grows from about zero to a large negative (toppling) stiffness.  The error
    grows through the move, is spread to the auxiliary boom by the gain's cross terms, and
    leaves the bound in the second half of the move, first on joint 2 whose bound (ϑ2∞ = 1°)
    is the tighter (EQUATIONS.md §6).  The default weights are not tuned to fail: they are
    the PD's design rule, and in the offline Sec. 5.1 run every other scale of R tried
    (×10, ×4, ×1/4, ×1/10, ×1/16, ×10⁻², ×10⁻⁴) makes matters worse: the loop goes unstable.

    τ1 = G(q_lin), τ2 = −K [e; ė], τ3 = 0, ε = ė + ξe.
    """

    def __init__(
        self,
        model: CraneParameters = NOMINAL_PARAMETERS,
        bound: PerformanceBound = PerformanceBound(),
        gains: ControllerGains = ControllerGains(),
        lqr: LqrWeights = LqrWeights(),
    ):
        super().__init__(model, bound, gains)
        lqr.validate()
        self.lqr = lqr
        import numpy as np
        from scipy.linalg import solve_continuous_are

        a, b = linearized_model(model, lqr.linearization)
        q_w, r_w = np.diag(lqr.state_weight), np.diag(lqr.input_weight)
        try:
            p = solve_continuous_are(a, b, q_w, r_w)
        except (ValueError, np.linalg.LinAlgError) as exc:
            raise ValueError(
                f'lqr_state_weight (Q) and lqr_input_weight (R) give no stabilising '
                f'LQR solution: {exc}'
            ) from None
        k = np.linalg.solve(r_w, b.T @ p)
        if not (np.all(np.isfinite(k)) and np.max(np.linalg.eigvals(a - b @ k).real) < 0.0):
            raise ValueError(
                'lqr_state_weight (Q) and lqr_input_weight (R) give no stabilising LQR '
                'gain: Q must see every unstable mode of the linearised crane '
                '(weight both position errors)'
            )
        self.state_matrix, self.input_matrix, self.care_solution = a, b, p
        self.gain = k  # numpy 2×4, for inspection; the step uses the floats below
        self._k = tuple(float(v) for v in k.ravel())
        g1, g2 = gravity_vector(model, *lqr.linearization)
        self._held_gravity = (g1, g2)

    def __call__(
        self, t: float, q: Vector2, dq: Vector2, ref: ReferenceSample, alpha: Vector3
    ) -> ControlOutput:
        tr = identity_transform(t, q, dq, ref, self.bound)
        k11, k12, k13, k14, k21, k22, k23, k24 = self._k
        (e1, e2), (de1, de2) = tr.x, tr.dx
        feedback = (
            -(k11 * e1 + k12 * e2 + k13 * de1 + k14 * de2),
            -(k21 * e1 + k22 * e2 + k23 * de1 + k24 * de2),
        )
        return fixed_gain_output(
            tr, self._held_gravity, feedback, ZERO2, servo_residual(tr, self.gains.servo_gain)
        )
