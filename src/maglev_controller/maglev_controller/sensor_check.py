"""Plausibility checks of the position sensors (no ROS), used by the observer.

Each sample of each position channel is valid or not:

* implausible: ``|y|`` beyond ``max_abs_position`` (the stops are nearer, so only a
  saturated or broken sensor reads it);
* frozen: ``frozen_samples`` identical readings in a row (a live sensor jitters by several
  converter counts; 0 disables the check for sensors quieter than one count);
* outlier: the innovation (reading minus prediction) beyond ``innovation_gate``, unless
  reading and prediction are both beyond ``contact_position`` (the platform is at a stop,
  where the observer's model, which has no stops, does not hold: a touchdown is not a
  sensor fault);
* missing: the sample never arrived.

The observer coasts (predicts without that channel's correction) through invalid samples.
When ``coast_limit`` of the last ``2 * coast_limit`` samples of a channel were invalid, or
``missing_limit`` samples in a row were missing, the sensor fault is declared and latched:
the estimate is no longer trusted and the controller goes to its safe state. After that the
observer corrects with every plausible reading again, so its (unused) output stays bounded.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SensorLimits:
    max_abs_position: float = 6e-3   # m
    innovation_gate: float = 2e-4    # m
    frozen_samples: int = 10         # samples (0: off)
    coast_limit: int = 20            # samples
    contact_position: float = 3.6e-3  # m
    missing_limit: int = 100         # samples in a row (as the plant's watchdog: stalls)

    @classmethod
    def for_rig(cls, rig, **overrides) -> 'SensorLimits':
        """Defaults scaled to a rig: implausible beyond 1.5 x the touchdown stops, in
        contact beyond 0.9 x."""
        return cls(**{'max_abs_position': 1.5 * rig.stops.lateral,
                      'contact_position': 0.9 * rig.stops.lateral, **overrides})


class SensorMonitor:
    """Per-channel validity, coasting count and the latched fault."""

    def __init__(self, limits: SensorLimits) -> None:
        self.limits = limits
        n = max(1, 2 * limits.coast_limit)
        self._window = [deque(maxlen=n), deque(maxlen=n)]
        self._last = np.full(2, np.nan)
        self._same = np.zeros(2, dtype=int)
        self.invalid_total = np.zeros(2, dtype=int)
        self.missing_total = 0
        self.missing_run = 0
        self.fault = False
        self.reason = ''

    def missing(self, n: int) -> None:
        """``n`` more samples in a row never arrived (predicted through). Not invalid
        readings: they count against ``missing_limit``, not the coasting window."""
        self.missing_total += n
        self.missing_run += n
        if self.missing_run >= self.limits.missing_limit and not self.fault:
            self._declare(f'{self.missing_run} measurement samples missing in a row')

    def check(self, y: np.ndarray, innovation: np.ndarray | None) -> np.ndarray:
        """Validity of the two position readings ``y`` [m] given their ``innovation`` [m]
        (None at the first sample); updates the fault state."""
        lim = self.limits
        self.missing_run = 0
        valid = np.ones(2, dtype=bool)
        for ch in range(2):       # two channels: plain floats beat numpy calls here
            yc = float(y[ch])
            ok = abs(yc) <= lim.max_abs_position
            same = yc == self._last[ch]
            self._same[ch] = self._same[ch] + 1 if same else 0
            self._last[ch] = yc
            if not self.fault:
                if innovation is not None:
                    e = float(innovation[ch])
                    at_stop = (abs(yc) > lim.contact_position
                               and abs(yc - e) > lim.contact_position)
                    ok = ok and (abs(e) <= lim.innovation_gate or at_stop)
                if lim.frozen_samples > 0:
                    ok = ok and self._same[ch] < lim.frozen_samples - 1
                self._window[ch].append(not ok)
            valid[ch] = ok
            self.invalid_total[ch] += int(not ok)
        if not self.fault:
            self._check_window()
        return valid

    def _check_window(self) -> None:
        if self.fault:
            return
        for ch, name in enumerate(('y_a', 'y_b')):
            bad = sum(self._window[ch])
            if bad >= self.limits.coast_limit:
                self._declare(f'position sensor {name}: {bad} of the last '
                              f'{len(self._window[ch])} samples invalid')
                return

    def _declare(self, reason: str) -> None:
        self.fault, self.reason = True, reason
