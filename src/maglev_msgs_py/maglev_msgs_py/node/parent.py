"""A node process that dies with the bring-up that started it (Linux; no ROS).

`maglev run` and the launch file put their own pid in ``MAGLEV_PARENT_PID``. A process
started that way asks the kernel for SIGTERM when its parent dies (``prctl
PR_SET_PDEATHSIG``), so a bring-up killed with SIGKILL leaves no node behind to answer
the next run. SIGTERM is each node's orderly stop (the recorder closes its bag).
"""
from __future__ import annotations

import ctypes
import os
import signal
import sys

ENV = 'MAGLEV_PARENT_PID'
_PR_SET_PDEATHSIG = 1


def die_with_parent(sig: int = signal.SIGTERM) -> bool:
    """Get ``sig`` when the process named by ``MAGLEV_PARENT_PID`` dies; True if set up.
    If that parent is gone already (it died while we started), exit with code 2 now.
    Without the variable (started by hand, `ros2 run`), nothing changes."""
    text = os.environ.get(ENV, '')
    if not text:
        return False
    try:
        parent = int(text)
    except ValueError:
        print(f'[FATAL] {ENV}={text!r} is not a process id', file=sys.stderr, flush=True)
        raise SystemExit(2) from None
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) != 0:
        return False
    if os.getppid() != parent:   # it died before the request was in place
        print(f'[FATAL] the bring-up (pid {parent}) that started this node is gone',
              file=sys.stderr, flush=True)
        raise SystemExit(2)
    return True
