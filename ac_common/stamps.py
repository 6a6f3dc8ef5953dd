"""Time as the loop counts it: integer nanosecond stamps, t_k = k·dt (no ROS import)."""

from __future__ import annotations

NANOSECONDS_PER_SECOND = 1_000_000_000


def stamp_seconds(stamp_ns: int) -> float:
    """The one conversion from integer stamps to float seconds used everywhere."""
    return stamp_ns / NANOSECONDS_PER_SECOND


def stamp_to_ns(stamp) -> int:
    """builtin_interfaces/Time (or anything with sec, nanosec) → integer nanoseconds, exactly."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns: int, stamp) -> None:
    """Write integer nanoseconds into a builtin_interfaces/Time."""
    stamp.sec, stamp.nanosec = divmod(int(ns), 1_000_000_000)


def step_count(duration: float, dt_ns: int) -> int:
    """Number of steps of a run of `duration` seconds at `dt_ns`; the run has one more state."""
    return int(round(duration * NANOSECONDS_PER_SECOND / dt_ns))
