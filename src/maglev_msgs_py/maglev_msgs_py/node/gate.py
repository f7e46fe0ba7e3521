"""The start gate: a node process started early waits, its imports done, before it joins
the DDS domain, until its bring-up opens the gate (no ROS here).

`maglev run` starts every process while its graph check still looks for another graph on
the domain (a node that had joined would be found by the check), and the plant side
while the recorder is not ready yet. Each process imports rclpy, numpy and its own
modules meanwhile (about a second each, on two cores), and waits here before
``rclpy.init``. The bring-up names the gate in the process's environment (:data:`ENV`): a
file whose existence opens it. Without it (``ros2 run`` by hand) a node does not wait.
"""
from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping
from pathlib import Path

ENV = 'MAGLEV_START_GATE'   # the file that opens the gate
TIMEOUT_S = 120.0           # then the process gives up (the bring-up's own limits are lower)
POLL_S = 0.005              # s between looks at the file: the gate's latency


class GateTimeout(RuntimeError):
    """The gate did not open within :data:`TIMEOUT_S`."""


def wait(stop: Callable[[], bool], environ: Mapping[str, str] | None = None,
         timeout: float = TIMEOUT_S) -> bool:
    """Wait until the gate named in ``environ`` (default: ours) opens: True to go on,
    False if ``stop()`` came first (the bring-up stopped the run before it began).
    Raises :class:`GateTimeout` naming the file after ``timeout`` [s]."""
    path = (os.environ if environ is None else environ).get(ENV)
    if not path:
        return not stop()
    gate = Path(path)
    deadline = time.monotonic() + timeout
    while not gate.exists():
        if stop():
            return False
        if time.monotonic() > deadline:
            raise GateTimeout(f'the start gate {gate} did not open within {timeout:g} s '
                              f'(its bring-up did not start the run; unset {ENV} to start '
                              'without it)')
        time.sleep(POLL_S)
    return not stop()
