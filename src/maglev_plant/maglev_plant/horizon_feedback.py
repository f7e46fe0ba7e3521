"""Plant-side feedback while the plant runs on the command horizon (no ROS): an offline
design study, not yet in the graph's plant side or the board (docs/design.md, "Command
horizon").

The horizon is the controller's open-loop prediction; its error grows like exp(p·t) with
the unstable pole p (~30 rad/s), so the horizon alone rides through a 150 ms stall only
about half the time. Here the plant side also corrects the predicted command with the
controller's own state-feedback gains acting on the deviation of what it measures from
what the prediction expected at that sample::

    dv = dv_predicted − K_e · [Δi − Δi_p, v − v_p, y − y_p]

with ``K_e`` the law's columns for the current differences, the velocities and the
positions (not the integrals nor the delayed command), and the velocity deviation taken as
the low-passed difference of the position deviation (the plant side has no observer).
The deviation's dynamics are the plant's own, linear about the predicted trajectory, so
this is the designed loop less its integral action, closed on the plant side.
"""
from __future__ import annotations

import numpy as np

from .watchdog import interpolate

DERIVATIVE_TIME_CONSTANT = 0.002   # s, low-pass of the position deviation's difference
_COLUMNS = [0, 1, 2, 3, 6, 7]     # of K (2, 10) over [di_a, di_b, vy_a, vy_b, q_a, q_b, y_a,
#                                   y_b, d_a, d_b]: the current, velocity and position ones


class HorizonFeedback:
    """The correction of one horizon run (call :meth:`reset` when the run ends).

    Parameters
    ----------
    gain_matrix : (2, 10) array
        The zero-power law's ``K`` (``ZeroPowerLaw.gain_matrix``).
    period : float
        Sample period [s].
    limit : float
        The command limit [V]; the corrected command is clipped to ±limit.
    """

    def __init__(self, gain_matrix: np.ndarray, period: float, limit: float,
                 time_constant: float = DERIVATIVE_TIME_CONSTANT) -> None:
        self.gain = np.asarray(gain_matrix, dtype=float)[:, _COLUMNS].copy()
        self.period = float(period)
        self.limit = float(limit)
        self._alpha = period / (time_constant + period)
        self.reset()

    def reset(self) -> None:
        """Forget the deviation's history (the next run starts with zero velocity)."""
        self._last_y: np.ndarray | None = None
        self._velocity = np.zeros(2)

    def corrected(self, dv: np.ndarray, measured: np.ndarray, offsets: np.ndarray,
                  predicted: np.ndarray, offset: int) -> np.ndarray:
        """The command [V] to apply instead of the horizon's ``dv``.

        ``measured``: this sample's ``[Δi_a, Δi_b, y_a, y_b]`` [A, m]; ``predicted``
        (len(offsets), 4): what the horizon expected at its points; ``offset``: this
        sample's offset from the horizon's base (held at the last point beyond it)."""
        if not np.isfinite(predicted).all():
            return np.asarray(dv, dtype=float)   # a safe-state horizon: nothing to follow
        o = int(min(max(offset, offsets[0]), offsets[-1]))
        e = np.asarray(measured, dtype=float) - interpolate(offsets, predicted, o)
        ey = e[2:]
        if self._last_y is not None:
            self._velocity += self._alpha * ((ey - self._last_y) / self.period
                                             - self._velocity)
        self._last_y = ey
        dev = np.concatenate([e[:2], self._velocity, ey])
        return np.clip(np.asarray(dv, dtype=float) - self.gain @ dev, -self.limit, self.limit)
