"""`ac_controller`: the control law between /joint_states, /ac/reference and the plant.

When it holds a state and a reference with the same stamp it evaluates the law and
publishes /ac/effort_command and /ac/controller_state, stamped like the state, and a
health summary on /diagnostics.  Inputs count when on the plant's timeline
(`ac_common.timeline`); the rules are in `inputs`, the summary in `health`.
"""

from __future__ import annotations

import math
import time
from typing import Dict, Optional

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from ac_common.interface import (
    CLOCK_TOPIC,
    CONTROLLER_STATE_STATUS,
    CONTROLLER_STATE_TOPIC,
    DIAGNOSTICS_TOPIC,
    EFFORT_COMMAND_TOPIC,
    JOINT_NAMES,
    JOINT_STATES_TOPIC,
    PLANT_INFO_TOPIC,
    REFERENCE_TOPIC,
    JointNameError,
)
from ac_common.parameter_spec import ParameterValueError, check_value, typed
from ac_common.ros import (
    DIAGNOSTICS_QOS,
    LOOP_INPUT_QOS,
    LOOP_QOS,
    PLANT_INFO_QOS,
    REALTIME_INPUT_QOS,
    REALTIME_STREAM_DEPTH,
    StartupError,
    declare_parameters,
    parameter_changes,
    plant_info_from,
    publisher_endpoints,
    run_node,
    shortened_publisher,
    stream_publisher,
    user_overrides,
    with_sim_time_default,
)
from ac_common.stamps import ns_to_stamp
from ac_common.timeline import SECOND_PLANT, Timeline, second_plant
from ac_common.types import ReferenceSample
from ac_controller.adcbc import AdaptiveController, ControlOutput
from ac_controller.health import INVALID, ControllerHealth, node_values, step_level
from ac_controller.inputs import InputBook, InputError, parse_reference, parse_state
from ac_controller.parameters import (
    CONTROLLER_SPECS,
    RUNTIME_TUNABLE,
    ControllerParameters,
    build_gains,
    build_law,
)
from ac_controller.state_fields import state_values

NODE_NAME = 'ac_controller'
SPECS_BY_NAME = {s.name: s for s in CONTROLLER_SPECS}
PLANT_TOPICS = (CLOCK_TOPIC, JOINT_STATES_TOPIC, PLANT_INFO_TOPIC)  # one publisher each per plant
GRAPH_CHECK_SEC = 0.25  # how often the plant topics' publishers are looked up besides match events
WALL_REPORT_SEC = 1.0  # /diagnostics while no simulated second passes
LOG_LEVELS = ('error', 'warning')


def stamp_msg(stamp_ns: int) -> Time:
    stamp = Time()
    ns_to_stamp(stamp_ns, stamp)
    return stamp


def start_law(params: ControllerParameters) -> AdaptiveController:
    try:
        return AdaptiveController(build_law(params))
    except (ParameterValueError, ValueError) as exc:
        raise StartupError(str(exc)) from None


class ControllerNode(Node):
    """Evaluates the control law once per lockstep step."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **with_sim_time_default(NODE_NAME, kwargs))
        values = declare_parameters(self, CONTROLLER_SPECS, user_overrides(NODE_NAME, kwargs))
        self.params = typed(ControllerParameters, values)
        self._controller = start_law(self.params)
        self.health = ControllerHealth(self.params.controller_type, self.params.margin_warning)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.inputs = InputBook()
        self._timeline = Timeline()
        self.second_plant: Optional[str] = None
        self._command_pub = self.create_publisher(JointState, EFFORT_COMMAND_TOPIC, LOOP_QOS)
        # Out-of-loop streams: a params file may change their QoS (qos_overrides.<topic>...).
        self._state_pub = stream_publisher(self, DiagnosticArray, CONTROLLER_STATE_TOPIC, LOOP_QOS)
        self._diag_pub = stream_publisher(
            self, DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS
        )
        self._state_sub = self._reference_sub = None
        self.realtime_inputs = False
        self._subscribe_inputs(LOOP_INPUT_QOS)
        # A new plant shows itself here first: look at the graph at once.  (Not on the input
        # subscriptions: they are replaced in realtime, and the EventsExecutor fails on the
        # event handler of a destroyed subscription.)
        self._info_sub = self.create_subscription(
            DiagnosticArray,
            PLANT_INFO_TOPIC,
            self._on_plant_info,
            PLANT_INFO_QOS,
            event_callbacks=SubscriptionEventCallbacks(
                matched=lambda _status: self._check_plants()
            ),
        )
        self._last_report_wall = time.monotonic()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        # Sim time stalls when the loop does: these run on the wall clock.
        self.create_timer(GRAPH_CHECK_SEC, self._check_plants, clock=steady)
        self.create_timer(WALL_REPORT_SEC / 4, self._on_report_timer, clock=steady)

    # Counts read by tests and tools (the state lives in `inputs` and `health`).
    steps = property(lambda self: self.health.steps)
    refused: Dict[str, int] = property(lambda self: self.health.refused)  # type: ignore[assignment]
    law_restarts = property(lambda self: self.health.law_restarts)
    states_superseded = property(lambda self: self.inputs.superseded)
    states_skipped = property(lambda self: self.inputs.skipped)
    _newest_state_received = property(lambda self: self.inputs.newest_state)

    def _subscribe_inputs(self, qos) -> None:
        """(Re)create the two input subscriptions with `qos`."""
        for sub in (self._state_sub, self._reference_sub):
            if sub is not None:
                self.destroy_subscription(sub)
        self._state_sub = self.create_subscription(
            JointState, JOINT_STATES_TOPIC, self._on_state, qos
        )
        self._reference_sub = self.create_subscription(
            JointTrajectory, REFERENCE_TOPIC, self._on_reference, qos
        )

    # --- inputs ---------------------------------------------------------------------------

    def _on_state(self, msg: JointState) -> None:
        try:
            stamp_ns, q, dq = parse_state(msg)
        except (InputError, JointNameError, ValueError) as exc:
            self._refuse(INVALID, f'state: {exc}')
            return
        if self.second_plant is not None:
            self._refuse(SECOND_PLANT, f'state stamped {stamp_ns} ns: {self.second_plant}')
            return
        if not self._admit(stamp_ns, 'state'):
            return
        take, conflict = self.inputs.state_conflict(stamp_ns, q, dq)
        if conflict is not None:
            if self.health.conflict(conflict):
                self.get_logger().error(conflict)
            self._log_rejection(conflict)
        if not take:
            return
        info = self._timeline.info
        self.inputs.count_skipped(stamp_ns, info.dt_ns if info is not None else None)
        self.inputs.hold_state(stamp_ns, (q, dq))
        self._try_answer(stamp_ns)

    def _on_reference(self, msg: JointTrajectory) -> None:
        try:
            stamp_ns, sample = parse_reference(msg)
        except (InputError, JointNameError, ValueError) as exc:
            self._refuse(INVALID, f'reference: {exc}')
            return
        if self._admit(stamp_ns, 'reference') and not self.inputs.is_answered(stamp_ns):
            self.inputs.hold_reference(stamp_ns, sample)
            self._try_answer(stamp_ns)

    def _admit(self, stamp_ns: int, source: str) -> bool:
        """Whether the input is on the plant's timeline; refusals are counted."""
        verdict = self._timeline.admit(stamp_ns, source)
        if not verdict.accepted:
            self._refuse(verdict.cause, f'{source}: {verdict.why}')
            return False
        if verdict.reanchored:
            self._reanchor(stamp_ns)
        return True

    def _reanchor(self, stamp_ns: int) -> None:
        """The plant's timeline is at `stamp_ns` now: forget inputs from before it."""
        self.inputs.forget_before(stamp_ns)
        last = self._controller.last_stamp_ns
        if last is None or stamp_ns > last:
            self.get_logger().warning(f'following the plant\'s timeline at {stamp_ns} ns again')
            return
        # The law cannot go back in time: start afresh, as a restarted controller does.
        self._controller = start_law(self.params)
        self.inputs.answered = None
        self.health.law_restarts += 1
        self.get_logger().warning(
            f'the plant\'s timeline is at {stamp_ns} ns, before the last answered '
            f'({last} ns): the law starts afresh from α̃(t0)'
        )

    def _refuse(self, cause: str, why: str) -> None:
        self.health.refuse(cause, why)
        self._log_rejection(why)

    def _reject(self, why: str) -> None:
        self.health.reject(why)
        self._log_rejection(why)

    def _log_rejection(self, why: str) -> None:
        self.get_logger().error(f'rejected {why}', throttle_duration_sec=1.0)

    # --- the step -------------------------------------------------------------------------

    def _try_answer(self, stamp_ns: int) -> None:
        if self._timeline.info is not None and self._timeline.info.mode == 'realtime':
            self.inputs.drop_before(stamp_ns)  # the newest input wins
        if self._awaiting_info():
            return
        if self.inputs.complete(stamp_ns):
            self._answer(stamp_ns)

    def _answer(self, stamp_ns: int) -> None:
        q, dq, sample = self.inputs.take(stamp_ns)
        last = self._controller.last_stamp_ns
        if last is not None and stamp_ns <= last:
            return  # evaluated already (the law gave a non-finite effort there)
        self._step(stamp_ns, q, dq, sample)

    def _awaiting_info(self) -> bool:
        """A plant info publisher is in the graph, its message not yet here: hold the answer."""
        return self._timeline.info is None and self._info_sub.get_publisher_count() > 0

    def _step(self, stamp_ns: int, q, dq, sample: ReferenceSample) -> None:
        out = self._controller.update(stamp_ns, q, dq, sample)
        alpha = self._controller.alpha  # the α̃ this step used
        self._timeline.advance(stamp_ns)
        self.inputs.answered = (stamp_ns, q, dq)
        if not all(math.isfinite(u) for u in out.effort):
            # Never publish NaN: the plant keeps waiting and /diagnostics says why.
            self._reject(f'the law gave a non-finite effort {out.effort!r} at {stamp_ns} ns')
            return
        header_stamp = stamp_msg(stamp_ns)
        command = JointState()
        command.header.stamp = header_stamp
        command.name = list(JOINT_NAMES)
        command.position = list(q)  # the state answered: the plant applies it to that state only
        command.velocity = list(dq)
        command.effort = list(out.effort)
        self._command_pub.publish(command)
        self._publish_state(header_stamp, out, alpha)
        for level, line in self.health.track(stamp_ns, out):
            getattr(self.get_logger(), level)(line)
        if self.health.report_due(stamp_ns):
            self._publish_health(stamp_ns)

    def _publish_state(self, stamp, out: ControlOutput, alpha) -> None:
        status = DiagnosticStatus(
            level=bytes([step_level(out, self.params.margin_warning)]),
            name=CONTROLLER_STATE_STATUS,
            message=self.params.controller_type,
            hardware_id='crane',
            values=[KeyValue(key=k, value=v) for k, v in state_values(out, alpha)],
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = stamp
        self._state_pub.publish(msg)

    # --- the plant: its info, a second one ----------------------------------------------------

    def _on_plant_info(self, msg: DiagnosticArray) -> None:
        try:
            info = plant_info_from(msg)
        except ValueError as exc:
            self._refuse(INVALID, f'plant info: {exc}')
            return
        if info == self._timeline.info:
            return
        self._timeline.info = info
        self.get_logger().info(
            f'following the plant\'s timeline: {info.mode}, dt = {info.dt_ns} ns, '
            f'last stamp {info.final_ns} ns'
        )
        if info.mode == 'realtime' and not self.realtime_inputs:
            self.realtime_inputs = True
            self._subscribe_inputs(REALTIME_INPUT_QOS)
            self._shorten_histories()
        # Drop what is off the plant's grid, answer the newest complete pair.
        self.inputs.forget_where(lambda s: self._timeline.refusal(s) is not None)
        newest = self.inputs.newest_complete()
        if newest is not None:
            self._answer(newest)

    def _shorten_histories(self) -> None:
        """Realtime: keep at most REALTIME_STREAM_DEPTH samples per stream.

        So no late or slow observer stalls the controller (depth is not matched between
        peers; overrides are kept).
        """
        self._command_pub = shortened_publisher(
            self, self._command_pub, JointState, EFFORT_COMMAND_TOPIC, REALTIME_STREAM_DEPTH
        )
        self._state_pub = shortened_publisher(
            self, self._state_pub, DiagnosticArray, CONTROLLER_STATE_TOPIC, REALTIME_STREAM_DEPTH
        )

    def _check_plants(self) -> None:
        """Refuse states while more than one endpoint publishes a plant topic."""
        if not self.context.ok():
            return
        why = second_plant(publisher_endpoints(self, PLANT_TOPICS))
        if why == self.second_plant:
            return
        self.second_plant = why
        if why is not None:
            self.get_logger().error(f'{why}; states are refused until one remains')
            self.inputs.states.clear()
        else:
            self.get_logger().info('one plant on the domain again: states are accepted')
        self._publish_health(self._report_stamp(), reset=False)

    # --- /diagnostics -----------------------------------------------------------------------

    def _report_stamp(self) -> int:
        return self._timeline.anchor if self._timeline.anchor is not None else 0

    def _on_report_timer(self) -> None:
        # The simulated-second reports stop with the loop: say on the wall clock why it stopped.
        if time.monotonic() - self._last_report_wall < WALL_REPORT_SEC:
            return
        if self.health.has_news(self.second_plant):
            self._publish_health(self._report_stamp(), reset=False)

    def _publish_health(self, stamp_ns: int, reset: bool = True) -> None:
        """Publish the summary since the last simulated-second report.

        With `reset` False (a wall-clock report, a change of the plant count) its counts
        are kept for that report.
        """
        alpha_report = (
            self._controller.take_alpha_report()
        )  # α̃ held positive since the last report
        if alpha_report is not None:
            self.get_logger().error(alpha_report)
        level, message = self.health.summary(self.second_plant, alpha_report)
        info = self._timeline.info
        values = list(self.health.values(self._controller.floor_steps)) + list(
            node_values(
                self.inputs.superseded,
                self.inputs.skipped,
                self.health.law_restarts,
                info.mode if info is not None else 'unknown',
                self.realtime_inputs,
                self.second_plant,
            )
        )
        status = DiagnosticStatus(
            level=bytes([level]),
            name=f'{self.get_name()}: {self.params.controller_type}',
            message=message,
            hardware_id='crane',
            values=[KeyValue(key=k, value=v) for k, v in values],
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = stamp_msg(stamp_ns)
        self._diag_pub.publish(msg)
        self._last_report_wall = time.monotonic()
        if reset:
            self.health.reset()

    # --- runtime parameters ---------------------------------------------------------------

    def _on_set_parameters(self, params) -> SetParametersResult:
        """Retune: swap the law's gains (the law, α̃ and the fall-back state carry on)."""
        tunable = {k: v for k, v in parameter_changes(params).items() if k in RUNTIME_TUNABLE}
        if not tunable:
            return SetParametersResult(successful=True)
        try:
            changed = self.params.replace(
                **{
                    name: check_value(SPECS_BY_NAME[name], value)
                    for name, value in tunable.items()
                }
            )
            self._controller.retune(build_gains(changed))  # k2·dt < 1 for the last gap answered
        except (ParameterValueError, ValueError) as exc:
            self.get_logger().warning(f'refused parameter change: {exc}')
            return SetParametersResult(successful=False, reason=str(exc))
        self.params = changed
        self.get_logger().info(f'retuned: {tunable!r}')
        return SetParametersResult(successful=True)


def main(args=None) -> int:
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
