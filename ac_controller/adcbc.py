"""The ADCBC control law (paper Eqs. 10–34), no ROS import.

`diffeomorphism` maps the error (Eq. 10), `constraint_based_effort` builds u (Eqs. 21–34)
and `AdaptiveController` advances α̃ between stamps.  SI units; design notes in
docs/notes_controller.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

from ac_common.crane_model import NOMINAL_PARAMETERS, CraneParameters, bias_forces, mass_matrix
from ac_common.stamps import NANOSECONDS_PER_SECOND, stamp_seconds
from ac_common.types import ReferenceSample, Vector2, Vector3
from ac_controller.performance_bound import PerformanceBound

# |e/ϑ| is clamped to this below 1 so artanh stays finite when a disturbance pushes the
# error onto the bound (the law then reports inside_bound = False).
BOUND_RATIO_LIMIT = 1.0 - 1e-9

# The smallest α̃ the Euler step may leave (each component); the lowest α̃(t0) the
# parameters admit.  The proof needs α̃ > 0 (Eq. 34); a step with k2·dt ≥ 1 can overshoot
# through zero, and the floor keeps α̃ positive.  Valid runs stay far above it (≈ 4e-3 in
# the Sec. 5.2 runs), so it never changes them.
ALPHA_FLOOR = 1e-12


def check_decay_step(decay: float, dt: float, dt_name: str = 'dt') -> None:
    """Raise ValueError unless k2·dt < 1, the rule that keeps α̃ positive.

    The Euler step of Eq. 34 is α̃_{k+1} = (1 − k2·dt) α̃_k + dt·k1 Z̃ ‖ε‖, and k1 Z̃ ‖ε‖ ≥ 0,
    so α̃_{k+1} > 0 for every α̃_k > 0 exactly when k2·dt < 1.
    """
    if not decay * dt < 1.0:
        raise ValueError(
            f"parameter 'adaptation_decay' (k2) = {decay!r} with {dt_name} = {dt!r} s "
            f"gives k2·dt = {decay * dt:.6g}: the Euler step of α̃ (Eq. 34) needs k2·dt < 1, "
            f"or α̃ can become negative; "
            f"use adaptation_decay < {1.0 / dt:.6g}"
        )


@dataclass(frozen=True)
class ControllerGains:
    """Gains of the constraint-based law and the adaptive law (Eqs. 16–34)."""

    servo_gain: Vector2 = (5.0, 5.0)  # ξ
    kappa: float = 0.1  # κ (Sec. 5.2)
    adaptation_gain: float = 0.1  # k1 (Sec. 5.2)
    adaptation_decay: float = 1.0  # k2 (Sec. 5.2)
    phi: float = 0.01  # φ, the threshold of η (Eq. 33)
    weight_matrix: Tuple[float, float, float, float] = (1.0, 0.0, 0.0, 1.0)  # Q, row-major
    initial_adaptive_gain: Vector3 = (0.1, 0.1, 0.1)  # α̃(t0)

    def validate(self) -> None:
        def positive(name: str, value: float) -> None:
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be a positive finite number, got {value!r}')

        for i, xi in enumerate(self.servo_gain):
            positive(f'servo_gain[{i}] (ξ)', xi)
        positive('kappa (κ)', self.kappa)
        positive('adaptation_gain (k1)', self.adaptation_gain)
        positive('adaptation_decay (k2)', self.adaptation_decay)
        positive('phi (φ)', self.phi)
        for i, a in enumerate(self.initial_adaptive_gain):
            positive(f'initial_adaptive_gain[{i}] (α̃(t0))', a)
        q11, q12, q21, q22 = self.weight_matrix
        if not all(math.isfinite(v) for v in self.weight_matrix):
            raise ValueError(f'weight_matrix (Q) must be finite, got {self.weight_matrix!r}')
        # Q > 0 in the paper's sense: its symmetric part is positive definite.
        sym = 0.5 * (q12 + q21)
        if not (q11 > 0.0 and q11 * q22 - sym * sym > 0.0):
            raise ValueError(
                f'weight_matrix (Q) must be positive definite, got {self.weight_matrix!r}'
            )

    def weight_inverse(self) -> Tuple[float, float, float, float]:
        q11, q12, q21, q22 = self.weight_matrix
        det = q11 * q22 - q12 * q21
        return (q22 / det, -q12 / det, -q21 / det, q11 / det)


@dataclass(frozen=True, slots=True)
class Transformed:
    """The tracking error in servo-constraint coordinates.

    x, ẋ: transformed error and its rate; scale: d with Θ = M·diag(d) (Eq. 15);
    accel: a with X ẋ + Ψ = M a + C q̇ + G, i.e. q̈ = diag(d) ẍ + a.
    """

    x: Vector2
    dx: Vector2
    scale: Vector2
    accel: Vector2
    error: Vector2
    bound: Vector2
    inside_bound: bool


def diffeomorphism(
    t: float, q: Vector2, dq: Vector2, ref: ReferenceSample, bound: PerformanceBound
) -> Transformed:
    """Map the tracking error into the unbounded coordinates x of the DDCP.

    x = artanh(e/ϑ), ẋ = (ė − ϑ̇e/ϑ)/(ϑs), s = 1 − tanh²x.  tanh x = e/ϑ exactly, so no
    tanh is evaluated.  q̈ = ϑ s ẍ + a with a = ϑ̈T + P̈ + (2ϑ̇ẋ − 2ϑẋ²T)s.

    Parameters
    ----------
    t
        Time [s], for ϑ(t).
    q, dq
        Measured joint angles [rad] and velocities [rad/s].
    ref
        The reference P, Ṗ, P̈ at t.
    bound
        The prescribed bound ϑ(t).

    Returns
    -------
    Transformed
        e, ϑ, x, ẋ, the scale d = ϑs of Θ = M·diag(d), a, and whether |e| < ϑ.

    References
    ----------
    Eqs. 10–15 (Eq. 13 rearranged); EQUATIONS.md §3.
    """
    (v1, v2), (dv1, dv2), (ddv1, ddv2) = bound.evaluate(t)
    (p1, p2), (dp1, dp2), (ddp1, ddp2) = ref.position, ref.velocity, ref.acceleration
    e1, e2 = q[0] - p1, q[1] - p2
    r1, r2 = e1 / v1, e2 / v2
    inside = abs(r1) < 1.0 and abs(r2) < 1.0
    if not inside:
        r1 = max(-BOUND_RATIO_LIMIT, min(BOUND_RATIO_LIMIT, r1))
        r2 = max(-BOUND_RATIO_LIMIT, min(BOUND_RATIO_LIMIT, r2))
    s1, s2 = 1.0 - r1 * r1, 1.0 - r2 * r2
    d1, d2 = v1 * s1, v2 * s2
    dx1 = (dq[0] - dp1 - dv1 * r1) / d1
    dx2 = (dq[1] - dp2 - dv2 * r2) / d2
    a1 = ddv1 * r1 + ddp1 + (2.0 * dv1 * dx1 - 2.0 * v1 * dx1 * dx1 * r1) * s1
    a2 = ddv2 * r2 + ddp2 + (2.0 * dv2 * dx2 - 2.0 * v2 * dx2 * dx2 * r2) * s2
    return Transformed(
        (math.atanh(r1), math.atanh(r2)),
        (dx1, dx2),
        (d1, d2),
        (a1, a2),
        (e1, e2),
        (v1, v2),
        inside,
    )


@dataclass(frozen=True, slots=True)
class ControlOutput:
    """Everything one evaluation of the law produces (SI units)."""

    effort: Vector2  # u (Eq. 30) [N·m]
    alpha_rate: Vector3  # dα̃/dt (Eq. 34)
    transformed: Transformed
    epsilon: Vector2  # ε (Eq. 22)
    uncertainty_bound: float  # Z (Eq. 28)
    eta: float  # η (Eq. 33)
    tau1: Vector2
    tau2: Vector2
    tau3: Vector2
    fallback_active: bool = False  # the fall-back law produced this output (`safety`)
    saturated: bool = False  # effort was clipped to the limits (`safety`)

    @property
    def margin(self) -> float:
        """1 − max_i |e_i|/ϑ_i: 1 on the reference, 0 on the bound, < 0 outside."""
        tr = self.transformed
        return 1.0 - max(abs(tr.error[0]) / tr.bound[0], abs(tr.error[1]) / tr.bound[1])


def constraint_based_effort(
    tr: Transformed,
    q: Vector2,
    dq: Vector2,
    alpha: Vector3,
    model: CraneParameters,
    gains: ControllerGains,
    q_inverse: Tuple[float, float, float, float],
    robust: bool = True,
) -> ControlOutput:
    """The constraint-based effort u = τ1 + τ2 + τ3 and the adaptive rate dα̃/dt.

    Parameters
    ----------
    tr
        The error in transformed coordinates (`diffeomorphism`, or the identity map).
    q, dq
        Measured joint angles [rad] and velocities [rad/s].
    alpha
        The adaptive gain α̃ at this step.
    model
        The nominal model (superscript N).
    gains
        ξ, κ, k1, k2, φ and Q.
    q_inverse
        Q⁻¹, row-major.
    robust
        False leaves τ3 and the adaptation out (plain CBC).

    Returns
    -------
    ControlOutput
        The effort, dα̃/dt and every inner quantity (ε, Z, η, τ1, τ2, τ3).

    References
    ----------
    τ1 Eq. 21, τ2 Eq. 23, τ3 Eqs. 28–33, dα̃/dt Eq. 34, u Eq. 30; EQUATIONS.md §4–5.
    """
    m11, m12, m21, m22 = mass_matrix(model, q[1])
    d1, d2 = tr.scale
    # Θᴺ = Mᴺ diag(d)  (Eq. 15)
    t11, t12, t21, t22 = m11 * d1, m12 * d2, m21 * d1, m22 * d2
    x1, x2 = tr.x
    dx1, dx2 = tr.dx
    xi1, xi2 = gains.servo_gain
    b1, b2 = -xi1 * dx1, -xi2 * dx2  # Eq. 18

    # Mᴺ a + Cᴺ q̇ + Gᴺ = Xᴺ ẋ + Ψᴺ, with the plant model's own C q̇ + G (Appendix A).
    a1, a2 = tr.accel
    c1, c2 = bias_forces(model, q[0], q[1], dq[0], dq[1])
    h1 = m11 * a1 + m12 * a2 + c1
    h2 = m21 * a1 + m22 * a2 + c2

    tau1 = (t11 * b1 + t12 * b2 + h1, t21 * b1 + t22 * b2 + h2)  # Eq. 21
    eps1, eps2 = dx1 + xi1 * x1, dx2 + xi2 * x2  # Eq. 22
    qi11, qi12, qi21, qi22 = q_inverse
    # Θᴺ Q⁻¹, shared by τ2 and τ3
    w11 = t11 * qi11 + t12 * qi21
    w12 = t11 * qi12 + t12 * qi22
    w21 = t21 * qi11 + t22 * qi21
    w22 = t21 * qi12 + t22 * qi22
    kappa = gains.kappa
    tau2 = (-kappa * (w11 * eps1 + w12 * eps2), -kappa * (w21 * eps1 + w22 * eps2))  # Eq. 23

    if not robust:
        return ControlOutput(
            (tau1[0] + tau2[0], tau1[1] + tau2[1]),
            (0.0, 0.0, 0.0),
            tr,
            (eps1, eps2),
            0.0,
            0.0,
            tau1,
            tau2,
            (0.0, 0.0),
        )

    # Z̃ (Eq. 28); a product, not ** 2, which raises OverflowError instead of giving inf
    zt1 = math.hypot(dx1, dx2) + 1.0
    zt1 *= zt1
    zt2 = math.hypot(x1, x2) + 1.0
    zt2 *= zt2
    z = alpha[0] * zt1 + alpha[1] * zt2 + alpha[2]
    gamma1, gamma2 = eps1 * z, eps2 * z  # Eq. 32
    gamma_norm = math.hypot(gamma1, gamma2)
    eta = 1.0 / gamma_norm if gamma_norm > gains.phi else 1.0 / gains.phi  # Eq. 33
    c = eta * z
    tau3 = (-c * (w11 * gamma1 + w12 * gamma2), -c * (w21 * gamma1 + w22 * gamma2))  # Eq. 31

    eps_norm = math.hypot(eps1, eps2)
    k1, k2 = gains.adaptation_gain, gains.adaptation_decay
    alpha_rate = (
        k1 * zt1 * eps_norm - k2 * alpha[0],  # Eq. 34
        k1 * zt2 * eps_norm - k2 * alpha[1],
        k1 * eps_norm - k2 * alpha[2],
    )
    effort = (tau1[0] + tau2[0] + tau3[0], tau1[1] + tau2[1] + tau3[1])  # Eq. 30
    return ControlOutput(effort, alpha_rate, tr, (eps1, eps2), z, eta, tau1, tau2, tau3)


class LawBase:
    """What every control law carries, whatever its type (ADCBC or a baseline).

    model: the nominal model (superscript N); bound: the performance bound ϑ(t) (Eq. 8),
    for the margin and the diagnostics even where the law does not use it; gains: the
    constraint-based gains, whose `initial_adaptive_gain` `AdaptiveController` reads
    (laws without adaptation return dα̃/dt = 0, so α̃ just stays there).
    """

    def __init__(
        self,
        model: CraneParameters = NOMINAL_PARAMETERS,
        bound: PerformanceBound = PerformanceBound(),
        gains: ControllerGains = ControllerGains(),
    ):
        model.validate()
        bound.validate()
        gains.validate()
        self.model = model
        self.bound = bound
        self.gains = gains

    # Whether the law advances α̃ (Eq. 34); only then does k2·dt < 1 matter.
    adaptive = False

    def retune(self, gains: ControllerGains) -> None:
        """Use `gains` from the next evaluation on (the `ControlLaw` protocol).

        Parameters
        ----------
        gains
            The new constraint-based gains; ValueError naming the gain if one is invalid.
        """
        gains.validate()
        self.gains = gains


class ConstraintBasedLaw(LawBase):
    """u = τ1 + τ2 (+ τ3) (Eqs. 21–34) in the coordinates `transform` maps the error to.

    Subclasses choose `transform` (a function (t, q, q̇, P, bound) → Transformed) and
    whether τ3 and the adaptive law are on (`robust`); nothing else differs.
    """

    transform = staticmethod(diffeomorphism)
    robust = True

    def __init__(
        self,
        model: CraneParameters = NOMINAL_PARAMETERS,
        bound: PerformanceBound = PerformanceBound(),
        gains: ControllerGains = ControllerGains(),
    ):
        super().__init__(model, bound, gains)
        self._q_inverse = gains.weight_inverse()

    def retune(self, gains: ControllerGains) -> None:
        super().retune(gains)
        self._q_inverse = gains.weight_inverse()  # Q⁻¹ of Eqs. 23, 31

    @property
    def adaptive(self) -> bool:
        return self.robust

    def __call__(
        self, t: float, q: Vector2, dq: Vector2, ref: ReferenceSample, alpha: Vector3
    ) -> ControlOutput:
        tr = self.transform(t, q, dq, ref, self.bound)
        return constraint_based_effort(
            tr, q, dq, alpha, self.model, self.gains, self._q_inverse, robust=self.robust
        )


class AdcbcLaw(ConstraintBasedLaw):
    """u = τ1 + τ2 + τ3 on the diffeomorphism-transformed error (Eqs. 10–34)."""


class AdaptiveController:
    """A control law plus its adaptive state α̃, advanced by forward Euler between stamps.

    α̃_{k+1} = α̃_k + (t_{k+1} − t_k)·dα̃/dt|_k (the fixed discretisation of Eq. 34).  The
    offline loop and the `ac_controller` node both drive this class, so they agree.

    The step is the actual gap between the stamps answered, so the rule k2·dt < 1
    (`check_decay_step`) is checked against it at every step; each component of α̃ is
    held at ALPHA_FLOOR or above.  What happened is counted: `decay_rule_steps` (steps
    whose gap broke the rule), `floor_steps` (steps where α̃ was held at the floor), and
    `take_alpha_report()` describes it since its last call.
    """

    def __init__(self, law):
        self.law = law
        self.alpha: Vector3 = tuple(law.gains.initial_adaptive_gain)
        self._last_stamp_ns = None
        self._last_rate: Vector3 = (0.0, 0.0, 0.0)
        self._last_decay = 0.0  # k2 of the law that gave _last_rate; 0 when it does not adapt
        self.last_gap: Optional[float] = None  # seconds between the last two stamps answered
        self.decay_rule_steps = 0
        self.floor_steps = 0
        self._reported = (0, 0)  # (decay_rule_steps, floor_steps) at the last report
        self._decay_rule_event = ''

    @property
    def last_stamp_ns(self):
        return self._last_stamp_ns

    def check_law(self, law) -> None:
        """ValueError if `law` breaks k2·dt < 1 for the last gap seen (for a retune)."""
        if getattr(law, 'adaptive', False):
            self.check_gains(law.gains)

    def check_gains(self, gains: ControllerGains) -> None:
        """ValueError if the law with `gains` would break k2·dt < 1 for the last gap seen."""
        if getattr(self.law, 'adaptive', False) and self.last_gap is not None:
            check_decay_step(
                gains.adaptation_decay, self.last_gap, 'the step between answered stamps'
            )

    def retune(self, gains: ControllerGains) -> None:
        """Swap the law's gains; α̃, the stamps and the fall-back state carry on.

        Parameters
        ----------
        gains
            The new gains; ValueError (naming the gain) if invalid or if k2·dt ≥ 1 for
            the last gap between answered stamps (Eq. 34).
        """
        gains.validate()
        self.check_gains(gains)
        self.law.retune(gains)

    def update(
        self, stamp_ns: int, q: Vector2, dq: Vector2, ref: ReferenceSample
    ) -> ControlOutput:
        """The law at stamp_ns; stamps must increase (ValueError otherwise)."""
        if self._last_stamp_ns is not None:
            if stamp_ns <= self._last_stamp_ns:
                raise ValueError(
                    f'stamp {stamp_ns} ns is not after the last one ({self._last_stamp_ns} ns)'
                )
            self._advance((stamp_ns - self._last_stamp_ns) / NANOSECONDS_PER_SECOND)
        law = self.law
        out = law(stamp_seconds(stamp_ns), q, dq, ref, self.alpha)
        self._last_stamp_ns = stamp_ns
        self._last_rate = out.alpha_rate
        self._last_decay = law.gains.adaptation_decay if getattr(law, 'adaptive', False) else 0.0
        return out

    def _advance(self, dt: float) -> None:
        """The Euler step of α̃ over the gap dt, held at the floor."""
        self.last_gap = dt
        if self._last_decay * dt >= 1.0:
            self.decay_rule_steps += 1
            self._decay_rule_event = (
                f'adaptation_decay k2 = {self._last_decay!r} over a step of {dt!r} s: '
                f'k2·dt = {self._last_decay * dt:.6g} ≥ 1'
            )
        a, r = self.alpha, self._last_rate
        a0, a1, a2 = a[0] + dt * r[0], a[1] + dt * r[1], a[2] + dt * r[2]
        if a0 < ALPHA_FLOOR or a1 < ALPHA_FLOOR or a2 < ALPHA_FLOOR:
            self.floor_steps += 1
            a0, a1, a2 = max(a0, ALPHA_FLOOR), max(a1, ALPHA_FLOOR), max(a2, ALPHA_FLOOR)
        self.alpha = (a0, a1, a2)

    def take_alpha_report(self) -> Optional[str]:
        """What kept α̃ positive since the last call, or None if nothing had to."""
        rule = self.decay_rule_steps - self._reported[0]
        floor = self.floor_steps - self._reported[1]
        self._reported = (self.decay_rule_steps, self.floor_steps)
        if not (rule or floor):
            return None
        parts = []
        if rule:
            parts.append(f'{rule} steps broke k2·dt < 1 ({self._decay_rule_event})')
        if floor:
            parts.append(f'α̃ held at its floor {ALPHA_FLOOR:g} on {floor} steps')
        return (
            'α̃ (Eq. 34): ' + '; '.join(parts) + " since the last report; lower 'adaptation_decay'"
        )
