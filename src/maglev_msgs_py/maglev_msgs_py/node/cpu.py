"""A process's own CPU use, for its /diagnostics (no rclpy).

Every node reports, with each status, the CPU time its process (all its threads) used
since its previous report as a share of one CPU [%], whether its loop thread runs in real
time, and the machine's real-time budget: Linux lets SCHED_FIFO/RR tasks use only
``kernel.sched_rt_runtime_us`` of every ``kernel.sched_rt_period_us`` (950 ms of 1 s by
default) and then stops them for the rest of the second. A realtime graph that needs more
than that budget is stopped by the kernel once a second, for up to 50 ms: the analysis
(:mod:`maglev_tools.analysis.cpu`) adds the reports up and says so.
"""
from __future__ import annotations

import os
import time
from pathlib import Path

RT_RUNTIME = Path('/proc/sys/kernel/sched_rt_runtime_us')
RT_PERIOD = Path('/proc/sys/kernel/sched_rt_period_us')


def realtime_share_limit(runtime: Path = RT_RUNTIME, period: Path = RT_PERIOD) -> float | None:
    """The share of each CPU's time [0..1] the kernel grants realtime tasks, 1.0 when it
    does not throttle them (runtime −1), None where it cannot be read (not Linux)."""
    try:
        rt, per = int(runtime.read_text()), int(period.read_text())
    except (OSError, ValueError):
        return None
    return 1.0 if rt < 0 or per <= 0 else min(1.0, rt / per)


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):      # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def thread_is_realtime() -> bool:
    """True if the calling thread runs at SCHED_FIFO or SCHED_RR."""
    try:
        return os.sched_getscheduler(0) in (os.SCHED_FIFO, os.SCHED_RR)
    except (AttributeError, OSError):      # pragma: no cover - not Linux
        return False


class CpuUse:
    """CPU use of this process between calls of :meth:`report`.

    ``clock`` [s] and ``cpu`` [s, user + system of all threads] are injectable for tests.
    """

    def __init__(self, clock=time.monotonic, cpu=None) -> None:
        self._clock = clock
        self._cpu = cpu or (lambda: sum(os.times()[:2]))
        self._limit = realtime_share_limit()     # a kernel setting: read once
        self._cpus = usable_cpus()
        self._t, self._c = self._clock(), self._cpu()

    def report(self) -> dict[str, str]:
        """The values for a DiagnosticStatus: ``cpu_percent`` (of one CPU, since the
        previous call), ``cpus``, ``realtime`` (the calling thread's policy: call it on
        the loop thread) and ``rt_share_limit`` (the kernel's realtime budget per CPU)."""
        t, c = self._clock(), self._cpu()
        dt = t - self._t
        pct = 100.0 * (c - self._c) / dt if dt > 0 else 0.0
        self._t, self._c = t, c
        out = {'cpu_percent': f'{pct:.1f}', 'cpus': str(self._cpus),
               'realtime': 'yes' if thread_is_realtime() else 'no'}
        if self._limit is not None:
            out['rt_share_limit'] = f'{self._limit:g}'
        return out
