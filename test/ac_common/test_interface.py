"""Tests of joint-name matching (STYLE.md: JointState by name, never by order)."""

from __future__ import annotations

import pytest

from ac_common.interface import JOINT_NAMES, JointNameError, joint_indices, pick

MAIN, AUX = JOINT_NAMES


def test_joint_names():
    assert JOINT_NAMES == ('main_boom_joint', 'aux_boom_joint')


@pytest.mark.parametrize(
    'names,expected', [([MAIN, AUX], [0, 1]), ([AUX, MAIN], [1, 0]), ((AUX, MAIN), [1, 0])]
)
def test_joint_indices_by_name(names, expected):
    assert joint_indices(names) == expected


def test_reordered_message_picks_the_right_values():
    names = [AUX, MAIN]
    positions = [2.0, 0.5]  # aux = 2.0, main = 0.5
    assert pick(positions, joint_indices(names), 'position') == (0.5, 2.0)


def test_custom_expected_names():
    assert joint_indices(['c', 'a', 'b'], expected=('a', 'b', 'c')) == [1, 2, 0]


@pytest.mark.parametrize(
    'names,needle',
    [
        ([MAIN], AUX),  # missing
        ([], MAIN),  # both missing
        ([MAIN, AUX, 'slew_joint'], 'slew_joint'),  # unknown
        ([MAIN, 'aux_boom'], 'aux_boom'),  # misspelt: unknown and missing
        ([MAIN, AUX, MAIN], MAIN),  # duplicate
        ([MAIN, MAIN], MAIN),  # duplicate hides a missing joint
    ],
)
def test_joint_indices_rejects(names, needle):
    with pytest.raises(JointNameError) as info:
        joint_indices(names)
    assert needle in str(info.value)
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize('values', [[1.0], [], [1.0, 2.0, 3.0]])
def test_pick_rejects_wrong_length(values):
    with pytest.raises(ValueError, match='velocity'):
        pick(values, [0, 1], 'velocity')


def test_pick_returns_floats():
    got = pick([1, 2], [1, 0], 'effort')
    assert got == (2.0, 1.0) and all(type(v) is float for v in got)
