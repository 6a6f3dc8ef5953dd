"""A command may name the state it answers: `parse_answered_state`.

The state is given as position and velocity by joint name.
"""

from __future__ import annotations

import pytest

from ac_common.interface import JOINT_NAMES
from ac_sim.plant_guard import REJECT_LENGTH, CommandError, parse_answered_state

MAIN, AUX = JOINT_NAMES


def test_a_command_without_a_state_names_none():
    assert parse_answered_state([MAIN, AUX], [], []) is None


def test_the_answered_state_is_read_by_joint_name():
    assert parse_answered_state([AUX, MAIN], [2.0, 0.5], [-1.0, 0.25]) == (0.5, 2.0, 0.25, -1.0)


@pytest.mark.parametrize(
    'position, velocity', [([0.5, 2.0], []), ([0.5], [0.1, 0.2]), ([], [0.1, 0.2])]
)
def test_an_incomplete_answered_state_is_refused(position, velocity):
    with pytest.raises(CommandError) as info:
        parse_answered_state([MAIN, AUX], position, velocity)
    assert info.value.category == REJECT_LENGTH and 'answered state' in str(info.value)
