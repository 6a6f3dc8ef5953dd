"""`ac_trajectory`: publishes the cycloid reference (Eqs. 2–6) for every /clock tick.

Each /ac/reference message is stamped with the tick it answers and carries one point with
the positions, velocities and accelerations of P at that time.  The tick's own value is
used, not the node clock, so the reference is a function of the stamp alone.  A tick older
than the last one is ignored; the same tick again (the pending one, delivered anew to a
restarted controller's peers) is answered again.
"""

from __future__ import annotations

from typing import Optional

from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ac_common.interface import CLOCK_TOPIC, JOINT_NAMES, REFERENCE_TOPIC
from ac_common.parameter_spec import ParameterValueError
from ac_common.ros import (LOOP_INPUT_QOS, LOOP_QOS, StartupError, declare_parameters, run_node,
                           stamp_to_ns)
from ac_sim.crane_model import stamp_seconds
from ac_trajectory.parameters import TRAJECTORY_SPECS, build_trajectory

NODE_NAME = 'ac_trajectory'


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
        self._last_stamp_ns: Optional[int] = None
        self._pub = self.create_publisher(JointTrajectory, REFERENCE_TOPIC, LOOP_QOS)
        self._sub = self.create_subscription(ClockMsg, CLOCK_TOPIC, self._on_clock, LOOP_INPUT_QOS)

    def _on_clock(self, msg: ClockMsg) -> None:
        stamp_ns = stamp_to_ns(msg.clock)
        if self._last_stamp_ns is not None and stamp_ns < self._last_stamp_ns:
            return
        self._last_stamp_ns = stamp_ns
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


def main(args=None) -> int:
    return run_node(TrajectoryNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
