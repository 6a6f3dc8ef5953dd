"""Tests of the parameter specs shared by nodes and offline tools.

STYLE.md: validated once, the error names the parameter.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Tuple

import pytest

from ac_common.parameter_spec import (
    ParameterSpec,
    ParameterValueError,
    ParamsFileError,
    check_value,
    field_mismatches,
    is_ros_parameter,
    node_parameters,
    resolve,
    spec_table,
    typed,
    unknown_names_message,
)

FLOAT = ParameterSpec('kappa', 0.1, 'a gain', 0.0, 10.0)
INT = ParameterSpec('queue_depth', 10, 'an integer', 1, 100)
TUPLE = ParameterSpec('servo_gain', (5.0, 5.0), 'a pair', 1e-9, 1e6)
STRING = ParameterSpec('profile', 'nominal', 'a choice', choices=('nominal', 'paper_sec52'))
FREE_STRING = ParameterSpec('label', 'run', 'any text')
BOOL = ParameterSpec('enabled', True, 'a switch')
SPECS = [FLOAT, INT, TUPLE, STRING, FREE_STRING, BOOL]


@pytest.mark.parametrize(
    'spec,value',
    [
        (FLOAT, math.nan),
        (FLOAT, math.inf),
        (FLOAT, -math.inf),
        (FLOAT, -0.1),
        (FLOAT, 10.5),
        (FLOAT, '0.1'),
        (FLOAT, True),
        (FLOAT, None),
        (FLOAT, [0.1]),
        (INT, 1.5),
        (INT, 10.0),
        (INT, True),
        (INT, 0),
        (INT, 101),
        (INT, '10'),
        (TUPLE, (5.0,)),
        (TUPLE, (5.0, 5.0, 5.0)),
        (TUPLE, []),
        (TUPLE, 5.0),
        (TUPLE, '55'),
        (TUPLE, (5.0, math.nan)),
        (TUPLE, (math.inf, 5.0)),
        (TUPLE, (5.0, 0.0)),
        (TUPLE, (5.0, 'x')),
        (TUPLE, (5.0, False)),
        (STRING, 'sec53'),
        (STRING, 1),
        (STRING, None),
        (FREE_STRING, 3.0),
        (BOOL, 1),
        (BOOL, 'true'),
        (BOOL, 0.0),
    ],
)
def test_check_value_rejects_and_names_the_parameter(spec, value):
    with pytest.raises(ParameterValueError) as info:
        check_value(spec, value)
    assert repr(spec.name) in str(info.value)
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    'spec,value,expected',
    [
        (FLOAT, 3, 3.0),
        (FLOAT, 0.0, 0.0),
        (FLOAT, 10.0, 10.0),
        (INT, 1, 1),
        (INT, 100, 100),
        (TUPLE, [1.0, 2], (1.0, 2.0)),
        (TUPLE, (1e6, 1e-9), (1e6, 1e-9)),
        (STRING, 'paper_sec52', 'paper_sec52'),
        (FREE_STRING, 'anything', 'anything'),
        (BOOL, False, False),
    ],
)
def test_check_value_accepts_and_normalises(spec, value, expected):
    got = check_value(spec, value)
    assert got == expected and type(got) is type(expected)


def test_tuple_error_says_which_element():
    with pytest.raises(ParameterValueError, match=r"'servo_gain'\[1\]"):
        check_value(TUPLE, (5.0, math.nan))


def test_resolve_defaults_and_overrides():
    values = resolve(SPECS, {'kappa': 2, 'servo_gain': [1.0, 3.0]})
    assert values == {
        'kappa': 2.0,
        'queue_depth': 10,
        'servo_gain': (1.0, 3.0),
        'profile': 'nominal',
        'label': 'run',
        'enabled': True,
    }
    assert resolve(SPECS, {}) == {s.name: s.default for s in SPECS}


def test_resolve_rejects_unknown_names():
    with pytest.raises(ParameterValueError) as info:
        resolve(SPECS, {'kapa': 0.2, 'kappa': 0.2})
    assert 'kapa' in str(info.value)


def test_unknown_names_come_with_the_closest_known_one():
    with pytest.raises(ParameterValueError) as info:
        resolve(SPECS, {'kapa': 0.2})
    assert str(info.value) == "unknown parameter 'kapa' (did you mean 'kappa'?)"
    # With no close match the known names are listed, so the user can pick.
    message = unknown_names_message(['zzz', 'servo_gian'], [s.name for s in SPECS])
    assert message.startswith(
        "unknown parameters 'zzz', 'servo_gian' (did you mean 'servo_gain'?); known: "
    )
    assert all(s.name in message.split('known: ')[1] for s in SPECS)


def test_ros_parameters_are_not_a_nodes_own():
    assert is_ros_parameter('use_sim_time') and is_ros_parameter('start_type_description_service')
    assert is_ros_parameter('qos_overrides./ac/controller_state.publisher.depth')
    assert not is_ros_parameter('kappa') and not is_ros_parameter('qos_overrides')


@pytest.mark.parametrize(
    'data, says',
    [
        ({'ac_sim': 5}, "'ac_sim'"),
        ({'/**': ['x']}, "'/**'"),
        ({'ac_sim': {'ros__parameters': [1, 2]}}, 'ros__parameters'),
    ],
)
def test_node_parameters_names_a_misshapen_section(data, says):
    with pytest.raises(ParamsFileError, match=says.replace('*', r'\*')):
        node_parameters(data, 'ac_sim')


def test_resolve_checks_overrides():
    with pytest.raises(ParameterValueError, match='kappa'):
        resolve(SPECS, {'kappa': math.nan})


PARAMS_YAML = """
/**:
  ros__parameters:
    use_sim_time: true
    label: shared
ac_controller:
  ros__parameters:
    kappa: 0.5
    servo_gain: [2.0, 3.0]
/ac_sim:
  ros__parameters:
    dt: 0.002
ac_trajectory:
  ros__parameters: {}
"""


@pytest.fixture
def params_data():
    yaml = pytest.importorskip('yaml')
    return yaml.safe_load(PARAMS_YAML)


def test_node_parameters_reads_wildcard_and_node_sections(params_data):
    """A ROS 2 params YAML: '/**' applies to every node, 'name' and '/name' to that node."""
    assert node_parameters(params_data, 'ac_controller') == {
        'use_sim_time': True,
        'label': 'shared',
        'kappa': 0.5,
        'servo_gain': [2.0, 3.0],
    }
    assert node_parameters(params_data, 'ac_sim') == {
        'use_sim_time': True,
        'label': 'shared',
        'dt': 0.002,
    }
    assert node_parameters(params_data, 'ac_trajectory') == {
        'use_sim_time': True,
        'label': 'shared',
    }
    assert node_parameters(params_data, 'other') == {'use_sim_time': True, 'label': 'shared'}
    assert node_parameters({}, 'ac_sim') == {}


def test_node_parameters_then_resolve(params_data):
    section = node_parameters(params_data, 'ac_controller')
    section.pop('use_sim_time')
    values = resolve(SPECS, section)
    assert (
        values['kappa'] == 0.5
        and values['servo_gain'] == (2.0, 3.0)
        and values['label'] == 'shared'
    )


def test_spec_table_lists_every_parameter():
    table = spec_table(SPECS).splitlines()
    assert len(table) == 2 + len(SPECS)
    for spec, row in zip(SPECS, table[2:]):
        assert f'`{spec.name}`' in row and spec.description in row
    assert 'nominal, paper_sec52' in table[2 + SPECS.index(STRING)]


@dataclasses.dataclass(frozen=True)
class _Good:
    gain: float
    steps: int
    limits: Tuple[float, float]
    mode: str


@dataclasses.dataclass(frozen=True)
class _Bad:
    gain: int
    limits: Tuple[float, float, float]
    mode: str
    extra: bool


def test_typed_builds_the_frozen_struct_and_field_mismatches_finds_every_difference():
    specs = [
        ParameterSpec('gain', 1.0, 'a gain'),
        ParameterSpec('steps', 3, 'a count'),
        ParameterSpec('limits', (1.0, 2.0), 'two limits'),
        ParameterSpec('mode', 'a', 'a mode'),
    ]
    assert field_mismatches(_Good, specs) == []
    problems = field_mismatches(_Bad, specs)
    assert len(problems) == 4
    assert any("'steps' is a spec but not a field" in p for p in problems)
    assert any("'extra' is a field but not a spec" in p for p in problems)
    assert any(p.startswith("'gain' is typed") for p in problems)
    assert any(p.startswith("'limits' is typed") for p in problems)
    built = typed(_Good, resolve(specs, {'gain': 2}))
    assert built == _Good(gain=2.0, steps=3, limits=(1.0, 2.0), mode='a')
    assert isinstance(built.gain, float)
    with pytest.raises(dataclasses.FrozenInstanceError):
        built.gain = 3.0  # type: ignore[misc]
