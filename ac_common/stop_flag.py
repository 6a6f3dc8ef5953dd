"""SIGINT and SIGTERM as a flag, with nothing but the standard library.

A node's program installs it before its heavy imports (rclpy, numba: about 1.5 s), so
that a signal while they load only sets the flag (`ac_common.stop_signals` says why).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from typing import Any, Dict, List, NoReturn, Optional

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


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


def exit_now(code: int) -> NoReturn:
    """End a node's program with `code` once its main() returned, skipping finalization.

    main() has shut the context down and closed its files.  Python's finalization would
    then run a full garbage collection over numba's and rclpy's objects and the
    middleware's static destructors: about a second, and many on a loaded machine, which
    a launcher stopping the nodes in turn would have to wait for.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass  # a closed or broken stream: nothing more can reach it
    os._exit(code)
