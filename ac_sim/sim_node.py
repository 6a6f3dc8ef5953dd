"""`ac_sim`: the crane plant node, owner of simulation time (/clock).

It wires topics, parameters and timers to `ac_sim.supervisor.PlantSupervisor` (what to do)
and translates messages; `docs/design.md` describes the lockstep and real-time protocols.
"""

from __future__ import annotations

if __name__ == '__main__':  # `python -m`: a signal while the imports load only sets the flag
    from ac_common.stop_flag import STOP as _EARLY_STOP

    _EARLY_STOP.install()

import gc
import time
from operator import attrgetter
from typing import Dict, List, Optional, Tuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ac_common.crane_model import TRUTH_KEYS, TRUTH_STATE_KEYS
from ac_common.interface import (
    CLOCK_TOPIC,
    DIAGNOSTICS_TOPIC,
    EFFORT_COMMAND_TOPIC,
    JOINT_NAMES,
    JOINT_STATES_TOPIC,
    PEER_COMMAND_TOPICS,
    PLANT_INFO_STATUS,
    PLANT_INFO_TOPIC,
    PLANT_TRUTH_PARAMETERS_TOPIC,
    PLANT_TRUTH_TOPIC,
    STAMP_FIELDS,
    STEP_TOPICS,
    stamp_fields,
)
from ac_common.parameter_spec import ParameterValueError, typed
from ac_common.realtime_setup import fine_timer_slack
from ac_common.stamps import ns_to_stamp, stamp_to_ns, step_count
from ac_common.stop_flag import STOP, exit_now
from ac_common.timeline import PlantInfo, period_steps
from ac_ros.diagnostics import diagnostic_array
from ac_ros.graph import publishing_nodes, unobserved_topics
from ac_ros.node_runner import OBSERVED_FINISH_SEC, run_node, wait_for_acks
from ac_ros.parameters import (
    StartupError,
    declare_parameters,
    user_overrides,
    with_sim_time_default,
)
from ac_ros.qos import (
    DIAGNOSTICS_QOS,
    LOOP_QOS,
    PLANT_INFO_QOS,
    REALTIME_STREAM_DEPTH,
    fresh,
    step_input_qos,
)
from ac_ros.streams import ViewStream, named_array, stream_publisher
from ac_sim.drivers import REPORT_PERIOD_NS, Housekeeping, PlantStepper, RealtimeLoop
from ac_sim.observer_wait import ObserverWait
from ac_sim.parameters import SIM_SPECS, SimParameters, build_options, build_plant
from ac_sim.plant_report import Report
from ac_sim.ros2_control_node import StandInSide
from ac_sim.supervisor import STALL_RESEND_NS, Decision, LogLine, PlantSupervisor, StateSample

NODE_NAME = 'ac_sim'
DIAGNOSTICS_STATUS = 'ac_sim: plant'
GRAPH_CHECK_SEC = 0.1  # how often the command publishers are looked up besides match events
PLANT_TOPICS = (CLOCK_TOPIC, JOINT_STATES_TOPIC, PLANT_INFO_TOPIC)  # one publisher each per plant


def _delegated(path: str) -> property:
    """A read-only property of the node that reads `self.supervisor.<path>`."""
    get = attrgetter(path)
    return property(lambda self: get(self.supervisor))


class _Graph:
    """The supervisor's view of the ROS graph (`ac_sim.supervisor.PlantGraph`)."""

    def __init__(self, node: Node, command_sub):
        self._node, self._command_sub = node, command_sub

    def command_publisher_count(self) -> int:
        return self._command_sub.get_publisher_count()

    def command_publishers(self) -> List[Tuple[str, str]]:
        infos = self._node.get_publishers_info_by_topic(self._command_sub.topic_name)
        return [(i.node_namespace, i.node_name) for i in infos]

    def plant_publishers(self) -> Dict[str, list]:
        return {
            topic: [
                (i.node_namespace, i.node_name, i.endpoint_gid)
                for i in self._node.get_publishers_info_by_topic(topic)
            ]
            for topic in PLANT_TOPICS
        }


class CraneSimNode(Node):
    """Publishes /clock, /joint_states and /diagnostics; integrates one step per command or dt."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **with_sim_time_default(NODE_NAME, kwargs))
        values = declare_parameters(self, SIM_SPECS, user_overrides(NODE_NAME, kwargs))
        params = typed(SimParameters, values)
        try:
            plant, options = build_plant(params), build_options(params)
        except ParameterValueError as exc:
            raise StartupError(str(exc)) from None
        final_step = step_count(params.duration, plant.dt_ns)
        if final_step < 1:
            raise StartupError(
                f"parameter 'duration' = {params.duration!r} is shorter than one "
                f"step (dt = {params.dt!r} s)"
            )
        self._params = params
        # What is published per state (`_publish_state`): reused messages, /clock's period.
        self._state_msg = JointState(name=list(JOINT_NAMES))
        self._clock_msg = ClockMsg()
        self._truth_msg = JointState(name=list(JOINT_NAMES))
        self._truth_parameters_msg = named_array(STAMP_FIELDS + TRUTH_KEYS)
        self._clock_period_ns = params.clock_period_steps * plant.dt_ns
        self._final_ns = final_step * plant.dt_ns
        self._last_state_ns: Optional[int] = None
        self._observers = ObserverWait(params.wait_for_observers, params.observer_wait_timeout)
        self._create_publishers(options.mode == 'realtime')
        self._publish_info(params, plant.dt_ns, final_step, options.command_timeout_ns)
        self.standin: Optional[StandInSide] = None  # ros2_control: commands, /joint_states
        self._command_sub = self._create_command_input(params, options.mode == 'realtime')
        self.supervisor = PlantSupervisor(
            PlantStepper(plant, options),
            final_step,
            _Graph(self, self._command_sub),
            time.monotonic_ns(),
        )
        self.supervisor.command_topic = self._command_sub.topic_name
        self._create_timers()
        self._housekeeping: Optional[Housekeeping] = None  # the loop runs the periodic work
        self._step_timer = None  # realtime steps when the node is spun by others
        self._own_loop = False  # realtime steps in spin_slice (run_node's loop)
        self._realtime_loop = RealtimeLoop()
        self.get_logger().info(
            f'{options.mode}: waiting for a controller on {JOINT_STATES_TOPIC} and '
            f'{self._command_sub.topic_name}; then {final_step} steps of {plant.dt_ns} ns'
        )

    def _create_command_input(self, params: SimParameters, realtime: bool):
        """The effort input: ros2_control's stand-in, or a subscription to /ac/effort_command.

        A new publisher on it has the graph looked at at once.
        """
        if params.command_interface == 'ros2_control':
            self.standin = StandInSide(self, params, lambda: self._check_graph())
            return self.standin.command_sub
        return self.create_subscription(
            JointState,
            EFFORT_COMMAND_TOPIC,
            self._on_command,
            step_input_qos(realtime),
            event_callbacks=SubscriptionEventCallbacks(matched=lambda _s: self._check_graph()),
        )

    def _create_timers(self) -> None:
        # Sim time does not run before the first /clock, so peers are polled on the wall clock.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._start_timer = self.create_timer(0.02, self._try_start, clock=steady)
        # While the realtime loop of its own steps, it runs these right after a step instead.
        self._periodic = [
            (self.create_timer(period, callback, clock=steady), callback)
            for period, callback in (
                (STALL_RESEND_NS / 2e9, self._resend_if_stalled),
                (GRAPH_CHECK_SEC, self._check_graph),
                (REPORT_PERIOD_NS / 1e9, self._on_report_timer),
            )
        ]

    def _create_publishers(self, realtime: bool) -> None:
        # A peer that matches while the loop waits (a late trajectory node, a restarted
        # controller) subscribes to live samples only: it is sent the pending state anew.
        resend = PublisherEventCallbacks(matched=self._on_subscriber_matched)
        loop_qos = fresh(LOOP_QOS)
        if realtime:  # a shorter history, so that no late or slow observer stalls the plant
            loop_qos.depth = REALTIME_STREAM_DEPTH
        self._clock_pub = self.create_publisher(
            ClockMsg, CLOCK_TOPIC, loop_qos, event_callbacks=resend
        )
        self._state_pub = self.create_publisher(
            JointState, JOINT_STATES_TOPIC, fresh(loop_qos), event_callbacks=resend
        )
        # Out-of-loop streams: a params file may change their QoS (qos_overrides.<topic>...).
        self._truth_pub = stream_publisher(self, JointState, PLANT_TRUTH_TOPIC, loop_qos)
        self._truth_parameters_pub = stream_publisher(
            self, Float64MultiArray, PLANT_TRUTH_PARAMETERS_TOPIC, loop_qos
        )
        self._diag_pub = stream_publisher(
            self, DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS
        )
        self._info_pub = self.create_publisher(DiagnosticArray, PLANT_INFO_TOPIC, PLANT_INFO_QOS)
        # The view stream: what the viewers draw, decimated (`ac_ros.streams.ViewStream`).
        self._state_view = ViewStream(self, JointState, JOINT_STATES_TOPIC)
        self._truth_view = ViewStream(self, JointState, PLANT_TRUTH_TOPIC)
        self._truth_parameters_view = ViewStream(
            self, Float64MultiArray, PLANT_TRUTH_PARAMETERS_TOPIC
        )

    def _publish_info(
        self, p: SimParameters, dt_ns: int, final_step: int, timeout_ns: int
    ) -> None:
        """Once, latched: what the peers need to follow this plant's timeline."""
        info = PlantInfo(
            dt_ns,
            final_step,
            p.mode,
            timeout_ns,
            clock_period_steps=p.clock_period_steps,
            view_period_steps=period_steps(p.view_rate_hz, dt_ns) if p.view_rate_hz > 0 else 0,
            description=(
                ('duration', repr(p.duration)),
                ('uncertainty_profile', p.uncertainty_profile),
                ('initial_position_deg', repr(list(p.initial_position_deg))),
                ('initial_velocity_deg_per_s', repr(list(p.initial_velocity_deg_per_s))),
            ),
        )
        self._info_pub.publish(  # stamped t_0
            diagnostic_array(0, DiagnosticStatus.OK[0], PLANT_INFO_STATUS, p.mode, info.values())
        )
        self._state_view.follow(info)
        self._truth_view.follow(info)
        self._truth_parameters_view.follow(info)

    # --- what the tests and tools read --------------------------------------------------

    @property
    def _plant(self):
        return self.supervisor.plant

    @property
    def step_index(self) -> int:
        return self.supervisor.plant.step_index

    @property
    def realtime(self) -> bool:
        return self.supervisor.realtime

    @property
    def finished(self) -> bool:
        return self.supervisor.finished

    # The supervisor's reasons and counters, read as the node's (sim.conflict, ...).
    diverged = _delegated('diverged')
    failure = _delegated('failure')
    conflict = _delegated('conflict')
    second_plant = _delegated('second_plant')
    watchdog_engaged = _delegated('watchdog_engaged')
    dropped_steps = _delegated('schedule.dropped_steps')
    overruns = _delegated('schedule.overruns')
    rejected_commands = _delegated('counters.rejected_commands')
    rejected_by_reason = _delegated('counters.rejected_by_reason')
    resent_states = _delegated('counters.resent_states')
    repeated_commands = _delegated('counters.repeated_commands')
    watchdog_engagements = _delegated('counters.watchdog_engagements')
    safe_effort_steps = _delegated('counters.safe_effort_steps')
    saturated_steps = _delegated('counters.saturated_steps')
    second_plant_episodes = _delegated('counters.second_plant_episodes')

    # --- events to the supervisor ---------------------------------------------------------

    def _try_start(self) -> None:
        matched = (
            self._state_pub.get_subscription_count() >= 1
            and self._command_sub.get_publisher_count() >= 1
            and self._observed()
        )
        self._carry_out(self.supervisor.try_start(matched, time.monotonic_ns()))
        if self.supervisor.started and self._start_timer is not None:
            self.destroy_timer(self._start_timer)
            self._start_timer = None

    def _observed(self) -> bool:
        """The awaited observers are matched on every per-step topic, or waited for enough."""
        if self._observers.done:
            return True
        loop = [(self.get_namespace(), self.get_name())]
        loop += publishing_nodes(self, PEER_COMMAND_TOPICS)
        missing = unobserved_topics(self, STEP_TOPICS, self._observers.count, loop)
        warning = self._observers.update(missing, time.monotonic())
        news = self._observers.take_news()
        if news:
            self.get_logger().info(news)
        if warning:
            self.get_logger().warning(warning)
        return self._observers.done

    def _on_subscriber_matched(self, status) -> None:
        if status.current_count_change > 0:
            self.supervisor.on_subscriber_matched()

    def _resend_if_stalled(self) -> None:
        self._carry_out(self.supervisor.resend_if_stalled(time.monotonic_ns()))

    def _check_graph(self) -> None:
        if self.context.ok():
            self._carry_out(self.supervisor.check_graph(time.monotonic_ns()))

    def _on_command(self, msg: JointState) -> None:
        self._carry_out(
            self.supervisor.on_command(
                stamp_to_ns(msg.header.stamp),
                msg.name,
                msg.effort,
                msg.position,
                msg.velocity,
                time.monotonic_ns(),
            )
        )

    def _realtime_tick(self) -> None:
        self._carry_out(self.supervisor.realtime_tick(time.monotonic_ns))

    # --- the realtime loop of its own -----------------------------------------------------

    def spin_slice(self, executor, timeout_sec: float) -> None:
        """One pass of the node's loop (`run_node` calls it): spin_once, or a realtime step.

        While the plant steps on the wall clock, each step is taken when it is due on the
        steady clock: the loop sleeps in spin_once to just short of the deadline, polls,
        then waits out the last stretch (`drivers.RealtimeLoop`).  An rclpy timer would
        fire up to a period late, and steps would come in catch-up pairs.  A node spun by
        someone else's executor steps on that timer instead.
        """
        if not self._own_loop:
            self._take_over_stepping()
        due = self._next_due_ns()
        self._hand_periodic_work(due is not None)
        if due is None:
            executor.spin_once(timeout_sec=timeout_sec)
            return
        self._realtime_loop.pass_once(
            time.monotonic_ns,
            due,
            lambda wait_sec: executor.spin_once(timeout_sec=min(wait_sec, timeout_sec)),
            self._step_then_periodic_work,
        )

    def _take_over_stepping(self) -> None:
        self._own_loop = True
        if self._step_timer is not None:
            self.destroy_timer(self._step_timer)
            self._step_timer = None
        if not self.supervisor.realtime:
            return
        # A full collection scans every object the process made at start-up: 30 ms at a
        # random step.  Frozen, they are left out, and collections stay short.
        gc.collect()
        gc.freeze()
        # This thread's timed waits: on time, not up to 50 µs late.
        problem = fine_timer_slack()
        if problem is not None:
            self.get_logger().warning(f'realtime waits may wake late: timer slack: {problem}')

    def _hand_periodic_work(self, to_loop: bool) -> None:
        """The periodic callbacks go to the loop while it steps, back to their timers after."""
        if to_loop == (self._housekeeping is not None):
            return
        for timer, _ in self._periodic:
            if to_loop:
                timer.cancel()
            else:
                timer.reset()
        periods = [timer.timer_period_ns for timer, _ in self._periodic]
        self._housekeeping = Housekeeping(periods, time.monotonic_ns()) if to_loop else None
        if not to_loop:
            gc.unfreeze()  # the run is over: what was frozen at the start may be collected

    def _step_then_periodic_work(self) -> None:
        self._realtime_tick()
        if self._housekeeping is None:
            return
        task = self._housekeeping.take_due(time.monotonic_ns())
        if task is not None:
            self._periodic[task][1]()

    def _next_due_ns(self) -> Optional[int]:
        """When the next realtime step is due; None while the plant does not step on the clock."""
        sup = self.supervisor
        if not sup.wall_clock or sup.finished:
            return None
        return sup.schedule.next_due_ns(sup.plant.step_index)

    def _on_report_timer(self) -> None:
        self._carry_out(self.supervisor.report_timer(time.monotonic_ns()))

    # --- decisions to ROS -----------------------------------------------------------------

    def _carry_out(self, decision: Decision) -> None:
        for line in decision.logs:
            self._log(line)
        if decision.start_wall_clock and self._step_timer is None and not self._own_loop:
            self._step_timer = self.create_timer(
                self.supervisor.plant.dt,
                self._realtime_tick,
                clock=Clock(clock_type=ClockType.STEADY_TIME),
            )
        for output in decision.outputs:
            if isinstance(output, StateSample):
                self._publish_state(output)
            elif self.context.ok():
                self._publish_report(output)
        if decision.stop_wall_clock and self._step_timer is not None:
            self._step_timer.cancel()

    def _log(self, line: LogLine) -> None:
        # rclpy keys a call site to one severity and one throttle: one site each.
        logger, text = self.get_logger(), line.text
        if line.throttle == 'rejection':
            logger.warning(text, throttle_duration_sec=1.0)
        elif line.throttle:
            logger.warning(text, throttle_duration_sec=1.0)
        elif line.severity == 'info':
            logger.info(text)
        elif line.severity == 'warning':
            logger.warning(text)
        elif line.severity == 'error':
            logger.error(text)
        else:
            logger.fatal(text)

    def _publish_state(self, sample: StateSample) -> None:
        # The state first: the controller holds its reference already, so this is the
        # loop's critical path.  The messages are reused: publish() serialises at once.
        msg = self._state_msg
        ns_to_stamp(sample.stamp_ns, msg.header.stamp)
        if self.standin is not None:
            self.standin.fill(msg, sample)  # joint_state_broadcaster's layout
        else:
            msg.position = sample.position
            msg.velocity = sample.velocity
            msg.effort = sample.effort
        self._state_pub.publish(msg)
        if self._clock_due(sample.stamp_ns):
            ns_to_stamp(sample.stamp_ns, self._clock_msg.clock)
            self._clock_pub.publish(self._clock_msg)
        self._publish_truth(sample.stamp_ns, msg.header.stamp, sample.effort, sample.truth)
        if self._state_view.due(sample.stamp_ns):  # the three streams share the view's stamps
            self._state_view.publisher.publish(msg)
            self._truth_view.publisher.publish(self._truth_msg)
            self._truth_parameters_view.publisher.publish(self._truth_parameters_msg)

    def _clock_due(self, stamp_ns: int) -> bool:
        """/clock every clock_period_steps, for the last state, and for a state sent again.

        A state sent again is the loop waiting on it: its tick lets a restarted trajectory
        find the timeline, and a trajectory seeing the same tick twice sends its references
        again.
        """
        again, self._last_state_ns = stamp_ns == self._last_state_ns, stamp_ns
        return again or stamp_ns % self._clock_period_ns == 0 or stamp_ns >= self._final_ns

    def _publish_truth(self, stamp_ns: int, stamp, effort, truth) -> None:
        """/ac/plant_truth (the true q, q̇, and the applied effort) and its parameters."""
        values = dict(truth)
        msg = self._truth_msg
        msg.header.stamp = stamp
        msg.position = [values[k] for k in TRUTH_STATE_KEYS[:2]]
        msg.velocity = [values[k] for k in TRUTH_STATE_KEYS[2:]]
        msg.effort = effort
        self._truth_pub.publish(msg)
        parameters = self._truth_parameters_msg
        parameters.data = [*stamp_fields(stamp_ns), *(values[k] for k in TRUTH_KEYS)]
        self._truth_parameters_pub.publish(parameters)

    def _publish_report(self, report: Report) -> None:
        self._diag_pub.publish(
            diagnostic_array(
                report.stamp_ns, report.level, DIAGNOSTICS_STATUS, report.message, report.values
            )
        )

    def finish(self, timeout_sec: float = 2.0) -> bool:
        """Wait until reliable peers acknowledged the last samples (capped); whether they did.

        The wait ends with the last acknowledgement; awaited observers (a recorder) get up to
        OBSERVED_FINISH_SEC when no signal asked the plant to stop.
        """
        if self._observers.count and STOP.first_at is None:
            timeout_sec = max(timeout_sec, OBSERVED_FINISH_SEC)  # no signal: nobody is waiting
        return wait_for_acks(self._finish_publishers(), timeout_sec, self.context)

    def _finish_publishers(self) -> list:
        views = (self._state_view, self._truth_view, self._truth_parameters_view)
        own = [self._clock_pub, self._state_pub, self._truth_pub, self._truth_parameters_pub]
        return own + [view.publisher for view in views]


def main(args: Optional[list] = None) -> int:
    return run_node(
        CraneSimNode,
        args,
        done=lambda node: node.finished,
        failed=lambda node: node.failure is not None,
    )


if __name__ == '__main__':
    exit_now(main())
