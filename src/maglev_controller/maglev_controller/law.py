"""Zero-power state-feedback law (no ROS): u = −K·[z; d], saturation and anti-windup.

``d`` is the command applied during the current interval (the previous output: the
one-sample computation delay of the design). When a command saturates, the integrators
are clamped: the increments of q that arrive while saturated are absorbed into an offset,
so the integral does not wind up (conditional integration).

Saturation lasting ``saturation_alarm`` samples or more raises an alarm (counted per
episode). :meth:`enter_safe_state` latches the safe state: zero differential voltage.
"""
from __future__ import annotations

import numpy as np

from .gains import Gains


class ZeroPowerLaw:
    """State feedback with integral action on the coil current difference."""

    def __init__(self, gains: Gains, saturation_alarm: int = 100) -> None:
        self.g = gains
        self.limit = gains.dv_limit
        self.alarm_samples = max(1, int(saturation_alarm))
        self.reset()

    def reset(self) -> None:
        self.d = np.zeros(2)            # command applied now (previous output) [V]
        self.q_offset = np.zeros(2)     # integral absorbed while saturated [A*s]
        self._q_last: np.ndarray | None = None
        self.saturated = False
        self.saturated_count = 0
        self.saturated_run = 0          # samples saturated in a row
        self.alarms = 0                 # saturation episodes longer than the alarm time
        self.safe = False

    @property
    def alarm(self) -> bool:
        """True while the current saturation has lasted the alarm time or longer."""
        return self.saturated_run >= self.alarm_samples

    def enter_safe_state(self) -> None:
        """Latch zero output (until :meth:`reset`)."""
        self.safe = True

    def update(self, z_hat: np.ndarray) -> np.ndarray:
        """Command [V] for the 8-state estimate ``z_hat``; applied from the next sample."""
        if self.safe:
            self.d = np.zeros(2)
            self.saturated, self.saturated_run = False, 0
            return self.d
        q = z_hat[4:6]
        if self.saturated and self._q_last is not None:
            self.q_offset = self.q_offset + (q - self._q_last)
        self._q_last = q.copy()
        z = z_hat.copy()
        z[4:6] = q - self.q_offset
        u_raw = -(self.g.K[:, :8] @ z + self.g.K[:, 8:] @ self.d)
        u = np.clip(u_raw, -self.limit, self.limit)
        self.saturated = bool(np.any(u != u_raw))
        self.saturated_count += int(self.saturated)
        self.saturated_run = self.saturated_run + 1 if self.saturated else 0
        self.alarms += int(self.saturated_run == self.alarm_samples)
        self.d = u
        return u
