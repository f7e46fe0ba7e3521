"""A node's stop request (Ctrl-C, SIGTERM), caught from the first line of its process.

Every node executable enters through :func:`guarded`, which installs the handlers before
the node's module (rclpy, numpy, ...) is imported: a Ctrl-C during those seconds of
start-up is a stop request like any other, not a ``KeyboardInterrupt`` traceback. A
second signal (the terminal's SIGINT to the whole process group, then the launch's own)
changes nothing: the first one is being served. SIGUSR1 (:data:`DUMP_SIGNAL`) writes
every Python thread's stack to stderr (the node's log): the supervisor asks for it before
it kills a node that did not stop, so the log says where it hung. No ROS here.
"""
from __future__ import annotations

import faulthandler
import importlib
import signal
import sys

_asked: list[int] = []      # the signals received, in order

DUMP_SIGNAL = signal.SIGUSR1   # dump the Python stacks to stderr, and go on


def _on_signal(signum, frame) -> None:
    _asked.append(signum)


def install() -> None:
    """SIGINT and SIGTERM set the stop request; :data:`DUMP_SIGNAL` dumps the stacks
    (idempotent)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _on_signal)
    faulthandler.register(DUMP_SIGNAL, file=sys.stderr, all_threads=True, chain=False)


def asked() -> bool:
    """True once a stop was requested."""
    return bool(_asked)


def exiting() -> None:
    """From here on SIGINT and SIGTERM are ignored: the process is on its way out. (While
    Python finalizes, it puts a signal with a Python handler back to the default action,
    and a late Ctrl-C would kill the process, exit code -2, while DDS tears down.)"""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)


def guarded(module: str, function: str = 'main') -> int:
    """Install the handlers, then import ``module`` and return ``module.function()``: a stop
    asked during the import ends the process with exit code 0 before the node exists."""
    install()
    try:
        main = getattr(importlib.import_module(module), function)
        return 0 if asked() else main()
    finally:
        exiting()
