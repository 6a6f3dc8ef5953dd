"""Tests of the parameter builders of ac_controller, ac_sim and ac_trajectory.

The same specs feed the nodes and the offline tools, so the builders must turn the
defaults (and config/sec52.yaml) into exactly the paper's Sec. 5 objects, and reject bad
combinations with a message naming the parameter (STYLE.md).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from ac_common.crane_model import CraneParameters, CraneState, paper_sec52_profile
from ac_common.crane_specs import crane_parameters
from ac_common.parameter_spec import ParameterValueError, check_value, node_parameters, resolve
from ac_controller.adcbc import AdcbcLaw
from ac_controller.parameters import (
    CONTROLLER_SPECS,
    RUNTIME_TUNABLE,
    build_bound,
    build_gains,
    build_law,
)
from ac_loop.closed_loop import paper_initial_state
from ac_sim.parameters import SIM_SPECS, build_plant
from ac_trajectory.cycloid import CycloidTrajectory
from ac_trajectory.parameters import TRAJECTORY_SPECS, build_trajectory

SEC52_YAML = Path(__file__).resolve().parents[2] / 'config' / 'sec52.yaml'
ALL_SPECS = {'controller': CONTROLLER_SPECS, 'sim': SIM_SPECS, 'trajectory': TRAJECTORY_SPECS}


def defaults(specs):
    return resolve(specs, {})


@pytest.mark.parametrize('group', sorted(ALL_SPECS))
def test_defaults_pass_their_own_checks(group):
    """Every default is admissible for its own spec; names are unique; each has a description."""
    specs = ALL_SPECS[group]
    names = [s.name for s in specs]
    assert len(names) == len(set(names))
    for s in specs:
        assert check_value(s, s.default) == s.default
        assert s.description


def test_runtime_tunable_are_the_only_writable_ones():
    """Gains retunable at runtime are not read_only; everything else is fixed at start-up."""
    writable = {s.name for s in CONTROLLER_SPECS if not s.read_only}
    assert writable == set(RUNTIME_TUNABLE)


def test_build_law_from_defaults_equals_law_defaults():
    """Degrees in the params become the radians AdcbcLaw uses by default (Sec. 5, Sec. 5.2)."""
    law = build_law(defaults(CONTROLLER_SPECS))
    reference = AdcbcLaw()
    assert law.model == reference.model
    assert law.gains == reference.gains
    for field in ('initial', 'final', 'decay_rate'):
        assert getattr(law.bound, field) == pytest.approx(
            getattr(reference.bound, field), rel=1e-15
        )


def load_yaml():
    yaml = pytest.importorskip('yaml')
    with open(SEC52_YAML, encoding='utf-8') as f:
        return yaml.safe_load(f)


def test_sec52_yaml_builds_the_default_objects():
    """config/sec52.yaml says its values are the defaults: it must build the same objects."""
    data = load_yaml()
    law = build_law(resolve(CONTROLLER_SPECS, node_parameters(data, 'ac_controller')))
    assert law.gains == AdcbcLaw().gains and law.model == AdcbcLaw().model
    assert build_trajectory(
        resolve(TRAJECTORY_SPECS, node_parameters(data, 'ac_trajectory'))
    ) == build_trajectory(defaults(TRAJECTORY_SPECS))
    plant = build_plant(resolve(SIM_SPECS, node_parameters(data, 'ac_sim')))
    assert plant.state == paper_initial_state() and plant.dt_ns == 1_000_000


@pytest.mark.parametrize('initial,final', [((1.0, 8.0), (2.0, 1.0)), ((10.0, 0.5), (2.0, 1.0))])
def test_build_bound_rejects_growing_bound(initial, final):
    """ϑ0 ≥ ϑ∞ (Eq. 8): the bound shrinks; the message names the parameter."""
    values = dict(defaults(CONTROLLER_SPECS), bound_initial_deg=initial, bound_final_deg=final)
    with pytest.raises(ParameterValueError, match='bound_initial_deg'):
        build_bound(values)


def test_build_bound_converts_degrees():
    values = dict(
        defaults(CONTROLLER_SPECS),
        bound_initial_deg=(30.0, 20.0),
        bound_final_deg=(3.0, 1.5),
        bound_decay_rate=(0.5, 0.25),
    )
    b = build_bound(values)
    assert b.initial == pytest.approx((math.pi / 6, math.pi / 9), rel=1e-15)
    assert b.final == pytest.approx((math.pi / 60, math.pi / 120), rel=1e-15)
    assert b.decay_rate == (0.5, 0.25)
    b.validate()


@pytest.mark.parametrize(
    'name,value',
    [
        ('weight_matrix', (1.0, 0.0, 0.0, -1.0)),
        ('weight_matrix', (1.0, 3.0, 3.0, 1.0)),
        ('weight_matrix', (0.0, 0.0, 0.0, 0.0)),
        ('servo_gain', (0.0, 5.0)),
        ('servo_gain', (5.0, -2.0)),
        ('kappa', 0.0),
        ('kappa', -0.1),
        ('adaptation_gain', 0.0),
        ('adaptation_decay', -1.0),
        ('phi', 0.0),
        ('initial_adaptive_gain', (0.1, -0.1, 0.1)),
    ],
)
def test_build_gains_rejects(name, value):
    """Q ≻ 0, ξ > 0, κ > 0, k1, k2 > 0, φ > 0, α̃(t0) > 0 (Eqs. 16–34)."""
    values = dict(defaults(CONTROLLER_SPECS), **{name: value})
    with pytest.raises(ParameterValueError, match=name):
        build_gains(values)


@pytest.mark.parametrize(
    'name,value',
    [
        ('weight_matrix', (1.0, 0.0, 0.0, 1.0, 0.0)),
        ('servo_gain', (5.0,)),
        ('kappa', math.nan),
        ('phi', -1.0),
        ('controller_type', 'pid'),
    ],
)
def test_resolve_rejects_bad_controller_values(name, value):
    with pytest.raises(ParameterValueError, match=name):
        resolve(CONTROLLER_SPECS, {name: value})


def test_build_gains_accepts_non_default():
    values = dict(
        defaults(CONTROLLER_SPECS), servo_gain=[3.0, 4.0], weight_matrix=[2.0, 0.5, 0.5, 1.0]
    )
    g = build_gains(resolve(CONTROLLER_SPECS, values))
    assert g.servo_gain == (3.0, 4.0) and g.weight_matrix == (2.0, 0.5, 0.5, 1.0)


def test_controller_model_parameters():
    values = dict(defaults(CONTROLLER_SPECS), container_mass=250.0, aux_boom_length=4.5)
    law = build_law(values)
    assert law.model == CraneParameters(container_mass=250.0, aux_boom_length=4.5)


# --- ac_sim -----------------------------------------------------------------------------


def test_build_plant_sec52_initial_state_in_radians():
    """Sec. 5.2: q(0) = (10°, 118°), q̇(0) = (0.01, 0.01) °/s become rad, rad/s; dt = 1 ms."""
    plant = build_plant(defaults(SIM_SPECS))
    s = plant.state
    assert s.q1 == pytest.approx(math.pi / 18, rel=1e-15)
    assert s.q2 == pytest.approx(118 * math.pi / 180, rel=1e-15)
    assert s.dq1 == pytest.approx(math.pi / 18000, rel=1e-15)
    assert s.dq2 == pytest.approx(math.pi / 18000, rel=1e-15)
    assert plant.dt_ns == 1_000_000 and plant.stamp_ns == 0
    expected = paper_sec52_profile()
    for t in (0.0, 1.0, 33.3):
        assert plant.profile(t) == expected(t)


def test_build_plant_other_values():
    values = dict(
        defaults(SIM_SPECS),
        dt=0.0025,
        initial_position_deg=(-90.0, 180.0),
        initial_velocity_deg_per_s=(180.0, 0.0),
        uncertainty_profile='nominal',
        main_boom_mass=800.0,
    )
    plant = build_plant(values)
    assert plant.dt_ns == 2_500_000
    assert plant.state == CraneState(-math.pi / 2, math.pi, math.pi, 0.0)
    assert plant.profile(5.0) == CraneParameters(main_boom_mass=800.0)
    assert crane_parameters(values) == CraneParameters(main_boom_mass=800.0)


def test_build_plant_rejects_sub_nanosecond_step():
    with pytest.raises(ParameterValueError, match='dt'):
        build_plant(dict(defaults(SIM_SPECS), dt=1e-10))


@pytest.mark.parametrize(
    'name,value',
    [
        ('uncertainty_profile', 'sec53'),
        ('dt', 0.0),
        ('dt', 2.0),
        ('initial_position_deg', (10.0,)),
        ('gravity', -9.81),
        ('duration', math.inf),
    ],
)
def test_resolve_rejects_bad_sim_values(name, value):
    with pytest.raises(ParameterValueError, match=name):
        resolve(SIM_SPECS, {name: value})


# --- ac_trajectory ----------------------------------------------------------------------


def test_build_trajectory_defaults_are_sec5():
    """Sec. 5: 5° → 75° in 60 s, ρ = 120°."""
    tr = build_trajectory(defaults(TRAJECTORY_SPECS))
    assert tr.start == pytest.approx(math.radians(5.0), rel=1e-15)
    assert tr.target == pytest.approx(math.radians(75.0), rel=1e-15)
    assert tr.duration == 60.0
    assert tr.rho == pytest.approx(math.radians(120.0), rel=1e-15)
    assert tr == CycloidTrajectory()
