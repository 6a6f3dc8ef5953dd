"""`ac_controller`: the ADCBC law between /joint_states, /ac/reference and the plant.

When it holds a state and a reference with the same stamp (newer than the last one it
answered; either may come first) it evaluates the law and publishes, stamped like the state:
- /ac/effort_command (sensor_msgs/JointState, effort by joint name);
- /ac/controller_state (diagnostic_msgs/DiagnosticArray, every inner quantity of the law
  as repr(float), see `state_fields`);
- /diagnostics, once per simulated second: OK, WARN when the margin to the bound is below
  `margin_warning`, ERROR when the bound was left or inputs were rejected.

Inputs are matched by joint name; non-finite, incomplete or out-of-order inputs are
rejected with a logged reason and counted in the health summary.
"""

from __future__ import annotations

import math
from typing import Any, Dict, Optional, Tuple

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from ac_common.interface import (CONTROLLER_STATE_STATUS, CONTROLLER_STATE_TOPIC, DIAGNOSTICS_TOPIC,
                                 EFFORT_COMMAND_TOPIC, JOINT_NAMES, JOINT_STATES_TOPIC, REFERENCE_TOPIC,
                                 JointNameError, joint_indices, pick)
from ac_common.parameter_spec import ParameterValueError, check_value
from ac_common.ros import (DIAGNOSTICS_QOS, LOOP_INPUT_QOS, LOOP_QOS, STREAM_QOS_OVERRIDES, StartupError,
                           declare_parameters, fresh, ns_to_stamp, parameter_changes, run_node, stamp_to_ns)
from ac_controller.adcbc import AdaptiveController, ControlOutput
from ac_controller.parameters import CONTROLLER_SPECS, RUNTIME_TUNABLE, build_law
from ac_controller.state_fields import state_values
from ac_sim.crane_model import NANOSECONDS_PER_SECOND
from ac_trajectory.cycloid import ReferenceSample

NODE_NAME = 'ac_controller'
SPECS_BY_NAME = {s.name: s for s in CONTROLLER_SPECS}
MAX_PENDING = 10000  # inputs held per topic while their partner lags (the subscription depth)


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
        self._command_pub = self.create_publisher(JointState, EFFORT_COMMAND_TOPIC, LOOP_QOS)
        # Out-of-loop streams: a params file may change their QoS (qos_overrides.<topic>...).
        self._state_pub = self.create_publisher(DiagnosticArray, CONTROLLER_STATE_TOPIC, fresh(LOOP_QOS),
                                                qos_overriding_options=STREAM_QOS_OVERRIDES)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, fresh(DIAGNOSTICS_QOS),
                                               qos_overriding_options=STREAM_QOS_OVERRIDES)
        self.create_subscription(JointState, JOINT_STATES_TOPIC, self._on_state, LOOP_INPUT_QOS)
        self.create_subscription(JointTrajectory, REFERENCE_TOPIC, self._on_reference, LOOP_INPUT_QOS)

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

    # --- inputs ---------------------------------------------------------------------------

    def _on_state(self, msg: JointState) -> None:
        try:
            state = parse_state(msg)
        except (InputError, JointNameError, ValueError) as exc:
            self._reject(f'state: {exc}')
            return
        stamp_ns, q, dq = state
        if self._is_new(stamp_ns):
            self._hold(self._pending_states, stamp_ns, (q, dq))

    def _on_reference(self, msg: JointTrajectory) -> None:
        try:
            reference = parse_reference(msg)
        except (InputError, JointNameError, ValueError) as exc:
            self._reject(f'reference: {exc}')
            return
        stamp_ns, sample = reference
        if self._is_new(stamp_ns):
            self._hold(self._pending_references, stamp_ns, sample)

    def _is_new(self, stamp_ns: int) -> bool:
        """True for a stamp after the last one answered.  The same stamp again (the plant
        re-sending its pending state) is ignored quietly; an older one is stale, refused."""
        last = self._controller.last_stamp_ns
        if last is None or stamp_ns > last:
            return True
        if stamp_ns < last:
            self._reject(f'stale input stamped {stamp_ns} ns, older than the last answered ({last} ns)')
        return False

    def _reject(self, why: str) -> None:
        self._rejected_since_report += 1
        self._last_rejection = why
        self.get_logger().error(f'rejected {why}', throttle_duration_sec=1.0)

    # --- the step -------------------------------------------------------------------------

    def _hold(self, pending: Dict[int, Any], stamp_ns: int, value: Any) -> None:
        pending[stamp_ns] = value
        if len(pending) > MAX_PENDING:
            del pending[min(pending)]
        if stamp_ns in self._pending_states and stamp_ns in self._pending_references:
            q, dq = self._pending_states.pop(stamp_ns)
            sample = self._pending_references.pop(stamp_ns)
            # Older inputs can no longer be answered in order.
            for stale in [s for s in self._pending_states if s < stamp_ns]:
                del self._pending_states[stale]
            for stale in [s for s in self._pending_references if s < stamp_ns]:
                del self._pending_references[stale]
            self._step(stamp_ns, q, dq, sample)

    def _step(self, stamp_ns: int, q, dq, sample: ReferenceSample) -> None:
        out = self._controller.update(stamp_ns, q, dq, sample)
        alpha = self._controller.alpha  # the α̃ this step used
        if not all(math.isfinite(u) for u in out.effort):
            # Never publish NaN: the plant keeps waiting and /diagnostics says why.
            self._reject(f'the law gave a non-finite effort {out.effort!r} at {stamp_ns} ns')
            return
        self.steps += 1
        header_stamp = self._state_header(stamp_ns)
        command = JointState()
        command.header.stamp = header_stamp
        command.name = list(JOINT_NAMES)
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

    def _publish_health(self, stamp_ns: int) -> None:
        """The once-per-simulated-second summary of what happened since the last one."""
        status = DiagnosticStatus()
        status.name = f'{self.get_name()}: {self._controller_type}'
        status.hardware_id = 'crane'
        problems = []
        if self._bound_event is not None:
            problems.append(self._bound_event)
        if self._fallback_steps:
            problems.append(f'{self._fallback_event} ({self._fallback_steps} steps since the last report)')
        if self._rejected_since_report:
            problems.append(f'{self._rejected_since_report} inputs rejected; last: {self._last_rejection}')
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
                         KeyValue(key='saturated_steps', value=str(self._saturated_steps))]
        msg = DiagnosticArray()
        msg.header.stamp = self._state_header(stamp_ns)
        msg.status = [status]
        self._diag_pub.publish(msg)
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
