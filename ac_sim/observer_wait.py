"""Holding the plant's start for observers outside the loop (a recorder), with a deadline."""

from __future__ import annotations

from typing import Optional, Sequence


class ObserverWait:
    """Waiting for `count` observers on every per-step topic, for at most `timeout_sec`.

    `done` once they are all matched, once the deadline passed, or at once for count 0.
    """

    def __init__(self, count: int, timeout_sec: float) -> None:
        self.count = count
        self.timeout_sec = timeout_sec
        self.done = count == 0
        self.timed_out = False
        self._deadline: Optional[float] = None

    def update(self, missing: Sequence[str], now: float) -> str:
        """Note which topics still lack observers; a warning to log when the wait gives up."""
        if self.done:
            return ''
        if self._deadline is None:
            self._deadline = now + self.timeout_sec
        if not missing:
            self.done = True
            return ''
        if now < self._deadline:
            return ''
        self.done = self.timed_out = True
        return (
            f'fewer than {self.count} observers after {self.timeout_sec:g} s on '
            f'{", ".join(missing)}: starting anyway'
        )
