"""numba's one-time set-up, done while a node waits at its start gate (no ROS here).

The first compiled call of a process pays for numba's CPU target (its registries, ~0.4 s
on this machine) on top of loading the kernel from numba's cache. A node that calls its
kernels in its constructor (the plant's step, the observer's and the controller's update)
paid it after it had joined the domain, on the start-up's critical path. :func:`warm`
pays it before: the node's ``main`` passes it to :func:`.runtime.run`.
"""
from __future__ import annotations


def warm() -> None:
    """Import numba and compile one trivial function (nothing if numba is missing: the
    kernels then run as Python)."""
    try:
        from numba import njit
    except ImportError:        # pragma: no cover - numba is in requirements.txt
        return

    @njit(cache=False)
    def _one(x):
        return x + 1.0

    _one(0.0)
