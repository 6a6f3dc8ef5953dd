"""`ac_sim`: the crane plant, owner of simulation time.

Lockstep protocol (issue #2), `mode:=lockstep`, the default:
- once a controller is matched (a subscriber on /joint_states and a publisher on
  /ac/effort_command), publish /clock and /joint_states for t_0;
- on the command stamped t_k (the stamp of the state it answers), integrate one RK4 step
  with that effort held and publish /clock and /joint_states for t_{k+1};
- after t_N = duration, stop.

Real-time mode (issue #5), `mode:=realtime`: the start is the lockstep one (state 0 waits,
re-sent to late peers, for its command, so a run does not begin with peers still being
discovered); t0 is that command's arrival, and step k → k+1 runs at the wall time
t0 + (k+1)·dt of a steady clock (scheduled from t0, so timer drift does not
accumulate; late ticks catch up, and a lag beyond MAX_CATCH_UP steps is dropped and counted
as an overrun).  The latest accepted command is held (zero-order hold); a command may answer
any recent state (rule in `plant_guard`).  Sim time is still k·dt, so /clock follows the
wall clock.  Command watchdog: with no fresh command for `command_timeout` the plant applies
the safe effort Gᴺ(q) − D q̇ (`plant_guard.safe_effort`) and reports ERROR on /diagnostics;
the next fresh command resumes control and the report goes back to OK.

In both modes:
- the applied torque is clipped to ±effort_limit, and JointState.effort carries the applied
  (clipped) torque over the step that led to the state (zero in the first state);
- a configured disturbance torque is added inside the integration; it is an external
  torque and is NOT in JointState.effort (`plant_guard.Disturbance`);
- commands are rejected, never integrated, when non-finite, not matched by joint name, of
  the wrong length or with a stamp the mode's rule refuses; each reason is counted on
  /diagnostics;
- several controllers: when nodes with different names publish on /ac/effort_command, or a
  command answers a stamp already answered, the plant reports ERROR naming the publishers
  and refuses every command until one remains (lockstep: it waits; realtime: safe effort).
  A stamp is applied at most once.  rclpy's EventsExecutor hands over no publisher gid,
  so a command cannot be traced to its node: when the conflict ends in lockstep the one
  command refused for the pending stamp is applied; if different ones were refused, none
  is, and the plant waits (restart the remaining controller; it is then sent the pending
  state).
- a second plant (`ac_common.timeline.second_plant`: another live publisher endpoint on
  /clock, /joint_states or /ac/plant_info, told apart by GID, since two plants are both
  `/ac_sim`): the plant reports ERROR naming the publishers' nodes and GIDs and pauses (no
  new state, no step, no "run complete") until the extra endpoints are gone.  A command
  for the pending state that arrives meanwhile is kept (lockstep) and applied when the
  pause ends if it is the only one; otherwise the pending state is sent again.  A command
  that carries the state it answers (position, velocity) is applied only to that state,
  so a command computed from another plant's state is never applied (`other_state`);
- /diagnostics (status 'ac_sim: plant'): once per wall second in realtime, once per
  simulated second in lockstep (and once per wall second while the loop waits), and at
  once when the watchdog or a controller conflict changes the level.

Every loop topic is reliable, transient local and deep, so observers (a recorder) get the
whole run even when they match late (realtime keeps REALTIME_STREAM_DEPTH samples: a deeper
history lets a late, slow observer stall the publisher).  The loop's own nodes subscribe to live samples only,
and in lockstep the plant sends the pending state again when a subscriber matched while the
loop has been waiting for STALL_RESEND_SEC (and anyway every STALL_REPEAT_SEC of waiting:
a link between two peers may match after the pending tick went out), so a late or restarted
peer answers exactly the pending step: no start order deadlocks, and no history is answered
twice.
/ac/plant_truth carries, per state, the true parameters and true M(q) (what only the
plant knows; analysis needs them for Assumption 1's W, Eqs. 24–27).  /ac/plant_info, sent
once and latched, tells the peers dt, the last stamp, the mode and command_timeout, so they
can follow the plant's timeline (`ac_common.timeline`).
"""

from __future__ import annotations

import math
import time
from typing import Dict, List, Optional, Tuple

from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from ac_common.interface import (CLOCK_TOPIC, DIAGNOSTICS_TOPIC, EFFORT_COMMAND_TOPIC, JOINT_NAMES,
                                 JOINT_STATES_TOPIC, PLANT_INFO_STATUS, PLANT_INFO_TOPIC, PLANT_TRUTH_STATUS,
                                 PLANT_TRUTH_TOPIC)
from ac_common.parameter_spec import ParameterValueError
from ac_common.ros import (DIAGNOSTICS_QOS, LOOP_INPUT_QOS, LOOP_QOS, PLANT_INFO_QOS,
                           REALTIME_STREAM_DEPTH, STREAM_QOS_OVERRIDES, StartupError,
                           declare_parameters, fresh, run_node)
from ac_common.stamps import ns_to_stamp, stamp_to_ns
from ac_common.timeline import PlantInfo, second_plant
from ac_common.stamps import step_count
from ac_common.types import Vector2
from ac_sim.parameters import SIM_SPECS, build_options, build_plant
from ac_sim.plant_guard import (REJECT_ANSWERED, REJECT_CATEGORIES, REJECT_CONFLICT, REJECT_OTHER_STATE,
                                REJECT_SECOND_PLANT, UNKNOWN_NODE_NAME, CommandError, add, controller_conflict,
                                lockstep_stamp_rule, parse_answered_state, parse_effort, realtime_stamp_rule,
                                safe_effort, saturate, window_stats)

NODE_NAME = 'ac_sim'
DIAGNOSTICS_STATUS = 'ac_sim: plant'
PROGRESS_PERIOD_NS = 5_000_000_000  # a progress line every 5 simulated seconds
STALL_RESEND_SEC = 0.25  # wall time the loop waits before a newly matched peer is sent the pending state
STALL_REPEAT_SEC = 2.0  # wall time after which the pending state is sent again anyway
REPORT_PERIOD_NS = 1_000_000_000  # /diagnostics period (wall in realtime, simulated in lockstep)
GRAPH_CHECK_SEC = 0.1  # how often the command publishers are looked up besides match events
MAX_CATCH_UP = 50  # realtime: steps run at once after a late tick; more lag is dropped (overrun)
PLANT_TOPICS = (CLOCK_TOPIC, JOINT_STATES_TOPIC, PLANT_INFO_TOPIC)  # one publisher each per plant

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def _fq(namespace: str, name: str) -> str:
    if name == UNKNOWN_NODE_NAME:
        return '(a node not yet known)'
    return namespace.rstrip('/') + '/' + name


class CraneSimNode(Node):
    """Publishes /clock, /joint_states and /diagnostics; integrates one step per command or per dt."""

    def __init__(self, **kwargs):
        kwargs.setdefault('parameter_overrides', [])
        kwargs['parameter_overrides'] = list(kwargs['parameter_overrides']) + [
            Parameter('use_sim_time', value=True)]
        super().__init__(NODE_NAME, **kwargs)
        values = declare_parameters(self, SIM_SPECS)
        try:
            self._plant = build_plant(values)
            self._opts = build_options(values)
        except ParameterValueError as exc:
            raise StartupError(str(exc)) from None
        self._profile_name = values['uncertainty_profile']
        self._final_step = step_count(values['duration'], self._plant.dt_ns)
        if self._final_step < 1:
            raise StartupError(f"parameter 'duration' = {values['duration']!r} is shorter than one step "
                               f"(dt = {values['dt']!r} s)")
        self.realtime = self._opts.mode == 'realtime'
        steady = Clock(clock_type=ClockType.STEADY_TIME)

        # A peer that matches while the loop waits (a late trajectory node, a restarted
        # controller) subscribes to live samples only: send it the pending state anew.
        resend = PublisherEventCallbacks(matched=self._on_subscriber_matched)
        # Realtime: a shorter history, so that no late or slow observer can stall the plant.
        loop_qos = fresh(LOOP_QOS)
        if self.realtime:
            loop_qos.depth = REALTIME_STREAM_DEPTH
        self._clock_pub = self.create_publisher(ClockMsg, CLOCK_TOPIC, loop_qos, event_callbacks=resend)
        self._state_pub = self.create_publisher(JointState, JOINT_STATES_TOPIC, fresh(loop_qos),
                                                event_callbacks=resend)
        # Out-of-loop streams: a params file may change their QoS (qos_overrides.<topic>...).
        self._truth_pub = self.create_publisher(DiagnosticArray, PLANT_TRUTH_TOPIC, fresh(loop_qos),
                                                qos_overriding_options=STREAM_QOS_OVERRIDES)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, fresh(DIAGNOSTICS_QOS),
                                               qos_overriding_options=STREAM_QOS_OVERRIDES)
        self._info_pub = self.create_publisher(DiagnosticArray, PLANT_INFO_TOPIC, PLANT_INFO_QOS)
        self._publish_info(values)
        self._command_sub = self.create_subscription(
            JointState, EFFORT_COMMAND_TOPIC, self._on_command, LOOP_INPUT_QOS,
            event_callbacks=SubscriptionEventCallbacks(matched=lambda _status: self._check_publishers()))

        self._last_effort: Vector2 = (0.0, 0.0)
        self._started = False
        self.finished = False
        self.diverged: Optional[str] = None  # why the run stopped early
        self.resent_states = 0
        self._matched_since_publish = False
        self._published_at = time.monotonic()
        self._pending_stamp: Optional[int] = None  # stamp of the newest state published
        self._pending_since = self._published_at  # when it first went out
        self._published_wall: Dict[int, int] = {}  # stamp → steady ns the state went out
        # stamp → (q1, q2, q̇1, q̇2) published: lockstep the pending state and the one before, realtime
        # those within command_timeout (a command naming its state is checked against them)
        self._published_states: Dict[int, Tuple[float, float, float, float]] = {}

        # commands
        self.rejected_commands = 0
        self.rejected_by_reason: Dict[str, int] = {c: 0 for c in REJECT_CATEGORIES}
        self._last_rejection = ''
        self._held: Optional[Vector2] = None  # realtime: the command held (zero-order hold)
        self._held_at_ns = 0  # steady ns the held command arrived (or the loop started)
        self._newest_accepted_ns: Optional[int] = None
        self._refused_pending: Dict[Vector2, int] = {}  # lockstep: refused during a conflict

        # several controllers
        self._publisher_names: List[str] = []
        self._publisher_count = 0
        self._graph_conflict: Optional[List[str]] = None
        self._traffic_conflict_peak: Optional[int] = None  # publisher count while a duplicate stamp is unresolved
        self.conflict: Optional[str] = None  # why commands are refused, or None

        # a second plant on the domain
        self.second_plant: Optional[str] = None  # why the plant pauses, or None
        self.second_plant_episodes = 0
        self._deferred: Dict[Vector2, int] = {}  # lockstep: commands for the pending stamp kept during a pause

        # watchdog, saturation, timing
        self.watchdog_engaged = False
        self.watchdog_engagements = 0
        self.safe_effort_steps = 0
        self.saturated_steps = 0
        self.overruns = 0
        self.dropped_steps = 0  # realtime: wall-clock steps skipped after an overrun
        self._t0_ns = 0
        self._last_exec_ns: Optional[int] = None
        self._window = self._new_window()
        self._last_report_wall = time.monotonic_ns()
        self._next_report_stamp = REPORT_PERIOD_NS  # lockstep: the next simulated second to report at
        self._ambiguous_pending = False

        # Sim time does not run before the first /clock, so peers are polled on the wall clock.
        self._start_timer = self.create_timer(0.02, self._try_start, clock=steady)
        self._resend_timer = self.create_timer(STALL_RESEND_SEC / 2, self._resend_if_stalled, clock=steady)
        self._graph_timer = self.create_timer(GRAPH_CHECK_SEC, self._check_publishers, clock=steady)
        self._report_timer = self.create_timer(REPORT_PERIOD_NS / 1e9, self._on_report_timer, clock=steady)
        self._step_timer = None
        self.get_logger().info(
            f'{self._opts.mode}: waiting for a controller on {JOINT_STATES_TOPIC} and {EFFORT_COMMAND_TOPIC}; '
            f'then {self._final_step} steps of {self._plant.dt_ns} ns')

    @property
    def step_index(self) -> int:
        return self._plant.step_index

    def _publish_info(self, values) -> None:
        """Once, latched: what the peers need to follow this plant's timeline."""
        info = PlantInfo(self._plant.dt_ns, self._final_step, self._opts.mode, self._opts.command_timeout_ns,
                         description=(('duration', repr(values['duration'])),
                                      ('uncertainty_profile', self._profile_name),
                                      ('initial_position_deg', repr(list(values['initial_position_deg']))),
                                      ('initial_velocity_deg_per_s', repr(list(values['initial_velocity_deg_per_s'])))))
        status = DiagnosticStatus(name=PLANT_INFO_STATUS, hardware_id='crane', message=self._opts.mode,
                                  values=[KeyValue(key=k, value=v) for k, v in info.values()])
        self._info_pub.publish(DiagnosticArray(status=[status]))  # stamped t_0

    # --- start, resend ----------------------------------------------------------------------

    def _try_start(self) -> None:
        if self._state_pub.get_subscription_count() < 1 or self._command_sub.get_publisher_count() < 1:
            return
        self._check_plants()
        if self.second_plant is not None:
            return
        self._start_timer.cancel()
        self.destroy_timer(self._start_timer)
        self._started = True
        self._check_publishers()
        self.get_logger().info(f'controller matched; starting the {self._opts.mode} loop')
        now = time.monotonic_ns()
        self._t0_ns = self._held_at_ns = now
        self._publish_state()

    def _start_wall_clock(self, now: int) -> None:
        """Realtime: the first command (for state 0) arrived; from now on step on the wall clock."""
        self._t0_ns = self._held_at_ns = now
        self._step_timer = self.create_timer(self._plant.dt, self._realtime_tick,
                                             clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info('first command arrived; stepping on the wall clock')

    def _on_subscriber_matched(self, status) -> None:
        if status.current_count_change > 0:
            self._matched_since_publish = True

    def _resend_if_stalled(self) -> None:
        # Lockstep, and realtime before its first command (afterwards states flow anyway).
        # Only a loop that has waited a while is sent the pending state again: after
        # STALL_RESEND_SEC when a subscriber matched since it went out, after
        # STALL_REPEAT_SEC in any case (a peer's own link matched late, e.g. the
        # controller's reference subscription after the tick went out: ac_controller
        # answers a stamp once, so a repeat can never be answered twice).  A normal run
        # never repeats a state.  Not during a controller conflict, so that a newcomer does
        # not answer the pending state as well.
        if not (self._step_timer is None and self._started and not self.finished and self.conflict is None
                and self.second_plant is None):
            return
        waited = time.monotonic() - self._published_at
        if (self._matched_since_publish and waited >= STALL_RESEND_SEC) or waited >= STALL_REPEAT_SEC:
            self.resent_states += 1
            why = 'a peer matched while the loop waited' if self._matched_since_publish else \
                f'no command for {waited:.1f} s'
            self.get_logger().info(f'{why}: sending the state at {self._plant.stamp_ns} ns again')
            self._publish_state()

    # --- commands ----------------------------------------------------------------------------

    def _on_command(self, msg: JointState) -> None:
        try:
            self._handle_command(msg)
        except RCLError:
            if self.context.ok():
                raise
            # SIGINT shut the context down while the step published: the run is over.

    def _handle_command(self, msg: JointState) -> None:
        if not self._started or self.finished:
            return
        now = time.monotonic_ns()
        if self._command_sub.get_publisher_count() != self._publisher_count:
            self._check_publishers()
        stamp = stamp_to_ns(msg.header.stamp)
        try:
            u = parse_effort(msg.name, msg.effort)
            answered = parse_answered_state(msg.name, msg.position, msg.velocity)
        except CommandError as exc:
            self._reject(exc.category, f'command at {stamp} ns: {exc}')
            return
        if answered is not None and stamp in self._published_states and answered != self._published_states[stamp]:
            # Computed from a state this plant did not publish: another plant's.  (A stamp
            # no longer kept is left to the stamp rule: too old, or answered already.)
            self._reject(REJECT_OTHER_STATE, f'command at {stamp} ns answers a state this plant did not publish '
                                             f'(q, q̇ = {list(answered)!r}): another plant\'s')
            return
        if self._step_timer is not None:
            rule = realtime_stamp_rule(stamp, self._plant.stamp_ns, self._newest_accepted_ns,
                                       self._plant.dt_ns, self._opts.command_timeout_ns)
        else:
            rule = lockstep_stamp_rule(stamp, self._plant.stamp_ns)
        if rule is not None:
            category, why = rule
            if category == REJECT_ANSWERED and self._newest_accepted_ns is not None:
                self._raise_traffic_conflict(stamp)
            self._reject(category, why)
            return
        if self.second_plant is not None:
            if self._step_timer is None:
                self._deferred[u] = self._deferred.get(u, 0) + 1
            self._reject(REJECT_SECOND_PLANT, f'command at {stamp} ns held back: {self.second_plant}')
            return
        if self.conflict is not None:
            if self._step_timer is None:
                self._refused_pending[u] = self._refused_pending.get(u, 0) + 1
            self._reject(REJECT_CONFLICT, f'command at {stamp} ns refused: {self.conflict}')
            return
        self._accept(stamp, u, now)

    def _accept(self, stamp: int, u: Vector2, now: int) -> None:
        published = self._published_wall.get(stamp)
        if published is not None:
            self._window['latency'].append((now - published) / 1e3)
        self._window['accepted'] += 1
        self._newest_accepted_ns = stamp
        if self.realtime:
            self._held = u
            self._held_at_ns = now
            if self._step_timer is None:
                self._start_wall_clock(now)
        else:
            self._advance(u)

    def _reject(self, category: str, why: str) -> None:
        self.rejected_commands += 1
        self.rejected_by_reason[category] += 1
        self._window['rejected'] += 1
        self._last_rejection = why
        self.get_logger().warning(f'rejected {why}', throttle_duration_sec=1.0)

    # --- several controllers ---------------------------------------------------------------

    def _check_publishers(self) -> None:
        if not self.context.ok():
            return
        infos = self.get_publishers_info_by_topic(EFFORT_COMMAND_TOPIC)
        self._publisher_count = len(infos)
        self._publisher_names = sorted(_fq(i.node_namespace, i.node_name) for i in infos)
        self._graph_conflict = controller_conflict((i.node_namespace, i.node_name) for i in infos)
        if self._traffic_conflict_peak is not None:
            if self._publisher_count < self._traffic_conflict_peak:
                self._traffic_conflict_peak = None
            else:
                self._traffic_conflict_peak = self._publisher_count
        self._update_conflict()
        self._check_plants()

    def _raise_traffic_conflict(self, stamp: int) -> None:
        self._publisher_count = 0  # look the graph up again now
        self._traffic_conflict_peak = max(1, len(self.get_publishers_info_by_topic(EFFORT_COMMAND_TOPIC)))
        self._check_publishers()
        if self.conflict is None:
            return
        self.get_logger().error(f'a second command for the answered stamp {stamp} ns: {self.conflict}')

    def _update_conflict(self) -> None:
        if self._graph_conflict is not None:
            why = (f'{len(self._graph_conflict)} controllers publish on {EFFORT_COMMAND_TOPIC}: '
                   f'{", ".join(self._graph_conflict)}; commands are refused until one remains')
        elif self._traffic_conflict_peak is not None:
            why = (f'two commands answered one state: more than one controller publishes on '
                   f'{EFFORT_COMMAND_TOPIC} ({", ".join(self._publisher_names) or "publishers unknown"}); '
                   f'commands are refused until one leaves')
        else:
            why = None
        if why == self.conflict:
            return
        was = self.conflict
        self.conflict = why
        if why is not None:
            if was is None:
                self.get_logger().error(why)
                self._refused_pending = {}
        else:
            self.get_logger().info(f'one controller on {EFFORT_COMMAND_TOPIC} again: commands are accepted')
            if self._step_timer is None and self._started and not self.finished:
                self._resume_after_conflict()
        if self._started:
            self._publish_diagnostics()

    def _resume_after_conflict(self) -> None:
        refused, self._refused_pending = self._refused_pending, {}
        if len(refused) == 1:
            (u,) = refused
            self.get_logger().info(f'applying the command refused for the pending stamp {self._plant.stamp_ns} ns')
            self._accept(self._plant.stamp_ns, u, time.monotonic_ns())
        elif len(refused) > 1:
            self._ambiguous_pending = True
            self.get_logger().error(
                f'{len(refused)} different commands for the pending stamp {self._plant.stamp_ns} ns were refused '
                f'during the conflict and cannot be told apart; waiting for a command for it '
                f'(restart the remaining controller)')

    # --- a second plant ----------------------------------------------------------------------

    def _check_plants(self) -> None:
        """Pause while another live endpoint publishes a plant topic (module docstring)."""
        if not self.context.ok():
            return
        why = second_plant({topic: [(i.node_namespace, i.node_name, i.endpoint_gid)
                                    for i in self.get_publishers_info_by_topic(topic)] for topic in PLANT_TOPICS})
        if why == self.second_plant:
            return
        was, self.second_plant = self.second_plant, why
        if why is not None:
            if was is None:
                self.second_plant_episodes += 1
                self._deferred = {}
            self.get_logger().error(f'{why}; this plant pauses until one remains')
        else:
            self.get_logger().info('one plant on the domain again: resuming')
            self._resume_after_second_plant()
        if self._started:
            self._publish_diagnostics()

    def _resume_after_second_plant(self) -> None:
        deferred, self._deferred = self._deferred, {}
        if not self._started or self.finished or self._step_timer is not None or self.conflict is not None:
            return  # not started yet, or realtime steps resume by themselves, or a conflict decides
        if len(deferred) == 1:
            (u,) = deferred
            self.get_logger().info(f'applying the command kept for the pending stamp {self._plant.stamp_ns} ns')
            self._accept(self._plant.stamp_ns, u, time.monotonic_ns())
            return
        if len(deferred) > 1:
            self.get_logger().error(f'{len(deferred)} different commands for the pending stamp '
                                    f'{self._plant.stamp_ns} ns arrived during the pause; none is applied')
        # The controller refused the pending state during the pause (or its answer is
        # ambiguous): send it again.
        self.resent_states += 1
        self._publish_state()

    # --- stepping ----------------------------------------------------------------------------

    def _realtime_tick(self) -> None:
        try:
            self._run_due_steps()
        except RCLError:
            if self.context.ok():
                raise
            # SIGINT shut the context down while the step published: the run is over.

    def _run_due_steps(self) -> None:
        if self.finished or not self.context.ok():
            return
        dt_ns = self._plant.dt_ns
        if self.second_plant is not None:
            # Paused: the schedule moves with the wall clock, so nothing is caught up afterwards.
            self._t0_ns = time.monotonic_ns() - self._plant.step_index * dt_ns
            self._last_exec_ns = None
            return
        ran = 0
        while not self.finished and ran < MAX_CATCH_UP:
            now = time.monotonic_ns()
            due = (now - self._t0_ns) // dt_ns
            if self._plant.step_index >= due:
                return
            scheduled = self._t0_ns + (self._plant.step_index + 1) * dt_ns
            self._window['lateness'].append((now - scheduled) / 1e3)
            if self._last_exec_ns is not None:
                self._window['jitter'].append(abs(now - self._last_exec_ns - dt_ns) / 1e3)
            self._last_exec_ns = now
            self._advance(self._realtime_effort(now))
            ran += 1
        behind = (time.monotonic_ns() - self._t0_ns) // dt_ns - self._plant.step_index
        if behind > 0 and not self.finished:
            self.overruns += 1
            self.dropped_steps += behind
            self._window['overruns'] += 1
            self._t0_ns += behind * dt_ns
            self.get_logger().warning(f'realtime loop fell {behind} steps behind the wall clock; dropped',
                                      throttle_duration_sec=1.0)

    def _realtime_effort(self, now: int) -> Vector2:
        """The held command, or the safe effort when the watchdog (or a conflict) says so."""
        timed_out = now - self._held_at_ns > self._opts.command_timeout_ns
        engaged = timed_out or self.conflict is not None
        if engaged != self.watchdog_engaged:
            self.watchdog_engaged = engaged
            if engaged:
                self.watchdog_engagements += 1
                self.get_logger().error(f'watchdog: {self._watchdog_cause(now)}; applying the safe effort '
                                        f'Gᴺ(q) − D q̇')
            else:
                self.get_logger().info('watchdog released: a fresh command arrived')
            self._publish_diagnostics()
        if engaged or self._held is None:
            self.safe_effort_steps += 1
            s = self._plant.state
            return safe_effort(self._opts.nominal, (s.q1, s.q2), (s.dq1, s.dq2), self._opts.safe_damping)
        return self._held

    def _watchdog_cause(self, now: int) -> str:
        if self.conflict is not None:
            return self.conflict
        age = (now - self._held_at_ns) / 1e9
        what = 'no command since the start' if self._newest_accepted_ns is None else 'no fresh command'
        return (f'{what} for {age:.3f} s (command_timeout {self._opts.command_timeout_ns / 1e9:g} s; '
                f'publishers on {EFFORT_COMMAND_TOPIC}: {", ".join(self._publisher_names) or "none"})')

    def _advance(self, command: Vector2) -> None:
        """Clip, add the disturbance, integrate one step, publish the new state."""
        u, hit = saturate(command, self._opts.effort_limit)
        if hit[0] or hit[1]:
            self.saturated_steps += 1
            self._window['saturated'] += 1
        w = self._opts.disturbance.over_step(self._plant.stamp_ns, self._plant.dt_ns)
        if w is not None:
            self._window['disturbed'] += 1
        previous = self._plant.state
        try:
            self._plant.step(*add(u, w))
            s = self._plant.state
            finite = all(math.isfinite(v) for v in (s.q1, s.q2, s.dq1, s.dq2))
        except (ValueError, ArithmeticError):  # sin/cos of inf, overflow inside a stage
            finite = False
        if not finite:
            # Never publish NaN: the run ends here, with the cause on the log and /diagnostics.
            self._plant.state, self._plant.step_index = previous, self._plant.step_index - 1
            self.diverged = (f'the integration diverged at t = {self._plant.stamp_ns / 1e9:.3f} s '
                             f'under u = {u!r} N·m; the run is stopped')
            self.get_logger().fatal(self.diverged)
            self.finished = True
            self._publish_diagnostics()
            return
        self._last_effort = u
        self._ambiguous_pending = False
        self._publish_state()
        stamp = self._plant.stamp_ns
        if stamp % PROGRESS_PERIOD_NS == 0:
            self.get_logger().info(f'simulated {stamp / 1e9:.1f} s of '
                                   f'{self._final_step * self._plant.dt_ns / 1e9:.1f} s')
        if self._plant.step_index >= self._final_step:
            self.finished = True
            if self._step_timer is not None:
                self._step_timer.cancel()
            self.get_logger().info(f'run complete: {self._final_step + 1} states published')
        if not self.realtime and (stamp >= self._next_report_stamp or self.finished):
            self._next_report_stamp = (stamp // REPORT_PERIOD_NS + 1) * REPORT_PERIOD_NS
            self._publish_diagnostics()

    def _publish_state(self) -> None:
        self._matched_since_publish = False
        self._published_at = time.monotonic()
        stamp_ns = self._plant.stamp_ns
        if stamp_ns != self._pending_stamp:  # a new state, not a resend
            self._pending_stamp, self._pending_since = stamp_ns, self._published_at
        self._refused_pending = {}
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
        now = time.monotonic_ns()
        if self.realtime:
            oldest = stamp_ns - self._opts.command_timeout_ns
            for old in [k for k in self._published_wall if k < oldest]:
                del self._published_wall[old]
                self._published_states.pop(old, None)
        else:
            self._published_wall.clear()
            self._published_states = {k: v for k, v in self._published_states.items()
                                      if k >= stamp_ns - self._plant.dt_ns}  # this state and the one before
        self._published_wall[stamp_ns] = now
        self._published_states[stamp_ns] = (s.q1, s.q2, s.dq1, s.dq2)
        # Off the loop's critical path: the controller already has what it needs.
        truth = DiagnosticStatus(name=PLANT_TRUTH_STATUS, hardware_id='crane',
                                 message=self._profile_name,
                                 values=[KeyValue(key=k, value=repr(v)) for k, v in self._plant.ground_truth()])
        self._truth_pub.publish(DiagnosticArray(header=msg.header, status=[truth]))

    # --- /diagnostics ------------------------------------------------------------------------

    @staticmethod
    def _new_window() -> dict:
        return {'latency': [], 'jitter': [], 'lateness': [], 'accepted': 0, 'rejected': 0,
                'saturated': 0, 'disturbed': 0, 'overruns': 0}

    def _on_report_timer(self) -> None:
        # Realtime: the 1 Hz report.  Lockstep: reports follow simulated seconds; this one
        # only fires when none went out for a wall second (the loop waits or runs slow).
        if self.realtime or time.monotonic_ns() - self._last_report_wall >= 0.999 * REPORT_PERIOD_NS:
            self._publish_diagnostics()

    def _level_and_message(self, now: int) -> Tuple[bytes, str]:
        w = self._window
        if self.second_plant is not None and not self.finished:
            return ERROR, f'{self.second_plant}; this plant pauses until one remains'
        if not self._started:
            return OK, f'waiting for a controller on {JOINT_STATES_TOPIC} and {EFFORT_COMMAND_TOPIC}'
        if self.diverged is not None:
            return ERROR, self.diverged
        if self.conflict is not None:
            return ERROR, self.conflict
        if self.realtime and self.watchdog_engaged and not self.finished:
            return ERROR, f'watchdog: {self._watchdog_cause(now)}; holding the crane with Gᴺ(q) − D q̇'
        waited = time.monotonic() - self._pending_since
        if self._step_timer is None and not self.finished and waited >= REPORT_PERIOD_NS / 1e9:
            extra = (' (different commands were refused for it during a controller conflict; restart the '
                     'controller)' if self._ambiguous_pending else '')
            return WARN, (f'{self._opts.mode} loop waiting {waited:.1f} s for the command answering '
                          f't = {self._plant.stamp_ns / 1e9:.3f} s{extra}; publishers on {EFFORT_COMMAND_TOPIC}: '
                          f'{", ".join(self._publisher_names) or "none"}')
        problems = []
        if w['rejected']:
            problems.append(f'{w["rejected"]} commands rejected; last: {self._last_rejection}')
        if w['saturated']:
            problems.append(f'effort saturated in {w["saturated"]} steps')
        if w['overruns']:
            problems.append(f'{w["overruns"]} overruns of the realtime loop')
        if problems:
            return WARN, '; '.join(problems)
        return OK, 'finished' if self.finished else f'{self._opts.mode} loop running'

    def _publish_diagnostics(self) -> None:
        if not self.context.ok():
            return
        now = time.monotonic_ns()
        w = self._window
        level, message = self._level_and_message(now)
        values = [('mode', self._opts.mode), ('step', str(self._plant.step_index)),
                  ('sim_time', repr(self._plant.stamp_ns / 1e9)),
                  ('commands_accepted', str(w['accepted']))]
        for key, samples in (('command_latency', w['latency']), ('period_jitter', w['jitter']),
                             ('step_lateness', w['lateness'])):
            if key != 'command_latency' and not self.realtime:
                continue
            stats = window_stats(samples)
            for name, value in zip(('mean', 'p99', 'max'), stats or (None, None, None)):
                values.append((f'{key}_{name}_us', 'n/a' if value is None else f'{value:.1f}'))
        values += [('overruns', str(self.overruns)), ('dropped_steps', str(self.dropped_steps)),
                   ('commands_rejected', str(w['rejected'])),
                   ('commands_rejected_total', str(self.rejected_commands))]
        values += [(f'rejected_{c}', str(n)) for c, n in self.rejected_by_reason.items()]
        values += [('last_rejection', self._last_rejection),
                   ('watchdog', ('engaged' if self.watchdog_engaged else 'ok') if self.realtime else 'lockstep'),
                   ('watchdog_engagements', str(self.watchdog_engagements)),
                   ('safe_effort_steps', str(self.safe_effort_steps)),
                   ('saturated_steps', str(w['saturated'])),
                   ('saturated_steps_total', str(self.saturated_steps)),
                   ('effort_limit', repr(list(self._opts.effort_limit))),
                   ('disturbed_steps', str(w['disturbed'])),
                   ('command_publishers', ', '.join(self._publisher_names)),
                   ('controller_conflict', self.conflict or ''),
                   ('second_plant', self.second_plant or ''),
                   ('second_plant_episodes', str(self.second_plant_episodes))]
        status = DiagnosticStatus(level=level, name=DIAGNOSTICS_STATUS, message=message, hardware_id='crane',
                                  values=[KeyValue(key=k, value=v) for k, v in values])
        msg = DiagnosticArray(status=[status])
        ns_to_stamp(self._plant.stamp_ns, msg.header.stamp)
        self._diag_pub.publish(msg)
        self._window = self._new_window()
        self._last_report_wall = now

    def finish(self, timeout_sec: float = 2.0) -> None:
        """Give reliable peers the chance to acknowledge the last samples before exit.

        After a SIGINT the context is already shut down and nothing can be acknowledged.
        """
        for pub in (self._clock_pub, self._state_pub, self._truth_pub):
            if not self.context.ok():
                return
            try:
                pub.wait_for_all_acked(timeout=Duration(nanoseconds=int(timeout_sec * 1e9)))
            except RCLError:  # a SIGINT shut the context down during the wait
                return


def main(args: Optional[list] = None) -> int:
    return run_node(CraneSimNode, args, done=lambda node: node.finished,
                    failed=lambda node: node.diverged is not None)


if __name__ == '__main__':
    raise SystemExit(main())
