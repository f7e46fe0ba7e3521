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

from . import kernel
from .gains import Gains

_D = slice(kernel.LAW_D, kernel.LAW_D + 2)                      # applied command [V]
_Q_OFFSET = slice(kernel.LAW_Q_OFFSET, kernel.LAW_Q_OFFSET + 2)   # integral offset [A*s]
_LAST_Q = slice(kernel.LAW_LAST_Q, kernel.LAW_LAST_Q + 2)


class ZeroPowerLaw:
    """State feedback with integral action on the coil current difference. The arithmetic
    is :func:`.kernel.law_update` (state in ``ls``, see there)."""

    def __init__(self, gains: Gains, saturation_alarm: int = 100) -> None:
        self.g = gains
        self.limit = float(gains.dv_limit)
        self.alarm_samples = max(1, int(saturation_alarm))
        self._K = np.ascontiguousarray(gains.K, dtype=float)
        self.reset()
        self.update(np.zeros(8))      # compile (or load the cached kernel) now, not mid-run
        self.reset()

    def reset(self) -> None:
        self.ls = np.zeros(kernel.N_LAW)

    d = property(lambda self: self.ls[_D].copy(),
                 doc='command applied now (the previous output) [V]')
    q_offset = property(lambda self: self.ls[_Q_OFFSET].copy(),
                        doc='integral absorbed while saturated [A*s]')
    saturated = property(lambda self: bool(self.ls[kernel.LAW_SATURATED]),
                         doc='the last output was clipped')
    saturated_count = property(lambda self: int(self.ls[kernel.LAW_SAT_COUNT]),
                               doc='samples saturated in all')
    saturated_run = property(lambda self: int(self.ls[kernel.LAW_SAT_RUN]),
                             doc='samples saturated in a row')
    alarms = property(lambda self: int(self.ls[kernel.LAW_ALARMS]),
                      doc='saturation episodes longer than the alarm time')
    safe = property(lambda self: bool(self.ls[kernel.LAW_SAFE]), doc='latched in the safe state')

    @property
    def gain_matrix(self) -> np.ndarray:
        """K (2, 10) of ``u = −K·[z; d]`` (read-only view)."""
        return self._K

    @property
    def alarm(self) -> bool:
        """True while the current saturation has lasted the alarm time or longer."""
        return self.saturated_run >= self.alarm_samples

    def enter_safe_state(self) -> None:
        """Latch zero output (until :meth:`reset`)."""
        self.ls[kernel.LAW_SAFE] = 1.0

    def switch(self, gains: Gains, z_hat: np.ndarray) -> None:
        """Use ``gains`` from now on without a bump: at the estimate ``z_hat`` (the newest)
        and the command applied now, the new law gives the output the old one gives. The
        integral offsets (the slots anti-windup uses) are re-initialised to make it so:
        K_new·[z − q_new; d] = K_old·[z − q_old; d], solved for q_new through the new
        gains' integral block. Raises ValueError if that block is singular."""
        K_new = np.ascontiguousarray(gains.K, dtype=float)
        z = np.asarray(z_hat, dtype=float)
        x = np.concatenate([z, self.ls[_D]])
        old = x.copy()
        old[4:6] -= self.ls[_Q_OFFSET]
        block = K_new[:, 4:6]
        if abs(np.linalg.det(block)) < 1e-12 * max(1.0, np.abs(block).max() ** 2):
            raise ValueError('gains: the new integral gains (K columns 4-5) are singular; '
                             'no bumpless switch is possible')
        self.ls[_Q_OFFSET] = np.linalg.solve(block, K_new @ x - self._K @ old)
        self.ls[_LAST_Q] = z[4:6]
        self.g, self._K, self.limit = gains, K_new, float(gains.dv_limit)

    def add_probe(self, r: np.ndarray) -> np.ndarray:
        """A probe ``r`` [V] is added to the output just computed (at the plant input): the
        command applied from the next sample is the output plus ``r`` (within the limit),
        and so is the law's ``d``, the design's delay state (maglev_controller.probe).
        Returns that command; what was added is it minus the output. Without this, the
        loop broken at the plant input is not the design's. In the safe state nothing is
        added: the command stays zero."""
        if self.safe:
            return self.ls[_D].copy()
        self.ls[_D] = np.clip(self.ls[_D] + np.asarray(r, dtype=float), -self.limit, self.limit)
        return self.ls[_D].copy()

    def update(self, z_hat: np.ndarray) -> np.ndarray:
        """Command [V] for the 8-state estimate ``z_hat``; applied from the next sample."""
        u = np.empty(2)
        kernel.law_update(self.ls, self._K, self.limit, float(self.alarm_samples),
                          np.asarray(z_hat, dtype=float), u)
        return u
