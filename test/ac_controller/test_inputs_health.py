"""The controller's ROS-free input book and health summary."""

from __future__ import annotations

from types import SimpleNamespace as NS

import pytest

from ac_common.parameter_spec import resolve
from ac_controller.adcbc import AdaptiveController
from ac_controller.health import ERROR, OK, WARN, ControllerHealth, step_level
from ac_controller.inputs import InputBook, InputError, parse_reference, parse_state
from ac_controller.parameters import CONTROLLER_SPECS, build_law
from ac_trajectory.cycloid import CycloidTrajectory

REF = CycloidTrajectory().sample(0.0)
Q, DQ = (0.1, 2.0), (0.0, 0.0)


def stamp(ns):
    return NS(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def test_parse_state_orders_by_joint_name_and_refuses_nan():
    msg = NS(
        header=NS(stamp=stamp(5)),
        name=['aux_boom_joint', 'main_boom_joint'],
        position=[2.0, 1.0],
        velocity=[0.2, 0.1],
    )
    assert parse_state(msg) == (5, (1.0, 2.0), (0.1, 0.2))
    msg.position = [float('nan'), 1.0]
    with pytest.raises(InputError, match='position is not finite'):
        parse_state(msg)


def test_parse_reference_needs_exactly_one_point():
    with pytest.raises(InputError, match='exactly one point'):
        parse_reference(NS(header=NS(stamp=stamp(0)), joint_names=[], points=[]))


def test_the_same_state_again_is_taken_while_held_and_ignored_once_answered():
    book = InputBook()
    assert book.state_conflict(0, Q, DQ) == (True, None)
    book.hold_state(0, (Q, DQ))
    assert book.state_conflict(0, Q, DQ) == (True, None)
    book.hold_reference(0, REF)
    assert book.complete(0) and book.take(0) == (Q, DQ, REF)
    book.answered = (0, Q, DQ)
    assert book.state_conflict(0, Q, DQ) == (False, None)


def test_a_different_state_for_a_held_stamp_is_a_conflict_and_drops_the_held_one():
    book = InputBook()
    book.hold_state(7, (Q, DQ))
    take, why = book.state_conflict(7, (0.2, 2.0), DQ)
    assert not take and 'two different states for the stamp 7 ns' in why
    assert 7 not in book.states


def test_skipped_states_are_the_gaps_between_received_stamps():
    book = InputBook()
    for s in (0, 1, 5):  # dt = 1: stamps 2, 3, 4 never arrived
        book.count_skipped(s, 1)
    assert book.skipped == 3


def test_dropped_states_count_as_superseded_but_forgotten_ones_do_not():
    book = InputBook()
    for s in (1, 2, 3):
        book.hold_state(s, (Q, DQ))
    book.drop_before(3)
    assert book.superseded == 2 and list(book.states) == [3]
    book.hold_state(4, (Q, DQ))
    book.forget_before(4)
    assert book.superseded == 2 and list(book.states) == [4]


def test_health_levels_follow_the_problems_and_reset_after_a_report():
    out = AdaptiveController(build_law(resolve(CONTROLLER_SPECS, {}))).update(
        0, REF.position, (0.0, 0.0), REF
    )
    assert out.margin == 1.0 and step_level(out, 0.1) == OK
    health = ControllerHealth('adcbc', margin_warning=0.1)
    assert health.track(0, out) == [] and health.summary(None, None) == (
        OK,
        'tracking inside the bound',
    )
    health.refuse('stale', 'state: stale stamp')
    level, message = health.summary(None, None)
    assert level == ERROR and '1 inputs rejected; last: state: stale stamp' in message
    assert dict(health.values(0))['refused_stale'] == '1'
    health.reset()
    assert health.summary(None, None)[0] == OK and health.refused['stale'] == 1
    health.min_margin = 0.05
    assert health.summary(None, None)[0] == WARN
    assert health.summary('two plants', None)[0] == ERROR


def test_a_report_is_due_once_per_simulated_second():
    health = ControllerHealth('adcbc', 0.1)
    due = [s for s in range(0, 3_000_000_000, 250_000_000) if health.report_due(s)]
    assert due == [0, 1_000_000_000, 2_000_000_000]
