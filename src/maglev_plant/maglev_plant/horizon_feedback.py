"""Plant-side feedback while the plant runs on the command horizon (no ROS), used by
:class:`~maglev_plant.watchdog.CommandHold` in the simulator, the board emulator and the
offline simulation (docs/design.md, "Command horizon").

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
COLUMNS = [0, 1, 2, 3, 6, 7]      # of K (2, 10) over [di_a, di_b, vy_a, vy_b, q_a, q_b, y_a,
#                                   y_b, d_a, d_b]: the current, velocity and position ones
GAIN_SHAPE = (2, 6)               # the plant side's gain: rows dv_a, dv_b over the deviation
#                                   [di_a, di_b, vy_a, vy_b, y_a, y_b]


class FeedbackGainError(ValueError):
    """A plant-side feedback gain of the wrong size or with a non-finite entry."""


def plant_side_gain(gain_matrix: np.ndarray) -> np.ndarray:
    """The plant side's (2, 6) gain from the zero-power law's ``K`` (2, 10)
    (``ZeroPowerLaw.gain_matrix``, ``Gains.K``): its current, velocity and position
    columns."""
    return np.asarray(gain_matrix, dtype=float)[:, COLUMNS].copy()


class HorizonFeedback:
    """The correction of one horizon run (call :meth:`reset` when the run ends).

    Parameters
    ----------
    gain : (2, 6) array
        The plant side's gain, :func:`plant_side_gain` of the law's ``K`` [V/A, V·s/m, V/m].
    period : float
        Sample period [s].
    limit : float
        The command limit [V]; the corrected command is clipped to ±limit.
    """

    def __init__(self, gain: np.ndarray, period: float, limit: float,
                 time_constant: float = DERIVATIVE_TIME_CONSTANT) -> None:
        g = np.asarray(gain, dtype=float)
        if g.size != 12 or not np.isfinite(g).all():
            raise FeedbackGainError(f'horizon feedback gain: {g.size} values '
                                    f'{np.round(g.ravel(), 3).tolist()}; give 12 finite ones, '
                                    'rows dv_a, dv_b over [di_a, di_b, vy_a, vy_b, y_a, y_b] '
                                    '(plant_side_gain of the law\'s K)')
        self.gain = g.reshape(GAIN_SHAPE).copy()
        self.period = float(period)
        self.limit = float(limit)
        self._alpha = period / (time_constant + period)
        self.reset()

    @classmethod
    def from_parameter(cls, values, period: float, limit: float) -> HorizonFeedback | None:
        """From a node's 12-value parameter (row-major, as :func:`plant_side_gain`); None
        when every value is 0: no feedback (the default)."""
        g = np.asarray(list(values), dtype=float)
        if g.size == 12 and not g.any():
            return None
        return cls(g, period, limit)

    def reset(self) -> None:
        """Forget the deviation's history (the next run starts with zero velocity)."""
        self._last_y: np.ndarray | None = None
        self._velocity = np.zeros(2)

    def corrected(self, dv: np.ndarray, measured: np.ndarray, offsets: np.ndarray,
                  predicted: np.ndarray, offset: int) -> np.ndarray:
        """The command [V] to apply instead of the horizon's ``dv``.

        ``measured``: this sample's ``[Δi_a, Δi_b, y_a, y_b]`` [A, m]; ``predicted``
        (len(offsets), 4): what the horizon expected at its points; ``offset``: this
        sample's offset from the horizon's base (held at the last point beyond it). A
        horizon without a finite expectation (the controller's safe state) returns ``dv``
        itself: nothing to follow."""
        if not np.isfinite(predicted).all():
            return dv                            # a safe-state horizon: nothing to follow
        o = int(min(max(offset, offsets[0]), offsets[-1]))
        e = np.asarray(measured, dtype=float) - interpolate(offsets, predicted, o)
        ey = e[2:]
        if self._last_y is not None:
            self._velocity += self._alpha * ((ey - self._last_y) / self.period
                                             - self._velocity)
        self._last_y = ey
        dev = np.concatenate([e[:2], self._velocity, ey])
        return np.clip(np.asarray(dv, dtype=float) - self.gain @ dev, -self.limit, self.limit)
