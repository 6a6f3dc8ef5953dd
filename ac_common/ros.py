"""rclpy plumbing shared by the nodes: QoS, parameter declaration, the Jazzy main()."""

from __future__ import annotations

import math
import sys
from typing import Any, Callable, Dict, Iterable, List, Optional

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.parameter import Parameter
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions

from ac_common.interface import ns_to_stamp, stamp_to_ns  # noqa: F401  (re-exported for the nodes)
from ac_common.parameter_spec import ParameterSpec, ParameterValueError, check_value

# Every topic the nodes publish per step.  Reliable: nothing may be lost.  Transient local
# and deep: an observer (a recorder, a test) that matches late, or falls behind, still
# gets the run from its start (10 s at 1 kHz).
LOOP_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
# What the loop's own nodes subscribe with: live samples only.  A node that joins late or
# is restarted mid-run must not answer the history; the plant sends it the pending state
# anew when it matches (`ac_sim`), and the trajectory answers that tick again.
LOOP_INPUT_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# The loop topics' QoS is what lockstep needs and stays fixed; the streams nobody in the
# loop waits on (controller state, plant truth, /diagnostics) can be changed from a params
# file, e.g. `qos_overrides./ac/controller_state.publisher.depth: 100`.
STREAM_QOS_OVERRIDES = QoSOverridingOptions.with_default_policies()


def fresh(profile: QoSProfile) -> QoSProfile:
    """A copy of a shared profile: rclpy writes QoS overrides into the object it is given."""
    return QoSProfile(history=profile.history, depth=profile.depth, reliability=profile.reliability,
                      durability=profile.durability)

# /diagnostics follows the ROS convention (diagnostic_updater): reliable, volatile.
DIAGNOSTICS_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)


class StartupError(Exception):
    """A node cannot start; the message names the parameter (or resource) and the rule."""


def _range(low: float, high: float) -> List[FloatingPointRange]:
    if math.isinf(low) and math.isinf(high):
        return []
    low = -sys.float_info.max if math.isinf(low) else low
    high = sys.float_info.max if math.isinf(high) else high
    return [FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]


def descriptor_for(spec: ParameterSpec) -> ParameterDescriptor:
    """A ParameterDescriptor with the spec's type, description, range and read_only flag."""
    d = spec.default
    description = spec.description
    if isinstance(d, bool):
        ptype = ParameterType.PARAMETER_BOOL
    elif isinstance(d, str):
        ptype = ParameterType.PARAMETER_STRING
        if spec.choices:
            description = f'{description} (one of: {", ".join(spec.choices)})'
    elif isinstance(d, tuple):
        ptype = ParameterType.PARAMETER_DOUBLE_ARRAY
        # rclpy checks ranges of scalars only; check_value checks length and elements.
        description = f'{description} ({len(d)} values, each in [{spec.low:g}, {spec.high:g}])'
    elif isinstance(d, int):
        return ParameterDescriptor(
            name=spec.name, type=ParameterType.PARAMETER_INTEGER, description=description,
            read_only=spec.read_only,
            integer_range=[IntegerRange(from_value=int(max(spec.low, -2**63)),
                                        to_value=int(min(spec.high, 2**63 - 1)), step=1)])
    else:
        # dynamic_typing lets `duration:=5` (an integer on the command line) through;
        # check_value then makes it a float or says why not.
        return ParameterDescriptor(
            name=spec.name, type=ParameterType.PARAMETER_DOUBLE, description=description,
            read_only=spec.read_only, floating_point_range=_range(spec.low, spec.high),
            dynamic_typing=True)
    return ParameterDescriptor(name=spec.name, type=ptype, description=description,
                               read_only=spec.read_only,
                               dynamic_typing=ptype == ParameterType.PARAMETER_DOUBLE_ARRAY)


def _ros_default(value: Any) -> Any:
    if isinstance(value, tuple):
        return [float(v) for v in value]
    if isinstance(value, float):
        return float(value)
    return value


def declare_parameters(node: Node, specs: Iterable[ParameterSpec]) -> Dict[str, Any]:
    """Declare every spec on `node` and return the checked values by name.

    Raises StartupError naming the parameter and the rule it breaks.
    """
    values: Dict[str, Any] = {}
    for spec in specs:
        try:
            param = node.declare_parameter(spec.name, _ros_default(spec.default), descriptor_for(spec))
            values[spec.name] = check_value(spec, _python_value(param.value))
        except ParameterValueError as exc:
            raise StartupError(str(exc)) from None
        except (InvalidParameterValueException, InvalidParameterTypeException, ParameterException,
                TypeError) as exc:
            raise StartupError(f'parameter {spec.name!r}: {exc}') from None
    return values


def _python_value(value: Any) -> Any:
    # double arrays arrive as array.array or numpy arrays
    if hasattr(value, 'tolist') and not isinstance(value, (str, bytes)):
        return tuple(value.tolist())
    if isinstance(value, list):
        return tuple(value)
    return value


def parameter_changes(params: Iterable[Parameter]) -> Dict[str, Any]:
    """{name: python value} for a set-parameters callback."""
    return {p.name: _python_value(p.value) for p in params}


def make_executor():
    """The executor the nodes spin in.

    EventsExecutor runs the lockstep loop about 3.5x faster than SingleThreadedExecutor
    with this rclpy build (325 vs 1190 µs per step, three nodes in one process).  Its
    spin() hangs here, so callers drive it with spin_once().
    """
    return EventsExecutor()


def run_node(node_factory: Callable[[], Node], args=None,
             done: Optional[Callable[[Node], bool]] = None,
             failed: Optional[Callable[[Node], bool]] = None) -> int:
    """The Jazzy main(): init, build, spin until shutdown (or `done(node)`), clean up.

    A StartupError (invalid parameter) is logged and gives exit code 2; a run the node
    reports as `failed(node)` gives 1.
    """
    rclpy.init(args=args)
    node = None
    try:
        try:
            node = node_factory()
        except StartupError as exc:
            rclpy.logging.get_logger('ac_adcbc').fatal(f'cannot start: {exc}')
            return 2
        executor = make_executor()
        executor.add_node(node)
        while rclpy.ok() and not (done is not None and done(node)):
            executor.spin_once(timeout_sec=0.1)
        return 1 if failed is not None and failed(node) else 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        if node is not None:
            finish = getattr(node, 'finish', None)
            if finish is not None:
                finish()
            node.destroy_node()
        rclpy.try_shutdown()
