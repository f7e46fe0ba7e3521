"""State observer core (no ROS): the paper's layout.

Per sample ``k`` it takes the measurement ``[Δi_a, Δi_b, y_a, y_b]`` (SI) and returns the
8-state vector ``[Δi, ẏ, q, y]``: Δi is the measurement itself, q the digital integral of
the measured currents (never estimated: filtering it would turn the integral into a lag),
ẏ and filtered y come from a current-form observer of the mechanical states driven by the
measured currents. Position readings that fail the checks of :mod:`.sensor_check` are not
used (the observer coasts on its prediction); missing samples are predicted through.
"""
from __future__ import annotations

import numpy as np

from .gains import Gains
from .sensor_check import SensorLimits, SensorMonitor


class StateObserver:
    """Observer for velocities and filtered positions; integrators of measured current."""

    def __init__(self, gains: Gains, limits: SensorLimits | None = None) -> None:
        self.g = gains
        self.limits = limits or SensorLimits()
        self.reset()

    def reset(self) -> None:
        self.x_post = np.zeros(4)    # x̂_m[k] = [ẏ_a, ẏ_b, y_a, y_b]
        self.q = np.zeros(2)         # q[k] = T·Σ_{j<k} Δi[j]
        self._last_di: np.ndarray | None = None
        self.monitor = SensorMonitor(self.limits)
        self.valid = np.ones(2, dtype=bool)    # position channels used at the last sample

    def coast(self, n: int) -> None:
        """Predict through ``n`` missing samples (the last measured Δi held)."""
        if self._last_di is None or n <= 0:
            return
        g = self.g
        for _ in range(n):
            self.x_post = g.Phi @ self.x_post + (g.G0 + g.G1) @ self._last_di
            self.q = self.q + g.period * self._last_di
        self.monitor.missing(n)

    def update(self, meas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Process sample k.

        Parameters
        ----------
        meas : (4,) array
            Measured ``[Δi_a, Δi_b, y_a, y_b]`` [A, A, m, m] at ``t_k``.

        Returns
        -------
        z_hat : (8,) array
            ``[Δi_a, Δi_b, ẏ_a, ẏ_b, q_a, q_b, y_a, y_b]`` at ``t_k``.
        innovation : (2,) array
            Position prediction error ``y − C·x̄`` [m].
        """
        g = self.g
        di, y = meas[0:2], meas[2:4]
        if self._last_di is None:
            prior = np.array([0.0, 0.0, y[0], y[1]])
        else:
            prior = g.Phi @ self.x_post + g.G0 @ self._last_di + g.G1 @ di
            self.q = self.q + g.period * self._last_di
        innovation = y - g.C @ prior
        self.valid = self.monitor.check(y, innovation if self._last_di is not None else None)
        self.x_post = prior + g.L[:, self.valid] @ innovation[self.valid]
        self._last_di = np.array(di, dtype=float)
        z = np.empty(8)
        z[0:2] = di
        z[2:4] = self.x_post[0:2]
        z[4:6] = self.q
        z[6:8] = self.x_post[2:4]
        return z, innovation
