"""Assumption 1's W (Eqs. 24–27)."""

import numpy as np
import pytest

from ac_common.crane_model import NOMINAL_PARAMETERS, CraneParameters, mass_matrix
from ac_controller.assumption import assumption_w


def masses(params, q2s):
    return np.array([np.reshape(mass_matrix(params, q2), (2, 2)) for q2 in q2s])


def test_no_uncertainty_gives_zero():
    """Remark 5: Θ = Θᴺ ⇒ D̂ = 0 ⇒ W = 0."""
    q2s = np.linspace(0.5, 2.5, 7)
    m = masses(NOMINAL_PARAMETERS, q2s)
    assert np.allclose(assumption_w(m, m, np.full((7, 2), 0.3)), 0.0, atol=1e-15)


def test_scalar_mass_error_gives_known_w():
    """M = c·Mᴺ ⇒ Ŵ = (1/c − 1) I for any d and Q, so W = 1/c − 1."""
    q2s = np.linspace(0.5, 2.5, 5)
    m_nominal = masses(NOMINAL_PARAMETERS, q2s)
    rng = np.random.default_rng(3)
    q = np.array([[2.0, 0.3], [0.1, 1.5]])
    for c in (0.5, 1.02, 3.0):
        w = assumption_w(c * m_nominal, m_nominal, rng.uniform(0.01, 1.0, (5, 2)), q)
        assert np.allclose(w, 1.0 / c - 1.0)


def test_against_direct_formula():
    """Eqs. 24–26 written out for one state, E and D = (Θᴺ)⁻¹ included."""
    true = CraneParameters(
        container_mass=204.0,
        main_boom_mass=1020.0,
        aux_boom_mass=404.0,
        main_boom_length=15.3,
        aux_boom_length=4.03,
    )
    q2, d = 1.9, np.array([0.12, 0.05])
    m = np.reshape(mass_matrix(true, q2), (2, 2))
    mn = np.reshape(mass_matrix(NOMINAL_PARAMETERS, q2), (2, 2))
    theta, theta_n = m @ np.diag(d), mn @ np.diag(d)
    e = theta_n @ np.linalg.inv(theta) - np.eye(2)
    d_hat = np.linalg.inv(theta_n) @ e
    assert np.allclose(d_hat, np.linalg.inv(theta) - np.linalg.inv(theta_n))
    w_hat = d_hat @ theta_n
    expected = 0.5 * min(np.linalg.eigvalsh(w_hat + w_hat.T))
    got = assumption_w(m[None], mn[None], d[None])[0]
    assert got == pytest.approx(expected, rel=1e-12)
    assert got > -1.0  # Assumption 1 holds for a few percent of error
