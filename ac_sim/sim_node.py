"""`ac_sim`: the crane plant, owner of simulation time.

Lockstep protocol (issue #2):
- once a controller is matched (a subscriber on /joint_states and a publisher on
  /ac/effort_command), publish /clock and /joint_states for t_0;
- on the command stamped t_k (the stamp of the state it answers), integrate one RK4 step
  with that effort held and publish /clock and /joint_states for t_{k+1};
- after t_N = duration, stop.

Every topic is reliable, transient local and deep, so observers (a recorder) get the whole
run even when they match late.  The loop's own nodes subscribe to live samples only, and
the plant sends the pending state again when a subscriber matched while the loop has been
waiting for STALL_RESEND_SEC, so
a late or restarted peer answers exactly the pending step: no start order deadlocks, and
no history is answered twice.
/ac/plant_truth carries, per state, the true parameters and true M(q) (what only the
plant knows; analysis needs them for Assumption 1's W, Eqs. 24–27).
JointState.effort carries the torque applied over the step that led to the state
(zero in the first state).
"""

from __future__ import annotations

import math
import time
from typing import Optional

from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from ac_common.interface import (CLOCK_TOPIC, EFFORT_COMMAND_TOPIC, JOINT_NAMES, JOINT_STATES_TOPIC,
                                 PLANT_TRUTH_STATUS, PLANT_TRUTH_TOPIC, JointNameError, joint_indices, pick)
from ac_common.parameter_spec import ParameterValueError
from ac_common.ros import (LOOP_INPUT_QOS, LOOP_QOS, StartupError, declare_parameters,
                           ns_to_stamp, run_node, stamp_to_ns)
from ac_sim.closed_loop import step_count
from ac_sim.parameters import SIM_SPECS, build_plant

NODE_NAME = 'ac_sim'
PROGRESS_PERIOD_NS = 5_000_000_000
STALL_RESEND_SEC = 0.25  # wall time the loop waits before a newly matched peer is sent the pending state  # a progress line every 5 simulated seconds


class CraneSimNode(Node):
    """Publishes /clock and /joint_states; integrates one step per accepted command."""

    def __init__(self, **kwargs):
        kwargs.setdefault('parameter_overrides', [])
        kwargs['parameter_overrides'] = list(kwargs['parameter_overrides']) + [
            Parameter('use_sim_time', value=True)]
        super().__init__(NODE_NAME, **kwargs)
        values = declare_parameters(self, SIM_SPECS)
        try:
            self._plant = build_plant(values)
        except ParameterValueError as exc:
            raise StartupError(str(exc)) from None
        self._profile_name = values['uncertainty_profile']
        self._final_step = step_count(values['duration'], self._plant.dt_ns)
        if self._final_step < 1:
            raise StartupError(f"parameter 'duration' = {values['duration']!r} is shorter than one step "
                               f"(dt = {values['dt']!r} s)")

        # A peer that matches while the loop waits (a late trajectory node, a restarted
        # controller) subscribes to live samples only: send it the pending state anew.
        resend = PublisherEventCallbacks(matched=self._on_subscriber_matched)
        self._clock_pub = self.create_publisher(ClockMsg, CLOCK_TOPIC, LOOP_QOS, event_callbacks=resend)
        self._state_pub = self.create_publisher(JointState, JOINT_STATES_TOPIC, LOOP_QOS, event_callbacks=resend)
        self._truth_pub = self.create_publisher(DiagnosticArray, PLANT_TRUTH_TOPIC, LOOP_QOS)
        self._command_sub = self.create_subscription(
            JointState, EFFORT_COMMAND_TOPIC, self._on_command, LOOP_INPUT_QOS)
        self._last_effort = (0.0, 0.0)
        self._started = False
        self.finished = False
        self.rejected_commands = 0
        self.resent_states = 0
        self._matched_since_publish = False
        self._published_at = time.monotonic()
        # Sim time does not run before the first /clock, so peers are polled on the wall clock.
        self._start_timer = self.create_timer(
            0.02, self._try_start, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._resend_timer = self.create_timer(
            STALL_RESEND_SEC / 2, self._resend_if_stalled, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f'waiting for a controller on {JOINT_STATES_TOPIC} and {EFFORT_COMMAND_TOPIC}; '
            f'then {self._final_step} steps of {self._plant.dt_ns} ns')

    @property
    def step_index(self) -> int:
        return self._plant.step_index

    def _try_start(self) -> None:
        if self._state_pub.get_subscription_count() < 1 or self._command_sub.get_publisher_count() < 1:
            return
        self._start_timer.cancel()
        self.destroy_timer(self._start_timer)
        self._started = True
        self.get_logger().info('controller matched; starting the lockstep loop')
        self._publish_state()

    def _on_subscriber_matched(self, status) -> None:
        if status.current_count_change > 0:
            self._matched_since_publish = True

    def _resend_if_stalled(self) -> None:
        # Only a loop that has waited a while, with a subscriber new since the pending state
        # went out, is sent it again: a normal run never repeats a state.
        if (self._started and not self.finished and self._matched_since_publish
                and time.monotonic() - self._published_at >= STALL_RESEND_SEC):
            self.resent_states += 1
            self.get_logger().info(f'a peer matched while the loop waited: sending the state at '
                                   f'{self._plant.stamp_ns} ns again')
            self._publish_state()

    def _on_command(self, msg: JointState) -> None:
        if not self._started or self.finished:
            return
        stamp = stamp_to_ns(msg.header.stamp)
        expected = self._plant.stamp_ns
        if stamp != expected:
            self._reject(f'command stamped {stamp} ns, waiting for {expected} ns')
            return
        try:
            u1, u2 = pick(msg.effort, joint_indices(msg.name), 'effort')
        except (JointNameError, ValueError) as exc:
            self._reject(f'command at {stamp} ns: {exc}')
            return
        if not (math.isfinite(u1) and math.isfinite(u2)):
            self._reject(f'command at {stamp} ns has a non-finite effort {list(msg.effort)!r}')
            return
        self._plant.step(u1, u2)
        self._last_effort = (u1, u2)
        self._publish_state()
        if self._plant.stamp_ns % PROGRESS_PERIOD_NS == 0:
            self.get_logger().info(f'simulated {self._plant.stamp_ns / 1e9:.1f} s of '
                                   f'{self._final_step * self._plant.dt_ns / 1e9:.1f} s')
        if self._plant.step_index >= self._final_step:
            self.finished = True
            self.get_logger().info(f'run complete: {self._final_step + 1} states published')

    def _reject(self, why: str) -> None:
        self.rejected_commands += 1
        self.get_logger().warning(f'rejected {why}', throttle_duration_sec=1.0)

    def _publish_state(self) -> None:
        self._matched_since_publish = False
        self._published_at = time.monotonic()
        stamp_ns = self._plant.stamp_ns
        clock = ClockMsg()
        ns_to_stamp(stamp_ns, clock.clock)
        self._clock_pub.publish(clock)
        s = self._plant.state
        msg = JointState()
        msg.header.stamp = clock.clock
        msg.name = list(JOINT_NAMES)
        msg.position = [s.q1, s.q2]
        msg.velocity = [s.dq1, s.dq2]
        msg.effort = list(self._last_effort)
        self._state_pub.publish(msg)
        # Off the loop's critical path: the controller already has what it needs.
        truth = DiagnosticStatus(name=PLANT_TRUTH_STATUS, hardware_id='crane',
                                 message=self._profile_name,
                                 values=[KeyValue(key=k, value=repr(v)) for k, v in self._plant.ground_truth()])
        self._truth_pub.publish(DiagnosticArray(header=msg.header, status=[truth]))

    def finish(self, timeout_sec: float = 2.0) -> None:
        """Give reliable peers the chance to acknowledge the last samples before exit."""
        for pub in (self._clock_pub, self._state_pub, self._truth_pub):
            pub.wait_for_all_acked(timeout=Duration(nanoseconds=int(timeout_sec * 1e9)))


def main(args: Optional[list] = None) -> int:
    return run_node(CraneSimNode, args, done=lambda node: node.finished)


if __name__ == '__main__':
    raise SystemExit(main())
