"""ac_sim's realtime loop of its own (what run_node drives), and the real-time setup at start.

In process: the plant spun through `spin_slice`, as `run_node` spins it, with a fake
controller; the tests assert behaviour a loaded machine cannot break (stamps, the held
command, no step ahead of the wall clock, the periodic work done), never a timing.  As
processes: an invalid setting stops the node naming it; a setting the OS refuses is one
warning, and the node carries on.
"""

from __future__ import annotations

import time

import pytest
from fake_controller import FakeController
from node_processes import log_text, start, stop
from rclpy.parameter import Parameter

from ac_common.crane_model import CranePlant, CraneState, make_profile
from ac_common.interface import JOINT_NAMES
from ac_common.stamps import stamp_to_ns
from ac_sim.sim_node import CraneSimNode

pytestmark = pytest.mark.ros

RT_DT = 0.01
RT_DT_NS = 10_000_000
U = (150000.0, 8000.0)


def _state(msg) -> CraneState:
    idx = [msg.name.index(n) for n in JOINT_NAMES]
    return CraneState(*(msg.position[i] for i in idx), *(msg.velocity[i] for i in idx))


def _effort(msg):
    return tuple(msg.effort[msg.name.index(n)] for n in JOINT_NAMES)


def test_the_own_loop_steps_on_the_wall_clock_holds_the_command_and_does_the_periodic_work(
    ros_context, executor, spin
):
    sim = CraneSimNode(
        context=ros_context,
        parameter_overrides=[
            Parameter('mode', value='realtime'),
            Parameter('dt', value=RT_DT),
            Parameter('duration', value=1.5),
            Parameter('command_timeout', value=5.0),
        ],
    )
    fake = FakeController(ros_context)
    executor.add_node(sim)
    executor.add_node(fake.node)
    ahead = []
    sent_at = []

    def one_pass():
        sim.spin_slice(executor, 0.05)
        if sent_at:
            # Step k is never taken before t0 + k·dt, and t0 (the arrival) is after sent_at.
            ahead.append(sim.step_index > (time.monotonic() - sent_at[0]) / RT_DT)

    assert spin(one_pass, lambda: len(fake.states) == 1, timeout_sec=15.0)
    sent_at.append(time.monotonic())
    fake.send(0, JOINT_NAMES, U)
    fake.answer = lambda msg: U
    assert spin(one_pass, lambda: sim.finished, timeout_sec=60.0)
    assert not any(ahead), 'the plant ran ahead of the wall clock'
    assert spin(one_pass, lambda: len(fake.states) == sim.step_index + 1, timeout_sec=10.0)

    stamps = [stamp_to_ns(m.header.stamp) for m in fake.states]
    assert stamps == [k * RT_DT_NS for k in range(151)]
    # Every step held the one command there is: the states are its RK4 integration.
    assert {_effort(m) for m in fake.states[1:]} == {U}
    plant = CranePlant(make_profile('paper_sec52'), RT_DT_NS, _state(fake.states[0]))
    for msg in fake.states[1:]:
        assert _state(msg) == plant.step(*U)
    # The 1 Hz report ran in the loop while it stepped, with the new median figures.
    running = [v for s, v in fake.diagnostics if 0 < int(v['step']) < 150]
    assert running and all('period_jitter_p50_us' in v for v in running)
    # After the last step the periodic work is back on its timers: the reports go on.
    reports = len(fake.diagnostics)
    assert spin(one_pass, lambda: len(fake.diagnostics) > reports, timeout_sec=10.0)
    assert sim.rejected_commands == 0 and not sim.watchdog_engaged


def _lines_with(proc, *texts):
    return [line for line in log_text(proc).splitlines() if any(t in line for t in texts)]


def _wait_for_lines(proc, spin, *texts) -> bool:
    """Until a line holding one of `texts` is logged (or the process ended)."""
    return spin(None, lambda: _lines_with(proc, *texts) or proc.poll() is not None, 60.0)


@pytest.mark.parametrize(
    'module, setting, named',
    [
        ('ac_sim.sim_node', "cpu_affinity:='0-x'", 'cpu_affinity'),
        ('ac_sim.sim_node', 'realtime_priority:=100', 'realtime_priority'),
        ('ac_controller.controller_node', "cpu_affinity:='3-1'", 'cpu_affinity'),
        ('ac_controller.controller_node', 'realtime_priority:=-1', 'realtime_priority'),
    ],
)
def test_an_invalid_setting_stops_the_node_with_exit_code_2_naming_it(
    tmp_path, module, setting, named
):
    proc = start(tmp_path, module, setting)
    try:
        proc.wait(timeout=60)
    finally:
        stop(proc)
    text = log_text(proc)
    assert proc.returncode == 2, text
    assert 'cannot start' in text and named in text, text


def test_a_cpu_the_machine_lacks_is_one_warning_and_the_plant_carries_on(tmp_path, spin):
    proc = start(tmp_path, 'ac_sim.sim_node', "cpu_affinity:='8191'", 'mode:=realtime')
    setting = "'cpu_affinity' = '8191'"
    try:
        assert _wait_for_lines(proc, spin, setting), log_text(proc)
        assert proc.poll() is None, log_text(proc)  # still running
        warnings = _lines_with(proc, setting)
        assert len(warnings) == 1 and 'refused' in warnings[0] and 'errno' in warnings[0]
    finally:
        assert stop(proc) == 0, log_text(proc)


def test_a_priority_is_applied_or_refused_in_one_line_and_the_plant_carries_on(tmp_path, spin):
    """Applied where the OS allows SCHED_FIFO (root, rtprio), else one warning naming it."""
    proc = start(tmp_path, 'ac_sim.sim_node', 'realtime_priority:=1', 'mode:=realtime')
    applied, refused = 'SCHED_FIFO priority 1', "'realtime_priority' = 1"
    try:
        assert _wait_for_lines(proc, spin, applied, refused), log_text(proc)
        assert proc.poll() is None, log_text(proc)
        lines = _lines_with(proc, applied, refused)
        assert len(lines) == 1, log_text(proc)
        assert applied in lines[0] or 'refused' in lines[0]
    finally:
        assert stop(proc) == 0, log_text(proc)
