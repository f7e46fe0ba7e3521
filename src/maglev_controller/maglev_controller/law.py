"""Zero-power state-feedback law (no ROS): u = −K·[z; d], saturation and anti-windup.

``d`` is the command applied during the current interval (the previous output: the
one-sample computation delay of the design). When a command saturates, the integrators
are clamped: the increments of q that arrive while saturated are absorbed into an offset,
so the integral does not wind up (conditional integration).
"""
from __future__ import annotations

import numpy as np

from .gains import Gains


class ZeroPowerLaw:
    """State feedback with integral action on the coil current difference."""

    def __init__(self, gains: Gains) -> None:
        self.g = gains
        self.limit = gains.dv_limit
        self.reset()

    def reset(self) -> None:
        self.d = np.zeros(2)            # command applied now (previous output) [V]
        self.q_offset = np.zeros(2)     # integral absorbed while saturated [A*s]
        self._q_last: np.ndarray | None = None
        self.saturated = False
        self.saturated_count = 0

    def update(self, z_hat: np.ndarray) -> np.ndarray:
        """Command [V] for the 8-state estimate ``z_hat``; applied from the next sample."""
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
        self.d = u
        return u
