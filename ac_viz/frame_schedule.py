"""Which states of the run get a frame of markers, and when it is drawn (no ROS import).

A frame is due at every `period`-th step (t_k with k a multiple of it) and at the last
state.  Its state waits until every other input (the reference, the controller's state
with e and ϑ, the plant's truth) has reached its stamp: topics arrive in their own order,
in bursts for a node that joined late.  The next due state, or `flush()` when the loop
has gone quiet, draws it with what is known.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from typing import Dict, Generic, List, Optional, Sequence, TypeVar

T = TypeVar('T')


def stamp_of(data: bytes) -> Optional[int]:
    """The stamp [ns] of a CDR message whose first field is a Header or a Time, or None."""
    if len(data) < 12:
        return None
    fmt = '<iI' if data[1] & 1 else '>iI'  # the encapsulation says little or big endian
    sec, nanosec = struct.unpack_from(fmt, data, 4)
    return sec * 1_000_000_000 + nanosec


def is_due(stamp_ns: int, dt_ns: int, period: int, final_ns: Optional[int]) -> bool:
    """Whether t = `stamp_ns` is a frame's: every `period`-th step, and the last state."""
    step, rest = divmod(stamp_ns, dt_ns)
    return stamp_ns == final_ns or (rest == 0 and step % period == 0)


@dataclass
class Pending(Generic[T]):
    stamp_ns: int
    state: T


@dataclass
class FrameSchedule(Generic[T]):
    """The one frame waiting for its controller state, and the newest drawn stamp."""

    period: int = 1
    dt_ns: Optional[int] = None
    final_ns: Optional[int] = None
    pending: Optional[Pending[T]] = None
    drawn_ns: Optional[int] = None
    frames: int = 0
    awaited: Sequence[str] = ()
    newest: Dict[str, int] = field(default_factory=dict)  # newest stamp of each input

    def due(self, stamp_ns: int) -> bool:
        """Whether the state stamped `stamp_ns` gets a frame (once: a re-sent state does not)."""
        if self.dt_ns is None or (self.drawn_ns is not None and stamp_ns <= self.drawn_ns):
            return False
        if self.pending is not None and stamp_ns <= self.pending.stamp_ns:
            return False
        return is_due(stamp_ns, self.dt_ns, self.period, self.final_ns)

    def on_state(self, stamp_ns: int, state: T) -> List[Pending[T]]:
        """A new state: the frames to draw now (a pending one that waited a whole period)."""
        if not self.due(stamp_ns):
            return []
        ready = [self._take()] if self.pending is not None else []
        self.pending = Pending(stamp_ns, state)
        return ready + self._complete()

    def on_input(self, name: str, stamp_ns: int) -> List[Pending[T]]:
        """Input `name` has reached `stamp_ns`: the pending frame, once all have reached it."""
        self.newest[name] = max(stamp_ns, self.newest.get(name, stamp_ns))
        return self._complete()

    def _complete(self) -> List[Pending[T]]:
        if self.pending is None:
            return []
        stamp = self.pending.stamp_ns
        if all(self.newest.get(name, -1) >= stamp for name in self.awaited):
            return [self._take()]
        return []

    def flush(self) -> List[Pending[T]]:
        """The pending frame, drawn with what is known (the loop is quiet or has ended)."""
        return [self._take()] if self.pending is not None else []

    def _take(self) -> Pending[T]:
        assert self.pending is not None
        frame, self.pending = self.pending, None
        self.drawn_ns = frame.stamp_ns
        self.frames += 1
        return frame
