"""The sinusoidal uncertainty profile: the paper's Sec. 5.2 one is a case of it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ac_common.crane_model import (
    NOMINAL_PARAMETERS,
    UNCERTAINTY_PROFILES,
    make_profile,
    profile_coefficients,
)
from ac_common.parameter_spec import resolve
from ac_controller.adcbc import AdcbcLaw
from ac_loop.closed_loop import Scenario, run_closed_loop
from ac_sim.parameters import SIM_SPECS, build_profile

SEC52 = dict(
    amplitude=(0.02, 0.02, 0.01),
    frequency=(1.0, 1.0, 1.0),
    phase=(0.0, math.pi / 4, math.pi / 3),
    boom_mass_scale=(1.02, 1.01),
)


def test_sinusoidal_is_a_known_profile():
    assert 'sinusoidal' in UNCERTAINTY_PROFILES


@pytest.mark.parametrize('t', [0.0, 0.37, 1.0, 12.5, 59.999])
def test_sinusoidal_formulas(t):
    """The formulas: m = mᴺ(1 + a_m sin(ω_m t + φ_m)), L, l alike; m_i = s_i·m_iᴺ."""
    n = NOMINAL_PARAMETERS
    c = profile_coefficients((0.1, -0.05, 0.2), (2.0, 0.5, 3.0), (0.3, -1.0, 2.0), (0.9, 1.3))
    p = make_profile('sinusoidal', n, c)(t)
    assert p.container_mass == pytest.approx(200.0 * (1 + 0.1 * math.sin(2 * t + 0.3)), rel=1e-14)
    assert p.main_boom_length == pytest.approx(
        15.0 * (1 - 0.05 * math.sin(0.5 * t - 1)), rel=1e-14
    )
    assert p.aux_boom_length == pytest.approx(4.0 * (1 + 0.2 * math.sin(3 * t + 2)), rel=1e-14)
    assert p.main_boom_mass == pytest.approx(900.0, rel=1e-14)
    assert p.aux_boom_mass == pytest.approx(520.0, rel=1e-14)
    assert p.gravity == n.gravity


@pytest.mark.parametrize('t', [0.0, 0.5, math.pi / 4, 1.0, 10.0, 37.2, 60.0])
def test_sinusoidal_with_sec52_values_is_paper_sec52(t):
    c = profile_coefficients(**SEC52)
    assert make_profile('sinusoidal', coefficients=c)(t) == make_profile('paper_sec52')(t)


def test_sinusoidal_with_sec52_values_gives_the_sec52_run_bit_for_bit():
    """The whole 60 s ADCBC run: every state, command and α̃ identical."""
    c = profile_coefficients(**SEC52)
    paper = run_closed_loop(Scenario(uncertainty_profile='paper_sec52'), AdcbcLaw())
    sine = run_closed_loop(Scenario(uncertainty_profile='sinusoidal', coefficients=c), AdcbcLaw())
    for name in ('position', 'velocity', 'effort', 'alpha'):
        assert np.array_equal(getattr(paper, name), getattr(sine, name)), name


def test_the_sim_parameters_build_the_sinusoidal_profile():
    """build_profile reads uncertainty_amplitude/frequency/phase and boom_mass_scale."""
    values = resolve(
        SIM_SPECS,
        {
            'uncertainty_profile': 'sinusoidal',
            'uncertainty_amplitude': [0.05, 0.0, 0.0],
            'uncertainty_frequency': [2.0, 1.0, 1.0],
            'uncertainty_phase': [0.5, 0.0, 0.0],
            'boom_mass_scale': [1.0, 2.0],
        },
    )
    p = build_profile(values)(3.0)
    assert p.container_mass == pytest.approx(200.0 * (1 + 0.05 * math.sin(6.5)), rel=1e-14)
    assert p.main_boom_length == 15.0 and p.aux_boom_length == 4.0
    assert p.aux_boom_mass == 800.0 and p.main_boom_mass == 1000.0


def test_the_sim_defaults_of_the_sinusoid_are_sec52():
    values = resolve(SIM_SPECS, {'uncertainty_profile': 'sinusoidal'})
    assert all(build_profile(values)(t) == make_profile('paper_sec52')(t) for t in (0.0, 2.0, 9.9))
