"""The `-p` rule of the composed process: every override reaches exactly one node.

rcl gives an override without a node to every node of a process; these cases follow from
which node declares which name (ac_sim and ac_controller both declare `effort_limit`).
"""

from __future__ import annotations

import pytest

from ac_stack.arguments import ComposedArgumentError, node_overrides

DECLARED = {
    'ac_sim': {'duration', 'dt', 'effort_limit'},
    'ac_trajectory': {'move_duration'},
    'ac_controller': {'kappa', 'effort_limit'},
}


def rewritten(*ros_args: str) -> list:
    return node_overrides(['ac_stack', '--ros-args', *ros_args], DECLARED)[2:]


def refusal(*ros_args: str) -> str:
    with pytest.raises(ComposedArgumentError) as info:
        rewritten(*ros_args)
    message = str(info.value)
    assert '\n' not in message
    return message


def test_an_override_without_a_node_goes_to_the_one_node_that_declares_it():
    assert rewritten('-p', 'kappa:=0.5', '--param', 'duration:=6.0') == [
        '-p',
        'ac_controller:kappa:=0.5',
        '--param',
        'ac_sim:duration:=6.0',
    ]


def test_a_node_prefixed_override_is_kept_as_rcl_reads_it():
    args = ['-p', 'ac_sim:effort_limit:=[1.0, 2.0]', '-p', 'ac_controller:kappa:=0.2']
    assert rewritten(*args) == args


@pytest.mark.parametrize(
    'assignment',
    ['use_sim_time:=false', 'qos_overrides./ac/controller_state.publisher.depth:=100'],
)
def test_rclpy_own_parameters_stay_for_every_node(assignment):
    assert rewritten('-p', assignment) == ['-p', assignment]


def test_a_name_two_nodes_declare_is_refused_naming_both_and_the_cure():
    message = refusal('-p', 'effort_limit:=[1.0, 2.0]')
    assert "'effort_limit'" in message and 'ac_sim and ac_controller' in message
    assert '-p ac_sim:effort_limit:=[1.0, 2.0]' in message
    assert '-p ac_controller:effort_limit:=[1.0, 2.0]' in message


def test_an_unknown_name_is_refused_with_the_closest_known_one():
    message = refusal('-p', 'kapa:=0.5')
    assert "'kapa'" in message and "did you mean 'kappa'" in message


def test_a_dotted_node_prefix_is_refused_with_the_colon_form():
    assert '-p ac_sim:duration:=6.0' in refusal('-p', 'ac_sim.duration:=6.0')


def test_a_node_the_process_does_not_run_is_refused():
    message = refusal('-p', 'ac_plant:dt:=0.001')
    assert "'ac_plant'" in message and 'ac_sim, ac_trajectory, ac_controller' in message


def test_a_parameter_the_named_node_lacks_is_refused():
    message = refusal('-p', 'ac_trajectory:kappa:=0.5')
    assert 'ac_trajectory has no parameter' in message and "'kappa'" in message


@pytest.mark.parametrize('rule', ['__node:=plant', '__name:=plant'])
def test_a_node_name_remapping_for_all_three_is_refused(rule):
    assert 'one name' in refusal('-r', rule)


def test_only_the_ros_arguments_are_read():
    """Outside `--ros-args … --` a `-p` is the program's own, not an override."""
    argv = ['ac_stack', '-p', 'effort_limit:=1', '--ros-args', '-p', 'dt:=0.002', '--', '-p', 'x']
    assert node_overrides(argv, DECLARED) == [
        'ac_stack',
        '-p',
        'effort_limit:=1',
        '--ros-args',
        '-p',
        'ac_sim:dt:=0.002',
        '--',
        '-p',
        'x',
    ]


def test_a_malformed_rule_is_left_for_rcl_to_refuse():
    assert rewritten('-p', 'kappa') == ['-p', 'kappa']
