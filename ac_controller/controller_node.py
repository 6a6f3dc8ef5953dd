"""`ac_controller`: the ADCBC law between /joint_states, /ac/reference and the plant.

When it holds a state and a reference with the same stamp (either may come first) it
evaluates the law and publishes, stamped like the state:
- /ac/effort_command (sensor_msgs/JointState: effort by joint name, and the position and
  velocity of the state it answers, so the plant can tell its own state's command from
  another plant's, `ac_sim.plant_guard`);
- /ac/controller_state (diagnostic_msgs/DiagnosticArray, every inner quantity of the law
  as repr(float), see `state_fields`);
- /diagnostics, once per simulated second, and once per wall second while no step is
  answered but inputs are refused or a second plant publishes: OK, WARN when the margin to
  the bound is below `margin_warning`, ERROR when the bound was left or inputs were refused.

Which inputs count (`ac_common.timeline`): the stamps on the plant's timeline, learnt from
/ac/plant_info (dt, last stamp, mode).  In lockstep that is the state it answered (a
re-send, ignored quietly, or, if it differs, two states for one stamp: refused as a
second plant's) or the next one; in realtime the newest state within command_timeout of
the last answered.  A plant info publisher in the graph whose message has not arrived yet
holds the answer back until it does.  While more than one endpoint publishes /clock,
/joint_states or /ac/plant_info (a second plant) every state is refused.  When the timeline
moves back (a restarted plant, a stray stamp answered first) the law starts afresh from
α̃(t0), as a restarted controller does.

Realtime (learnt from the plant info): the inputs are keep-last, depth 1, so the controller
answers the newest state, never a backlog; states it never answered (dropped by the queue
or superseded before their reference came) are counted on /diagnostics.  Its publishers
then keep REALTIME_STREAM_DEPTH samples, so that no late or slow observer can stall it.

Inputs are matched by joint name; non-finite, incomplete or off-timeline inputs are
refused with a logged reason and counted by cause in the health summary.
"""

from __future__ import annotations

import math
import time
from typing import Any, Dict, Optional, Tuple

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from ac_common.interface import (CLOCK_TOPIC, CONTROLLER_STATE_STATUS, CONTROLLER_STATE_TOPIC, DIAGNOSTICS_TOPIC,
                                 EFFORT_COMMAND_TOPIC, JOINT_NAMES, JOINT_STATES_TOPIC, PLANT_INFO_STATUS,
                                 PLANT_INFO_TOPIC, REFERENCE_TOPIC, JointNameError, joint_indices, pick)
from ac_common.parameter_spec import ParameterValueError, check_value
from ac_common.ros import (DIAGNOSTICS_QOS, LOOP_INPUT_QOS, LOOP_QOS, PLANT_INFO_QOS,
                           REALTIME_INPUT_QOS, REALTIME_STREAM_DEPTH, STREAM_QOS_OVERRIDES,
                           StartupError, declare_parameters, fresh, parameter_changes, run_node)
from ac_common.stamps import ns_to_stamp, stamp_to_ns
from ac_common.timeline import SECOND_PLANT, TIMELINE_CAUSES, PlantInfo, Timeline, second_plant
from ac_controller.adcbc import AdaptiveController, ControlOutput
from ac_controller.parameters import CONTROLLER_SPECS, RUNTIME_TUNABLE, build_law
from ac_controller.state_fields import state_values
from ac_common.stamps import NANOSECONDS_PER_SECOND
from ac_common.types import ReferenceSample

NODE_NAME = 'ac_controller'
SPECS_BY_NAME = {s.name: s for s in CONTROLLER_SPECS}
MAX_PENDING = 10000  # inputs held per topic while their partner lags (the subscription depth)
PLANT_TOPICS = (CLOCK_TOPIC, JOINT_STATES_TOPIC, PLANT_INFO_TOPIC)  # one publisher each per plant
STATE_CONFLICT = 'state_conflict'  # two different states for one stamp
INVALID = 'invalid'
REFUSAL_CAUSES = (INVALID,) + TIMELINE_CAUSES + (SECOND_PLANT, STATE_CONFLICT)
GRAPH_CHECK_SEC = 0.25  # how often the plant topics' publishers are looked up besides match events
WALL_REPORT_SEC = 1.0  # /diagnostics while no simulated second passes


class InputError(ValueError):
    """An input message the controller cannot use."""


def finite(values, field: str) -> Tuple[float, ...]:
    values = tuple(values)
    if not all(math.isfinite(v) for v in values):
        raise InputError(f'{field} is not finite: {list(values)!r}')
    return values


def parse_state(msg: JointState) -> Tuple[int, Tuple[float, float], Tuple[float, float]]:
    idx = joint_indices(msg.name)
    q = finite(pick(msg.position, idx, 'position'), 'position')
    dq = finite(pick(msg.velocity, idx, 'velocity'), 'velocity')
    return stamp_to_ns(msg.header.stamp), q, dq


def parse_reference(msg: JointTrajectory) -> Tuple[int, ReferenceSample]:
    if len(msg.points) != 1:
        raise InputError(f'reference needs exactly one point, got {len(msg.points)}')
    idx = joint_indices(msg.joint_names)
    point = msg.points[0]
    sample = ReferenceSample(finite(pick(point.positions, idx, 'reference positions'), 'reference positions'),
                             finite(pick(point.velocities, idx, 'reference velocities'), 'reference velocities'),
                             finite(pick(point.accelerations, idx, 'reference accelerations'),
                                    'reference accelerations'))
    return stamp_to_ns(msg.header.stamp), sample


class ControllerNode(Node):
    """Evaluates the control law once per lockstep step."""

    def __init__(self, **kwargs):
        kwargs['parameter_overrides'] = list(kwargs.get('parameter_overrides', [])) + [
            Parameter('use_sim_time', value=True)]
        super().__init__(NODE_NAME, **kwargs)
        self._values: Dict[str, Any] = declare_parameters(self, CONTROLLER_SPECS)
        try:
            self._controller = AdaptiveController(build_law(self._values))
        except (ParameterValueError, ValueError) as exc:
            raise StartupError(str(exc)) from None
        self._controller_type = self._values['controller_type']
        self._margin_warning = self._values['margin_warning']
        self.add_on_set_parameters_callback(self._on_set_parameters)

        # Inputs waiting for their partner, by stamp.  In lockstep there is at most one of
        # each; a replayed bag may deliver state k+1 before reference k.
        self._pending_states: Dict[int, Tuple[Tuple[float, float], Tuple[float, float]]] = {}
        self._pending_references: Dict[int, ReferenceSample] = {}
        self._timeline = Timeline()
        self._answered: Optional[Tuple[int, Tuple[float, float], Tuple[float, float]]] = None  # stamp, q, q̇
        self._command_pub = self.create_publisher(JointState, EFFORT_COMMAND_TOPIC, LOOP_QOS)
        # Out-of-loop streams: a params file may change their QoS (qos_overrides.<topic>...).
        self._state_pub = self.create_publisher(DiagnosticArray, CONTROLLER_STATE_TOPIC, fresh(LOOP_QOS),
                                                qos_overriding_options=STREAM_QOS_OVERRIDES)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, fresh(DIAGNOSTICS_QOS),
                                               qos_overriding_options=STREAM_QOS_OVERRIDES)
        self._state_sub = self._reference_sub = None
        self.realtime_inputs = False
        self._subscribe_inputs(LOOP_INPUT_QOS)
        # A new plant shows itself here first: look at the graph at once.  (Not on the input
        # subscriptions: they are replaced in realtime, and the EventsExecutor fails on the
        # event handler of a destroyed subscription.)
        self._info_sub = self.create_subscription(
            DiagnosticArray, PLANT_INFO_TOPIC, self._on_plant_info, PLANT_INFO_QOS,
            event_callbacks=SubscriptionEventCallbacks(matched=lambda _status: self._check_plants()))

        self.steps = 0
        self._rejected_since_report = 0
        self._last_rejection = ''
        self._bound_event: Optional[str] = None  # why the bound is broken, since the last report
        self._fallback_active = False
        self._fallback_event = ''
        self._fallback_steps = 0
        self._saturated_steps = 0
        self._min_margin = math.inf
        self._next_report_ns = 0

        # what was refused, by cause; states never answered; a second plant
        self.refused: Dict[str, int] = {c: 0 for c in REFUSAL_CAUSES}
        self.states_superseded = 0  # received, then dropped for a newer one before being answered
        self.states_skipped = 0  # realtime: never received (the keep-last queue kept a newer one)
        self.law_restarts = 0
        self.second_plant: Optional[str] = None
        self._state_conflict_event: Optional[str] = None
        self._newest_state_received: Optional[int] = None
        self._last_report_wall = time.monotonic()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        # Sim time stalls when the loop does: these run on the wall clock.
        self.create_timer(GRAPH_CHECK_SEC, self._check_plants, clock=steady)
        self.create_timer(WALL_REPORT_SEC / 4, self._on_report_timer, clock=steady)

    def _subscribe_inputs(self, qos) -> None:
        """(Re)create the two input subscriptions with `qos`."""
        for sub in (self._state_sub, self._reference_sub):
            if sub is not None:
                self.destroy_subscription(sub)
        self._state_sub = self.create_subscription(JointState, JOINT_STATES_TOPIC, self._on_state, qos)
        self._reference_sub = self.create_subscription(JointTrajectory, REFERENCE_TOPIC, self._on_reference, qos)

    # --- inputs ---------------------------------------------------------------------------

    def _on_state(self, msg: JointState) -> None:
        try:
            state = parse_state(msg)
        except (InputError, JointNameError, ValueError) as exc:
            self._refuse(INVALID, f'state: {exc}')
            return
        stamp_ns, q, dq = state
        if self.second_plant is not None:
            self._refuse(SECOND_PLANT, f'state stamped {stamp_ns} ns: {self.second_plant}')
            return
        if not self._admit(stamp_ns, 'state') or not self._one_state_per_stamp(stamp_ns, q, dq):
            return
        self._count_skipped(stamp_ns)
        self._hold(self._pending_states, stamp_ns, (q, dq))

    def _on_reference(self, msg: JointTrajectory) -> None:
        try:
            reference = parse_reference(msg)
        except (InputError, JointNameError, ValueError) as exc:
            self._refuse(INVALID, f'reference: {exc}')
            return
        stamp_ns, sample = reference
        if self._admit(stamp_ns, 'reference') and not self._is_answered(stamp_ns):
            self._hold(self._pending_references, stamp_ns, sample)

    def _admit(self, stamp_ns: int, source: str) -> bool:
        """Whether the input is on the plant's timeline (`ac_common.timeline`); refusals are counted."""
        verdict = self._timeline.admit(stamp_ns, source)
        if not verdict.accepted:
            self._refuse(verdict.cause, f'{source}: {verdict.why}')
            return False
        if verdict.reanchored:
            self._reanchor(stamp_ns)
        return True

    def _is_answered(self, stamp_ns: int) -> bool:
        return self._answered is not None and self._answered[0] == stamp_ns

    def _one_state_per_stamp(self, stamp_ns: int, q, dq) -> bool:
        """False (refused) for a second, different state with a stamp already held or answered.

        The same state again is the plant re-sending the one it waits on: ignored quietly
        once answered.
        """
        if self._is_answered(stamp_ns):
            held = self._answered[1:]
        else:
            held = self._pending_states.get(stamp_ns)
        if held is None:
            return True
        if held == (q, dq):
            return not self._is_answered(stamp_ns)
        self._pending_states.pop(stamp_ns, None)
        event = (f'two different states for the stamp {stamp_ns} ns (q = {list(held[0])!r} and {list(q)!r}): '
                 f'a second plant publishes on {JOINT_STATES_TOPIC}')
        if self._state_conflict_event is None:
            self.get_logger().error(event)
        self._state_conflict_event = event
        self._refuse(STATE_CONFLICT, event)
        return False

    def _reanchor(self, stamp_ns: int) -> None:
        """The plant's timeline is at `stamp_ns` now: forget inputs from before it."""
        for pending in (self._pending_states, self._pending_references):
            for old in [s for s in pending if s < stamp_ns]:
                del pending[old]
        last = self._controller.last_stamp_ns
        if last is not None and stamp_ns <= last:
            # The law cannot go back in time: start afresh, as a restarted controller does.
            self._controller = AdaptiveController(build_law(self._values))
            self._answered = None
            self.law_restarts += 1
            self.get_logger().warning(f'the plant\'s timeline is at {stamp_ns} ns, before the last answered '
                                      f'({last} ns): the law starts afresh from α̃(t0)')
        else:
            self.get_logger().warning(f'following the plant\'s timeline at {stamp_ns} ns again')

    def _count_skipped(self, stamp_ns: int) -> None:
        """Realtime: states between two received ones never reached the controller."""
        newest, self._newest_state_received = self._newest_state_received, stamp_ns
        info = self._timeline.info
        if newest is not None and info is not None and stamp_ns > newest + info.dt_ns:
            self.states_skipped += (stamp_ns - newest) // info.dt_ns - 1

    def _refuse(self, cause: str, why: str) -> None:
        self.refused[cause] += 1
        self._reject(why)

    def _reject(self, why: str) -> None:
        self._rejected_since_report += 1
        self._last_rejection = why
        self.get_logger().error(f'rejected {why}', throttle_duration_sec=1.0)

    # --- the step -------------------------------------------------------------------------

    def _hold(self, pending: Dict[int, Any], stamp_ns: int, value: Any) -> None:
        pending[stamp_ns] = value
        if len(pending) > MAX_PENDING:
            del pending[min(pending)]
        if self._timeline.info is not None and self._timeline.info.mode == 'realtime':
            self._drop_before(stamp_ns)  # the newest input wins
        if self._awaiting_info():
            return
        if stamp_ns in self._pending_states and stamp_ns in self._pending_references:
            self._answer(stamp_ns)

    def _answer(self, stamp_ns: int) -> None:
        q, dq = self._pending_states.pop(stamp_ns)
        sample = self._pending_references.pop(stamp_ns)
        self._drop_before(stamp_ns)  # older inputs can no longer be answered in order
        last = self._controller.last_stamp_ns
        if last is not None and stamp_ns <= last:
            return  # evaluated already (the law gave a non-finite effort there)
        self._step(stamp_ns, q, dq, sample)

    def _answer_newest_pending(self) -> None:
        """The plant info arrived: drop what is off its grid, answer the newest complete pair."""
        for pending in (self._pending_states, self._pending_references):
            for stamp in [s for s in pending if self._timeline.refusal(s) is not None]:
                del pending[stamp]
        both = set(self._pending_states) & set(self._pending_references)
        if both:
            self._answer(max(both))

    def _drop_before(self, stamp_ns: int) -> None:
        old_states = [s for s in self._pending_states if s < stamp_ns]
        for old in old_states:
            del self._pending_states[old]
        for old in [s for s in self._pending_references if s < stamp_ns]:
            del self._pending_references[old]
        self.states_superseded += len(old_states)

    def _awaiting_info(self) -> bool:
        """A plant info publisher is in the graph but its message has not arrived: hold the answer."""
        return self._timeline.info is None and self._info_sub.get_publisher_count() > 0

    # --- the plant: its info, a second one ----------------------------------------------------

    def _on_plant_info(self, msg: DiagnosticArray) -> None:
        status = next((s for s in msg.status if s.name == PLANT_INFO_STATUS), None)
        try:
            if status is None:
                raise ValueError(f'no status named {PLANT_INFO_STATUS!r}')
            info = PlantInfo.from_values((kv.key, kv.value) for kv in status.values)
        except ValueError as exc:
            self._refuse(INVALID, f'plant info: {exc}')
            return
        if info == self._timeline.info:
            return
        self._timeline.info = info
        self.get_logger().info(f'following the plant\'s timeline: {info.mode}, dt = {info.dt_ns} ns, '
                               f'last stamp {info.final_ns} ns')
        if info.mode == 'realtime' and not self.realtime_inputs:
            self.realtime_inputs = True
            self._subscribe_inputs(REALTIME_INPUT_QOS)
            self._shorten_histories()
        self._answer_newest_pending()

    def _shorten_histories(self) -> None:
        """Realtime: the publishers keep at most REALTIME_STREAM_DEPTH samples, so that no
        late or slow observer can stall the controller.

        Depth is not matched between peers, so a reader already subscribed (the plant, a
        recorder) matches the new publisher; the policies a params file set are kept.
        """
        self._command_pub = self._shortened(self._command_pub, JointState, EFFORT_COMMAND_TOPIC)
        self._state_pub = self._shortened(self._state_pub, DiagnosticArray, CONTROLLER_STATE_TOPIC)

    def _shortened(self, pub, msg_type, topic):
        qos = fresh(pub.qos_profile)
        if qos.depth <= REALTIME_STREAM_DEPTH:
            return pub
        qos.depth = REALTIME_STREAM_DEPTH
        self.destroy_publisher(pub)
        return self.create_publisher(msg_type, topic, qos)

    def _check_plants(self) -> None:
        """Refuse states while more than one endpoint publishes a plant topic."""
        if not self.context.ok():
            return
        why = second_plant({topic: [(i.node_namespace, i.node_name, i.endpoint_gid)
                                    for i in self.get_publishers_info_by_topic(topic)] for topic in PLANT_TOPICS})
        if why == self.second_plant:
            return
        self.second_plant = why
        if why is not None:
            self.get_logger().error(f'{why}; states are refused until one remains')
            self._pending_states.clear()
        else:
            self.get_logger().info('one plant on the domain again: states are accepted')
        self._publish_health(self._report_stamp(), reset=False)

    def _report_stamp(self) -> int:
        return self._timeline.anchor if self._timeline.anchor is not None else 0

    def _on_report_timer(self) -> None:
        # The simulated-second reports stop with the loop: say on the wall clock why it stopped.
        if time.monotonic() - self._last_report_wall < WALL_REPORT_SEC:
            return
        if self.second_plant is not None or self._rejected_since_report or self._state_conflict_event:
            self._publish_health(self._report_stamp(), reset=False)

    # --- the law ----------------------------------------------------------------------------

    def _step(self, stamp_ns: int, q, dq, sample: ReferenceSample) -> None:
        out = self._controller.update(stamp_ns, q, dq, sample)
        alpha = self._controller.alpha  # the α̃ this step used
        self._timeline.advance(stamp_ns)
        self._answered = (stamp_ns, q, dq)
        if not all(math.isfinite(u) for u in out.effort):
            # Never publish NaN: the plant keeps waiting and /diagnostics says why.
            self._reject(f'the law gave a non-finite effort {out.effort!r} at {stamp_ns} ns')
            return
        self.steps += 1
        header_stamp = self._state_header(stamp_ns)
        command = JointState()
        command.header.stamp = header_stamp
        command.name = list(JOINT_NAMES)
        command.position = list(q)  # the state answered: the plant applies it to that state only
        command.velocity = list(dq)
        command.effort = list(out.effort)
        self._command_pub.publish(command)
        self._publish_state(header_stamp, out, alpha)
        self._track_health(stamp_ns, out)

    @staticmethod
    def _state_header(stamp_ns: int) -> Time:
        stamp = Time()
        ns_to_stamp(stamp_ns, stamp)
        return stamp

    def _level(self, out: ControlOutput) -> bytes:
        if not out.transformed.inside_bound or out.fallback_active:
            return DiagnosticStatus.ERROR
        if out.margin < self._margin_warning:
            return DiagnosticStatus.WARN
        return DiagnosticStatus.OK

    def _publish_state(self, stamp, out: ControlOutput, alpha) -> None:
        status = DiagnosticStatus()
        status.level = self._level(out)
        status.name = CONTROLLER_STATE_STATUS
        status.message = self._controller_type
        status.hardware_id = 'crane'
        status.values = [KeyValue(key=k, value=v) for k, v in state_values(out, alpha)]
        msg = DiagnosticArray()
        msg.header.stamp = stamp
        msg.status = [status]
        self._state_pub.publish(msg)

    def _track_health(self, stamp_ns: int, out: ControlOutput) -> None:
        t = stamp_ns / NANOSECONDS_PER_SECOND
        tr = out.transformed
        self._min_margin = min(self._min_margin, out.margin)
        if not tr.inside_bound:
            outside = [f'{JOINT_NAMES[i]} |e| = {abs(tr.error[i]):.4g} rad ≥ ϑ = {tr.bound[i]:.4g} rad'
                       for i in range(2) if abs(tr.error[i]) >= tr.bound[i]]
            if self.steps == 1:
                event = (f'the error starts outside the bound ({"; ".join(outside)}): parameter '
                         f"'bound_initial_deg' must exceed |q(0) − P(0)|; the DDCP cannot hold")
            else:
                event = f'tracking error left the performance bound at t = {t:.3f} s ({"; ".join(outside)})'
            if self._bound_event is None:
                self.get_logger().error(event)
            self._bound_event = self._bound_event or event
        if out.fallback_active != self._fallback_active:
            self._fallback_active = out.fallback_active
            if out.fallback_active:
                tr = out.transformed
                worst = max(range(2), key=lambda i: abs(tr.error[i]) / tr.bound[i])
                self._fallback_event = (f'fall-back law (PD + gravity) in control from t = {t:.3f} s: '
                                        f'{JOINT_NAMES[worst]} at |e|/ϑ = {abs(tr.error[worst]) / tr.bound[worst]:.3f}')
                self.get_logger().error(self._fallback_event)
            else:
                self.get_logger().warning(f'{self._controller_type} back in control at t = {t:.3f} s')
        self._fallback_steps += out.fallback_active
        self._saturated_steps += out.saturated
        if stamp_ns >= self._next_report_ns:
            self._next_report_ns = (stamp_ns // NANOSECONDS_PER_SECOND + 1) * NANOSECONDS_PER_SECOND
            self._publish_health(stamp_ns)

    def _publish_health(self, stamp_ns: int, reset: bool = True) -> None:
        """The once-per-simulated-second summary of what happened since the last one.

        With `reset` False (a report on the wall clock, or at a change of the plant count)
        the counts since the last simulated-second report are kept for that report.
        """
        status = DiagnosticStatus()
        status.name = f'{self.get_name()}: {self._controller_type}'
        status.hardware_id = 'crane'
        problems = []
        if self.second_plant is not None:
            problems.append(f'{self.second_plant}; states are refused until one remains')
        if self._state_conflict_event is not None:
            problems.append(self._state_conflict_event)
        if self._bound_event is not None:
            problems.append(self._bound_event)
        if self._fallback_steps:
            problems.append(f'{self._fallback_event} ({self._fallback_steps} steps since the last report)')
        if self._rejected_since_report:
            problems.append(f'{self._rejected_since_report} inputs rejected; last: {self._last_rejection}')
        alpha_report = self._controller.take_alpha_report()  # α̃ held positive since the last report
        if alpha_report is not None:
            self.get_logger().error(alpha_report)
            problems.append(alpha_report)
        if problems:
            status.level = DiagnosticStatus.ERROR
            status.message = '; '.join(problems)
        elif self._saturated_steps:
            status.level = DiagnosticStatus.WARN
            status.message = f'effort saturated for {self._saturated_steps} steps'
        elif self._min_margin < self._margin_warning:
            status.level = DiagnosticStatus.WARN
            status.message = f'margin to the bound down to {self._min_margin:.3f}'
        else:
            status.level = DiagnosticStatus.OK
            status.message = 'tracking inside the bound'
        status.values = [KeyValue(key='steps', value=str(self.steps)),
                         KeyValue(key='min_margin', value=repr(self._min_margin)),
                         KeyValue(key='rejected_inputs', value=str(self._rejected_since_report)),
                         KeyValue(key='fallback_steps', value=str(self._fallback_steps)),
                         KeyValue(key='saturated_steps', value=str(self._saturated_steps)),
                         KeyValue(key='alpha_floor_steps', value=str(self._controller.floor_steps))]
        status.values += [KeyValue(key=f'refused_{cause}', value=str(n)) for cause, n in self.refused.items()]
        info = self._timeline.info
        status.values += [KeyValue(key='states_superseded', value=str(self.states_superseded)),
                          KeyValue(key='states_skipped', value=str(self.states_skipped)),
                          KeyValue(key='law_restarts', value=str(self.law_restarts)),
                          KeyValue(key='mode', value=info.mode if info is not None else 'unknown'),
                          KeyValue(key='realtime_inputs', value=str(self.realtime_inputs).lower()),
                          KeyValue(key='second_plant', value=self.second_plant or '')]
        msg = DiagnosticArray()
        msg.header.stamp = self._state_header(stamp_ns)
        msg.status = [status]
        self._diag_pub.publish(msg)
        self._last_report_wall = time.monotonic()
        if not reset:
            return
        self._state_conflict_event = None
        self._rejected_since_report = 0
        self._fallback_steps = self._saturated_steps = 0
        self._bound_event = None
        self._min_margin = math.inf

    # --- runtime parameters ---------------------------------------------------------------

    def _on_set_parameters(self, params) -> SetParametersResult:
        changes = parameter_changes(params)
        tunable = {k: v for k, v in changes.items() if k in RUNTIME_TUNABLE}
        if not tunable:
            return SetParametersResult(successful=True)
        try:
            values = dict(self._values)
            for name, value in tunable.items():
                values[name] = check_value(SPECS_BY_NAME[name], value)
            law = build_law(values)
            self._controller.check_law(law)  # k2·dt < 1 for the gap between the stamps answered
        except (ParameterValueError, ValueError) as exc:
            self.get_logger().warning(f'refused parameter change: {exc}')
            return SetParametersResult(successful=False, reason=str(exc))
        self._values = values
        law.fallback_active = self._controller.law.fallback_active  # keep the hand-back threshold
        self._controller.law = law
        self.get_logger().info(f'retuned: {tunable!r}')
        return SetParametersResult(successful=True)


def main(args=None) -> int:
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
