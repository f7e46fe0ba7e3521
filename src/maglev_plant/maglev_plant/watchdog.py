"""Command hold and watchdog (no ROS), shared by the simulator and the hardware driver.

During tick k (``[t_k, t_k+1)``) the plant applies the command that answers sample k-1:
the one-sample computation delay of the design. If it has not arrived, the newest older
command is held (counted late); a command that never arrives is counted missing. When the
held command is ``max_age`` or more periods old the watchdog trips: the safe state is zero
differential voltage, latched until the node restarts (a platform that dropped onto its
stops is not re-levitated automatically).
"""
from __future__ import annotations

import numpy as np


class CommandHold:
    def __init__(self, period_ns: int, max_age: int) -> None:
        self.period_ns = period_ns
        self.max_age = max_age
        self._recent: dict[int, np.ndarray] = {}
        self.newest_k: int | None = None
        self.on_time = self.late = self.missing = self.stale = 0
        self.tripped = False
        self.tripped_at: int | None = None

    def offer(self, stamp_ns: int, dv) -> bool:
        """A command answering the sample at ``stamp_ns`` arrived; False if stale/duplicate."""
        k = int(round(stamp_ns / self.period_ns))
        if self.newest_k is not None and k <= self.newest_k:
            self.stale += 1
            return False
        if self.newest_k is not None:
            self.missing += k - self.newest_k - 1
        self.newest_k = k
        self._recent[k] = np.asarray(dv, dtype=float)
        for old in [j for j in self._recent if j < k - self.max_age - 2]:
            del self._recent[old]
        return True

    def has(self, k: int) -> bool:
        """True once the command answering sample k arrived."""
        return self.newest_k is not None and self.newest_k >= k

    def applied(self, k: int) -> np.ndarray:
        """Voltages to hold during tick k."""
        if self.tripped:
            return np.zeros(2)
        if k == 0:
            return np.zeros(2)
        target = k - 1
        older = [j for j in self._recent if j <= target]
        if not older:
            if k > self.max_age:
                self._trip(k)
            return np.zeros(2)
        j = max(older)
        if j == target:
            self.on_time += 1
        else:
            self.late += 1
            if target - j >= self.max_age:
                self._trip(k)
                return np.zeros(2)
        return self._recent[j]

    def _trip(self, k: int) -> None:
        self.tripped, self.tripped_at = True, k
