"""`ac_trajectory`: publishes the cycloid reference (Eqs. 2–6) for every /clock tick.

Each /ac/reference message is stamped with the tick it answers and carries one point with
the positions, velocities and accelerations of P at that time.  The tick's own value is
used, not the node clock, so the reference is a function of the stamp alone.

Which ticks count (`ac_common.timeline`): those on the plant's timeline, learnt from
/ac/plant_info.  In lockstep that is the tick answered last (the plant re-sending it to a
restarted peer: answered again) or the next one; in realtime the newest within
command_timeout (the /clock input is then keep-last, depth 1, and /ac/reference keeps
REALTIME_STREAM_DEPTH samples).  Anything else (a stray
stamp, a bag replayed with its clock) is refused and counted by cause; a plant info
publisher in the graph whose message has not arrived yet holds the newest tick back until
it does.  While more than one endpoint publishes /clock, /joint_states or /ac/plant_info (a
second plant) every tick is refused.

/diagnostics (status 'ac_trajectory: reference'), once per wall second: ERROR while a
second plant publishes, WARN when ticks were refused since the last report, else OK.
"""

from __future__ import annotations

from typing import Dict, Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ac_common.interface import (CLOCK_TOPIC, DIAGNOSTICS_TOPIC, JOINT_NAMES, JOINT_STATES_TOPIC, PLANT_INFO_STATUS,
                                 PLANT_INFO_TOPIC, REFERENCE_TOPIC)
from ac_common.parameter_spec import ParameterValueError
from ac_common.ros import (DIAGNOSTICS_QOS, LOOP_INPUT_QOS, LOOP_QOS, PLANT_INFO_QOS,
                           REALTIME_INPUT_QOS, REALTIME_STREAM_DEPTH, STREAM_QOS_OVERRIDES,
                           StartupError, declare_parameters, fresh, run_node)
from ac_common.stamps import ns_to_stamp, stamp_to_ns
from ac_common.timeline import SECOND_PLANT, TIMELINE_CAUSES, PlantInfo, Timeline, second_plant
from ac_common.stamps import stamp_seconds
from ac_trajectory.parameters import TRAJECTORY_SPECS, build_trajectory

NODE_NAME = 'ac_trajectory'
DIAGNOSTICS_STATUS = 'ac_trajectory: reference'
PLANT_TOPICS = (CLOCK_TOPIC, JOINT_STATES_TOPIC, PLANT_INFO_TOPIC)  # one publisher each per plant
INVALID = 'invalid'
REFUSAL_CAUSES = (INVALID,) + TIMELINE_CAUSES + (SECOND_PLANT,)
GRAPH_CHECK_SEC = 0.25  # how often the plant topics' publishers are looked up besides match events
REPORT_PERIOD_SEC = 1.0

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


class TrajectoryNode(Node):
    """/clock in, /ac/reference out."""

    def __init__(self, **kwargs):
        kwargs['parameter_overrides'] = list(kwargs.get('parameter_overrides', [])) + [
            Parameter('use_sim_time', value=True)]
        super().__init__(NODE_NAME, **kwargs)
        try:
            self._trajectory = build_trajectory(declare_parameters(self, TRAJECTORY_SPECS))
        except (ParameterValueError, ValueError) as exc:
            raise StartupError(str(exc)) from None
        self._timeline = Timeline()
        self._held: Optional[ClockMsg] = None  # the newest tick, while the plant info is awaited
        self.answered = 0
        self.refused: Dict[str, int] = {c: 0 for c in REFUSAL_CAUSES}
        self._refused_since_report = 0
        self._last_refusal = ''
        self.second_plant: Optional[str] = None
        self.realtime_inputs = False
        self._pub = self.create_publisher(JointTrajectory, REFERENCE_TOPIC, LOOP_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, fresh(DIAGNOSTICS_QOS),
                                               qos_overriding_options=STREAM_QOS_OVERRIDES)
        self._sub = None
        self._subscribe_clock(LOOP_INPUT_QOS)
        # A new plant shows itself here first: look at the graph at once.  (Not on the /clock
        # subscription: it is replaced in realtime, and the EventsExecutor fails on the event
        # handler of a destroyed subscription.)
        self._info_sub = self.create_subscription(
            DiagnosticArray, PLANT_INFO_TOPIC, self._on_plant_info, PLANT_INFO_QOS,
            event_callbacks=SubscriptionEventCallbacks(matched=lambda _status: self._check_plants()))
        steady = Clock(clock_type=ClockType.STEADY_TIME)  # sim time stops with the loop
        self.create_timer(GRAPH_CHECK_SEC, self._check_plants, clock=steady)
        self.create_timer(REPORT_PERIOD_SEC, self._publish_diagnostics, clock=steady)

    def _subscribe_clock(self, qos) -> None:
        if self._sub is not None:
            self.destroy_subscription(self._sub)
        self._sub = self.create_subscription(ClockMsg, CLOCK_TOPIC, self._on_clock, qos)

    # --- ticks ------------------------------------------------------------------------------

    def _on_clock(self, msg: ClockMsg) -> None:
        stamp_ns = stamp_to_ns(msg.clock)
        if self.second_plant is not None:
            self._refuse(SECOND_PLANT, f'tick {stamp_ns} ns: {self.second_plant}')
            return
        verdict = self._timeline.admit(stamp_ns, 'clock')
        if not verdict.accepted:
            self._refuse(verdict.cause, verdict.why)
            return
        if verdict.reanchored:
            self.get_logger().warning(f'following the plant\'s timeline at {stamp_ns} ns again')
        if self._timeline.info is None and self._info_sub.get_publisher_count() > 0:
            self._held = msg  # the plant info is on its way: answer the newest tick then
            return
        self._answer(msg, stamp_ns)

    def _answer(self, msg: ClockMsg, stamp_ns: int) -> None:
        self._timeline.advance(stamp_ns)
        self.answered += 1
        sample = self._trajectory.sample(stamp_seconds(stamp_ns))
        point = JointTrajectoryPoint()
        point.positions = list(sample.position)
        point.velocities = list(sample.velocity)
        point.accelerations = list(sample.acceleration)
        out = JointTrajectory()
        out.header.stamp = msg.clock
        out.joint_names = list(JOINT_NAMES)
        out.points = [point]
        self._pub.publish(out)

    def _refuse(self, cause: str, why: str) -> None:
        self.refused[cause] += 1
        self._refused_since_report += 1
        self._last_refusal = why
        self.get_logger().warning(f'refused {why}', throttle_duration_sec=1.0)

    # --- the plant: its info, a second one --------------------------------------------------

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
        self.get_logger().info(f'following the plant\'s timeline: {info.mode}, dt = {info.dt_ns} ns')
        if info.mode == 'realtime' and not self.realtime_inputs:
            self.realtime_inputs = True
            self._subscribe_clock(REALTIME_INPUT_QOS)
            # A shorter history, so that no late or slow observer can stall the trajectory
            # (depth is not matched between peers: the subscribed ones match the new one).
            qos = fresh(LOOP_QOS)
            qos.depth = REALTIME_STREAM_DEPTH
            self.destroy_publisher(self._pub)
            self._pub = self.create_publisher(JointTrajectory, REFERENCE_TOPIC, qos)
        held, self._held = self._held, None
        if held is not None and self._timeline.refusal(stamp_to_ns(held.clock)) is None:
            self._answer(held, stamp_to_ns(held.clock))

    def _check_plants(self) -> None:
        """Refuse ticks while more than one endpoint publishes a plant topic."""
        if not self.context.ok():
            return
        why = second_plant({topic: [(i.node_namespace, i.node_name, i.endpoint_gid)
                                    for i in self.get_publishers_info_by_topic(topic)] for topic in PLANT_TOPICS})
        if why == self.second_plant:
            return
        self.second_plant = why
        if why is not None:
            self.get_logger().error(f'{why}; ticks are refused until one remains')
        else:
            self.get_logger().info('one plant on the domain again: ticks are answered')
        self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        if not self.context.ok():
            return
        if self.second_plant is not None:
            level, message = ERROR, f'{self.second_plant}; ticks are refused until one remains'
        elif self._refused_since_report:
            level, message = WARN, f'{self._refused_since_report} ticks refused; last: {self._last_refusal}'
        else:
            level, message = OK, f'{self.answered} ticks answered'
        info = self._timeline.info
        values = [('answered', str(self.answered)), ('refused_since_report', str(self._refused_since_report)),
                  ('last_refusal', self._last_refusal), ('reanchors', str(self._timeline.reanchors)),
                  ('mode', info.mode if info is not None else 'unknown'), ('second_plant', self.second_plant or '')]
        values += [(f'refused_{cause}', str(n)) for cause, n in self.refused.items()]
        status = DiagnosticStatus(level=level, name=DIAGNOSTICS_STATUS, message=message, hardware_id='crane',
                                  values=[KeyValue(key=k, value=v) for k, v in values])
        msg = DiagnosticArray(status=[status])
        ns_to_stamp(self._timeline.anchor or 0, msg.header.stamp)
        self._diag_pub.publish(msg)
        self._refused_since_report = 0


def main(args=None) -> int:
    return run_node(TrajectoryNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
