"""What the plant does besides integrating: safe effort and command rules.

Saturation and the disturbance are effects of the ROS-free core (`ac_common.plant_effects`),
re-exported here.

No ROS import.  The derivation of the safe effort's default damping, the disturbance's
per-step average and the stamp rules are in docs/design.md.
"""

from __future__ import annotations

import math
from typing import Iterable, List, Optional, Sequence, Tuple

from ac_common.crane_model import CraneParameters, gravity_vector
from ac_common.interface import JointNameError, joint_indices, pick
from ac_common.plant_effects import Disturbance, add, saturate  # noqa: F401  (core, re-exported)
from ac_common.timeline import UNKNOWN_NODE_NAME  # noqa: F401  (re-exported for ac_sim.sim_node)
from ac_common.types import Vector2

# Rejection categories, each counted on /diagnostics.
REJECT_NON_FINITE = 'non_finite'
REJECT_JOINTS = 'joint_names'
REJECT_LENGTH = 'effort_length'
REJECT_FUTURE = 'stamp_future'
REJECT_NOT_A_STATE = 'stamp_not_a_state'
REJECT_TOO_OLD = 'stamp_too_old'
REJECT_ANSWERED = 'stamp_already_answered'
REJECT_CONFLICT = 'several_controllers'
REJECT_OTHER_STATE = 'other_state'
REJECT_SECOND_PLANT = 'second_plant'
REJECT_CATEGORIES = (
    REJECT_NON_FINITE,
    REJECT_JOINTS,
    REJECT_LENGTH,
    REJECT_FUTURE,
    REJECT_NOT_A_STATE,
    REJECT_TOO_OLD,
    REJECT_ANSWERED,
    REJECT_CONFLICT,
    REJECT_OTHER_STATE,
    REJECT_SECOND_PLANT,
)


def safe_effort(nominal: CraneParameters, q: Vector2, dq: Vector2, damping: Vector2) -> Vector2:
    """U = Gᴺ(q) − D q̇: hold against the nominal gravity, brake the joints (module docstring)."""
    g1, g2 = gravity_vector(nominal, q[0], q[1])
    return (g1 - damping[0] * dq[0], g2 - damping[1] * dq[1])


def lockstep_stamp_rule(stamp_ns: int, pending_ns: int) -> Optional[Tuple[str, str]]:
    """None when a lockstep command stamped `stamp_ns` may be applied, else (category, reason)."""
    if stamp_ns == pending_ns:
        return None
    if stamp_ns > pending_ns:
        return (
            REJECT_FUTURE,
            f'command stamped {stamp_ns} ns answers no published state '
            f'(waiting for {pending_ns} ns)',
        )
    return REJECT_ANSWERED, (
        f'command stamped {stamp_ns} ns answers a state already answered '
        f'(waiting for {pending_ns} ns): a second source of commands'
    )


def realtime_stamp_rule(
    stamp_ns: int, current_ns: int, newest_accepted_ns: Optional[int], dt_ns: int, max_age_ns: int
) -> Optional[Tuple[str, str]]:
    """None when a realtime command stamped `stamp_ns` may be held, else (category, reason).

    Accepted: the stamp of a published state (k·dt, not after the current state), newer than
    the newest accepted command, at most `max_age_ns` before the current state.
    """
    if stamp_ns % dt_ns != 0:
        return (
            REJECT_NOT_A_STATE,
            f'command stamped {stamp_ns} ns is not the stamp of a state (k·{dt_ns} ns)',
        )
    if stamp_ns > current_ns:
        return (
            REJECT_FUTURE,
            f'command stamped {stamp_ns} ns is after the current state ({current_ns} ns)',
        )
    if newest_accepted_ns is not None and stamp_ns <= newest_accepted_ns:
        return REJECT_ANSWERED, (
            f'command stamped {stamp_ns} ns is not newer than the last accepted one '
            f'({newest_accepted_ns} ns): a second source of commands'
        )
    if current_ns - stamp_ns > max_age_ns:
        return REJECT_TOO_OLD, (
            f'command stamped {stamp_ns} ns is {(current_ns - stamp_ns) / 1e6:.1f} ms older '
            f'than the current state, more than command_timeout'
        )
    return None


def controller_conflict(endpoints: Iterable[Tuple[str, str]]) -> Optional[List[str]]:
    """Fully qualified names of the command publishers when more than one node publishes.

    `endpoints` are (namespace, node name) of every publisher on the command topic.  Several
    endpoints of ONE node name are not a conflict: a node killed and restarted leaves its
    old endpoint in the graph until its DDS lease expires, and ROS node names are unique.
    Endpoints whose node is not yet known (rmw's placeholder name) are left out until it is.
    """
    names = sorted(
        {(ns.rstrip('/') + '/' + name) for ns, name in endpoints if name != UNKNOWN_NODE_NAME}
    )
    return names if len(names) > 1 else None


def window_stats(samples: Sequence[float]) -> Optional[Tuple[float, float, float]]:
    """(mean, p99, max) of samples; p99 is the nearest-rank 99th percentile.  None when empty."""
    if not samples:
        return None
    ordered = sorted(samples)
    rank = max(1, math.ceil(0.99 * len(ordered)))
    return sum(ordered) / len(ordered), ordered[rank - 1], ordered[-1]


class CommandError(ValueError):
    """A command the plant cannot use; `category` is one of REJECT_CATEGORIES."""

    def __init__(self, category: str, message: str):
        super().__init__(message)
        self.category = category


def parse_effort(names: Sequence[str], effort: Sequence[float]) -> Vector2:
    """(u1, u2) by joint name from a command's arrays; CommandError says why not."""
    try:
        idx = joint_indices(names)
    except JointNameError as exc:
        raise CommandError(REJECT_JOINTS, str(exc)) from None
    try:
        u1, u2 = pick(effort, idx, 'effort')
    except ValueError as exc:
        raise CommandError(REJECT_LENGTH, str(exc)) from None
    if not (math.isfinite(u1) and math.isfinite(u2)):
        raise CommandError(REJECT_NON_FINITE, f'non-finite effort {list(effort)!r}')
    return (u1, u2)


def parse_answered_state(
    names: Sequence[str], position: Sequence[float], velocity: Sequence[float]
) -> Optional[Tuple[float, float, float, float]]:
    """(q1, q2, q̇1, q̇2) a command says it answers, by joint name; None when it carries none.

    Called after `parse_effort`, so the names are valid.  CommandError when only one of the
    two arrays is given, or either has the wrong length.
    """
    if not position and not velocity:
        return None
    idx = joint_indices(names)
    try:
        q1, q2 = pick(position, idx, 'position of the answered state')
        v1, v2 = pick(velocity, idx, 'velocity of the answered state')
    except ValueError as exc:
        raise CommandError(REJECT_LENGTH, str(exc)) from None
    return (q1, q2, v1, v2)
