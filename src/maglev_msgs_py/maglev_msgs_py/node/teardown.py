"""A bounded DDS teardown: a node whose work is done and delivered ends within
:data:`TEARDOWN_S` even if the middleware's teardown does not return.

Seen three times on this machine (tenth, eleventh and twelfth sessions): a node's
``destroy_node()`` that never returned, its main thread running in Fast DDS, after the node
had stopped its loop and its readers had acknowledged what it sent. The call holds the GIL,
so nothing in Python can end it: the deadline is kernel-side, an interval timer whose
``SIGALRM`` has its default action (the process ends, killed by SIGALRM), and
``faulthandler`` (a native thread) writes the Python stacks to stderr, the node's log, a
second before. Armed only once a node's work ended well (exit code 0, drained): a node
that failed keeps its own exit code, and a SIGALRM exit always means "done, but its
teardown hung" (:data:`maglev_msgs_py.exitcodes.TEARDOWN_HUNG`). No ROS here.
"""
from __future__ import annotations

import contextlib
import faulthandler
import signal
import sys
from collections.abc import Iterator

from ..exitcodes import TEARDOWN_SIGNAL

TEARDOWN_S = 10.0   # s for destroy_node() and rclpy shutdown; measured well below 1 s
                    # when it works. With the drain's 5 s it stays below the bring-up's
                    # 20 s before it kills a node (maglev_tools.run.ending.STOP_TIMEOUT)
STACKS_BEFORE_S = 1.0   # s before the deadline: the Python stacks, then the end


@contextlib.contextmanager
def deadline(armed: bool, seconds: float | None = None) -> Iterator[None]:
    """Within the block, the process ends (killed by :data:`TEARDOWN_SIGNAL`) ``seconds``
    (default :data:`TEARDOWN_S`) after entering it, its Python stacks written to stderr a
    little before. Nothing is armed if not ``armed`` (a node that failed: its exit code
    tells why)."""
    if not armed:
        yield
        return
    seconds = TEARDOWN_S if seconds is None else seconds
    faulthandler.dump_traceback_later(max(seconds - STACKS_BEFORE_S, 0.1), repeat=False,
                                      file=sys.stderr, exit=False)
    previous = signal.signal(TEARDOWN_SIGNAL, signal.SIG_DFL)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        faulthandler.cancel_dump_traceback_later()
        signal.signal(TEARDOWN_SIGNAL, previous)
