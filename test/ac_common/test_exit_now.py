"""exit_now: the exit code, the buffered output flushed, and no finalization run."""

from __future__ import annotations

import subprocess
import sys

PROGRAM = """
import atexit, sys
from ac_common.stop_flag import exit_now
atexit.register(lambda: print('finalized'))
sys.stdout.write('buffered line')  # no newline: still in the buffer
exit_now(3)
"""


def test_exit_now_flushes_and_skips_finalization():
    out = subprocess.run(
        [sys.executable, '-c', PROGRAM], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 3
    assert out.stdout == 'buffered line'  # flushed; the atexit handler never ran
