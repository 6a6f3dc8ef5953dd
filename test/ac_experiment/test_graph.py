"""The three executables as separate processes, observed over DDS by a test subscriber."""

from __future__ import annotations

import threading

import numpy as np
import pytest
import rclpy
from sensor_msgs.msg import JointState
from step_observer import subscribe_the_other_step_topics

from ac_common.interface import EFFORT_COMMAND_TOPIC, JOINT_STATES_TOPIC
from ac_common.stamps import stamp_to_ns
from ac_controller.adcbc import AdcbcLaw
from ac_experiment.graph import GraphSpec, run_graph
from ac_loop.closed_loop import Scenario, run_closed_loop
from ac_ros.qos import LOOP_QOS

pytestmark = pytest.mark.ros


@pytest.mark.parametrize(
    'order',
    [
        ('ac_trajectory', 'ac_controller', 'ac_sim'),
        ('ac_sim', 'ac_controller', 'ac_trajectory'),
    ],
    ids=['plant-last', 'plant-first'],
)
def test_three_processes_run_the_scenario(ros_context, executor, spin, tmp_path, order):
    duration = 1.0
    node = rclpy.create_node('process_observer', context=ros_context)
    states, commands = {}, {}
    node.create_subscription(
        JointState,
        JOINT_STATES_TOPIC,
        lambda m: states.__setitem__(stamp_to_ns(m.header.stamp), tuple(m.position)),
        LOOP_QOS,
    )
    node.create_subscription(
        JointState,
        EFFORT_COMMAND_TOPIC,
        lambda m: commands.__setitem__(stamp_to_ns(m.header.stamp), tuple(m.effort)),
        LOOP_QOS,
    )
    # The plant waits for this observer: a late match would miss the start of a 0.3 s run.
    subscribe_the_other_step_topics(node, (JOINT_STATES_TOPIC, EFFORT_COMMAND_TOPIC))
    executor.add_node(node)
    spec = GraphSpec(
        overrides={'ac_sim': {'duration': duration, 'wait_for_observers': 1}},
        log_dir=tmp_path / 'log',
        timeout_sec=120,
    )
    result = {}
    runner = threading.Thread(target=lambda: result.update(graph=run_graph(spec, nodes=order)))
    runner.start()
    try:
        spin(executor, lambda: not runner.is_alive(), timeout_sec=150.0)
    finally:
        runner.join()
    graph = result['graph']
    assert graph.ok, graph.describe_failure()
    # The observer may match after the loop started: transient-local history covers it.
    assert spin(
        executor, lambda: len(states) == 1001 and len(commands) == 1001, timeout_sec=10.0
    ), (len(states), len(commands))
    offline = run_closed_loop(Scenario(duration=duration), AdcbcLaw())
    position = np.array([states[s] for s in sorted(states)])
    assert sorted(states) == list(offline.stamp_ns)
    assert np.max(np.abs(position - offline.position)) <= 1e-9
    # The controller answers every state; the plant applied the first 1000 (the last
    # state ends the run).
    assert sorted(commands) == list(offline.stamp_ns)
    effort = np.array([commands[s] for s in sorted(commands)[:-1]])
    assert np.max(np.abs(effort - offline.effort)) <= 1e-6


@pytest.mark.parametrize('bag', [None, 'bag'])
def test_a_recorded_run_makes_the_plant_wait_for_the_recorder(tmp_path, bag):
    """Without the wait, a recorder slow to start misses the run (the plant exits first)."""
    from ac_experiment.graph import node_overrides

    spec = GraphSpec(
        bag_dir=None if bag is None else tmp_path / bag,
        log_dir=tmp_path / 'log',
        overrides={'ac_sim': {'duration': 2.0}, 'ac_controller': {'law': 'acbc'}},
    )
    expected = {'duration': 2.0} if bag is None else {'duration': 2.0, 'wait_for_observers': 1}
    assert node_overrides(spec, 'ac_sim') == expected
    assert node_overrides(spec, 'ac_controller') == {'law': 'acbc'}
    assert node_overrides(spec, 'ac_trajectory') == {}
    chosen = GraphSpec(
        bag_dir=tmp_path / 'bag',
        log_dir=tmp_path / 'log',
        overrides={'ac_sim': {'wait_for_observers': 2}},
    )
    assert node_overrides(chosen, 'ac_sim') == {'wait_for_observers': 2}


def _python(code: str):
    import subprocess
    import sys

    return subprocess.Popen([sys.executable, '-c', code])


@pytest.mark.parametrize(
    'plant_code, peer_code, ended',
    [
        ('pass', 'import time; time.sleep(60)', 'finished'),
        ('import time; time.sleep(60)', 'raise SystemExit(-11 % 256)', 'peer lost'),
        ('import time; time.sleep(60)', 'import time; time.sleep(60)', 'timed out'),
    ],
)
def test_the_wait_for_the_plant_ends_when_a_peer_is_lost(plant_code, peer_code, ended, slowness):
    """A crashed controller ends the wait at once, instead of the lockstep plant's timeout."""
    import time

    from ac_experiment.graph import wait_for_the_plant

    plant, peer = _python(plant_code), _python(peer_code)
    try:
        deadline = time.monotonic() + (3.0 if ended == 'timed out' else 50.0)
        assert wait_for_the_plant(plant, [peer], deadline) == ended
        assert time.monotonic() < deadline + 1.0 * slowness  # 1 s on an idle machine
    finally:
        for proc in (plant, peer):
            proc.kill()
            proc.wait()
