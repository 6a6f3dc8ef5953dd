"""SIGINT and SIGTERM as a flag the spin loop checks, and a bounded wait for acknowledgements.

rclpy's own handlers shut the context down from inside the signal: a callback that is
publishing at that moment fails (`publisher's context is invalid`), a KeyboardInterrupt
raised inside a C++ callback aborts the process, and a log line written after it cannot
reach /rosout.  Here a signal only records itself; the loop leaves `spin_once` at its
next return, and the context stays valid until the node has finished and been destroyed.
A second signal (a terminal's Ctrl-C followed by launch's) records itself again.
"""

from __future__ import annotations

import signal
import threading
import time
from typing import Any, Dict, Iterable, List, Optional

import rclpy
from rclpy.duration import Duration

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
ACK_SLICE_SEC = 0.05  # one wait_for_all_acked call; a further signal is seen between slices


class StopFlag:
    """The signals received so far; `install()` makes SIGINT and SIGTERM land here."""

    def __init__(self) -> None:
        self.received: List[int] = []  # signal numbers, in order of arrival
        self.first_at: Optional[float] = None  # time.monotonic() of the first one
        self._previous: Dict[int, Any] = {}

    @property
    def requested(self) -> bool:
        return bool(self.received)

    def describe(self) -> str:
        """'SIGINT', 'SIGINT, SIGINT', … (empty when none arrived)."""
        return ', '.join(signal.Signals(s).name for s in self.received)

    def install(self) -> bool:
        """Take SIGINT and SIGTERM over.  Only the main thread may; False elsewhere."""
        if threading.current_thread() is not threading.main_thread():
            return False
        for sig in STOP_SIGNALS:
            previous = signal.signal(sig, self._on_signal)
            self._previous.setdefault(sig, previous)
        return True

    def restore(self) -> None:
        """Give the handlers back, for in-process use.

        A node's main keeps them until exit, so that a late second signal cannot kill it
        while it closes.
        """
        for sig, previous in self._previous.items():
            signal.signal(sig, previous)
        self._previous.clear()

    def ignore(self) -> None:
        """The process is exiting: ignore SIGINT and SIGTERM from now on.

        Python's finalization puts the default action back for every signal that has a
        Python handler, and a second Ctrl-C landing then kills the process (rc -2) while
        the middleware is torn down.  An ignored signal stays ignored.
        """
        if threading.current_thread() is not threading.main_thread():
            return
        for sig in STOP_SIGNALS:
            signal.signal(sig, signal.SIG_IGN)

    def _on_signal(self, signum: int, _frame) -> None:
        # Runs in the main thread between two bytecodes: append only, never raise.
        if self.first_at is None:
            self.first_at = time.monotonic()
        self.received.append(signum)


# One per process, as signals are.
STOP = StopFlag()


def stop_requested() -> bool:
    """True once SIGINT or SIGTERM reached this process (after `STOP.install()`)."""
    return STOP.requested


def wait_for_acks(publishers: Iterable, timeout_sec: float, context=None) -> bool:
    """Wait until the reliable peers of every publisher acknowledged its samples.

    The whole wait ends after `timeout_sec` however many publishers there are, and at once
    when a further signal arrives (one after the wait began) or the context is shut
    down.  Returns True when everything was acknowledged.
    """
    deadline = time.monotonic() + timeout_sec
    signals_before = len(STOP.received)
    for pub in publishers:
        while True:
            if len(STOP.received) > signals_before or not rclpy.ok(context=context):
                return False
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            slice_ns = int(min(ACK_SLICE_SEC, remaining) * 1e9)
            if pub.wait_for_all_acked(timeout=Duration(nanoseconds=slice_ns)):
                break
    return True
