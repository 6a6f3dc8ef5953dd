"""One scenario with every effect on through the node graph: the batch's run, to 1e-12 rad."""

from __future__ import annotations

import threading

import numpy as np
import pytest
import rclpy
from effect_scenarios import (
    TOLERANCE,
    assert_row_is_the_run,
    every_effect,
    node_law,
    offline_scenario,
)
from sensor_msgs.msg import JointState
from step_observer import subscribe_the_other_step_topics

from ac_batch.campaign import params_yaml
from ac_batch.simulate import simulate
from ac_batch.table import ScenarioTable
from ac_common.interface import EFFORT_COMMAND_TOPIC, JOINT_STATES_TOPIC
from ac_common.stamps import stamp_to_ns
from ac_experiment.graph import GraphSpec, run_graph
from ac_loop.closed_loop import run_closed_loop
from ac_ros.qos import LOOP_QOS

pytestmark = pytest.mark.ros


def test_a_scenario_with_every_effect_runs_the_same_through_the_graph(
    ros_context, executor, spin, tmp_path
):
    params = every_effect(3, 20)[4]
    run = run_closed_loop(offline_scenario(params), node_law(params))
    assert_row_is_the_run(simulate(ScenarioTable.build([params])), 0, run)
    path = tmp_path / 'scenario.yaml'
    path.write_text(params_yaml(params, 'every effect on'))

    node = rclpy.create_node('effects_observer', context=ros_context)
    states, commands = {}, {}
    node.create_subscription(
        JointState, JOINT_STATES_TOPIC,
        lambda m: states.__setitem__(stamp_to_ns(m.header.stamp), (*m.position, *m.velocity)),
        LOOP_QOS,
    )  # fmt: skip
    node.create_subscription(
        JointState, EFFORT_COMMAND_TOPIC,
        lambda m: commands.__setitem__(stamp_to_ns(m.header.stamp), tuple(m.effort)),
        LOOP_QOS,
    )  # fmt: skip
    # An observer of every per-step topic, which the plant waits for (`wait_for_observers`):
    # the run must not end before this node has matched and taken it.
    subscribe_the_other_step_topics(node, (JOINT_STATES_TOPIC, EFFORT_COMMAND_TOPIC))
    executor.add_node(node)
    spec = GraphSpec(
        params_file=path,
        overrides={'ac_sim': {'wait_for_observers': 1}},
        log_dir=tmp_path / 'log',
        timeout_sec=300,
        composed=True,
    )
    result = {}
    runner = threading.Thread(target=lambda: result.update(graph=run_graph(spec)))
    runner.start()
    try:
        spin(executor, lambda: not runner.is_alive(), timeout_sec=360.0)
    finally:
        runner.join()
    assert result['graph'].ok, result['graph'].describe_failure()
    states_count = len(run.stamp_ns)
    assert spin(
        executor, lambda: len(states) == states_count and len(commands) == states_count,
        timeout_sec=10.0,
    ), (len(states), len(commands))  # fmt: skip
    assert sorted(states) == list(run.stamp_ns)
    seen = np.array([states[s] for s in sorted(states)])
    # What the plant published is the offline loop's reading: delayed, noisy, quantised.
    assert np.max(np.abs(seen[:, :2] - run.measured_position)) <= TOLERANCE
    assert np.max(np.abs(seen[:, 2:] - run.measured_velocity)) <= TOLERANCE
    effort = np.array([commands[s] for s in sorted(commands)[:-1]])
    np.testing.assert_allclose(effort, run.effort, rtol=TOLERANCE, atol=0.0)
