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

from . import kernel
from .gains import Gains
from .sensor_check import SensorLimits, SensorMonitor

REACQUIRE_AFTER = 20   # samples missing in a row (20 ms at 1 kHz: the unstable mode ×1.8)


class StateObserver:
    """Observer for velocities and filtered positions; integrators of measured current.
    The arithmetic is :func:`.kernel.observer_update` (state in ``s``, see there)."""

    def __init__(self, gains: Gains, limits: SensorLimits | None = None) -> None:
        self.g = gains
        self.limits = limits or SensorLimits()
        self._m = tuple(np.ascontiguousarray(a, dtype=float)
                        for a in (gains.Phi, gains.G0, gains.G1, gains.C, gains.L))
        self._G = np.ascontiguousarray(gains.G0 + gains.G1, dtype=float)
        self.reset()
        self.update(np.zeros(4))      # compile (or load the cached kernels) now, not mid-run
        self.coast(1)
        self.reset()

    def reset(self) -> None:
        self.s = np.zeros(kernel.N_OBS)
        self.reacquired = 0      # gaps after which the estimate was re-initialised
        self._missing_run = 0    # samples missing since the last update
        self._started = False    # a sample was processed since the reset
        self.monitor = SensorMonitor(self.limits)
        self.valid = np.ones(2, dtype=np.bool_)  # position channels used at the last sample

    @property
    def matrices(self) -> tuple[np.ndarray, ...]:
        """(Phi, G0, G1, C, L) as the kernels take them (contiguous float64)."""
        return self._m

    @property
    def x_post(self) -> np.ndarray:
        """x̂_m[k] = [ẏ_a, ẏ_b, y_a, y_b]."""
        return self.s[kernel.OBS_X:kernel.OBS_X + 4].copy()

    @property
    def q(self) -> np.ndarray:
        """q[k] = T·Σ_{j<k} Δi[j] [A*s]."""
        return self.s[kernel.OBS_Q:kernel.OBS_Q + 2].copy()

    def coast(self, n: int) -> None:
        """Predict through ``n`` missing samples (the last measured Δi held). After a gap
        of ``REACQUIRE_AFTER`` samples or more (a stall of the computer side, which the
        plant side rode through on the command horizon) the prediction of the unstable
        mechanics is no longer worth correcting: the next measurement re-initialises the
        positions (velocities from 0), without the outlier gate, as at the first sample.
        The integrals keep integrating the last measured current through the gap."""
        if not self._started or n <= 0:
            return
        if self.s[kernel.OBS_STARTED] != 0.0:
            kernel.observer_coast(self.s, self._m[0], self._G, self.g.period, int(n))
        else:                    # re-acquiring: the integrals only
            self.s[kernel.OBS_Q:kernel.OBS_Q + 2] += (self.g.period * n
                                                      * self.s[kernel.OBS_DI:kernel.OBS_DI + 2])
        self.monitor.missing(n)
        self._missing_run += n
        if self._missing_run >= REACQUIRE_AFTER:
            self.s[kernel.OBS_STARTED] = 0.0
            self.reacquired += 1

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
        self._missing_run = 0
        self._started = True
        z, innov = np.empty(8), np.empty(2)
        valid = np.ones(2, dtype=np.bool_)
        mon = self.monitor
        Phi, G0, G1, C, L = self._m
        kernel.observer_update(self.s, Phi, G0, G1, C, L, self.g.period,
                               np.asarray(meas, dtype=float), mon.mi, mon.mf, mon.win,
                               mon.lim, z, innov, valid)
        self.valid = valid
        return z, innov
