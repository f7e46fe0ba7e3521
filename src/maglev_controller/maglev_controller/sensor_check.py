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

import dataclasses
from dataclasses import dataclass

import numpy as np

from . import kernel


@dataclass(frozen=True)
class SensorLimits:
    max_abs_position: float = 6e-3   # m
    innovation_gate: float = 2e-4    # m
    frozen_samples: int = 10         # samples (0: off)
    coast_limit: int = 20            # samples
    contact_position: float = 3.6e-3  # m
    missing_limit: int = 200         # samples in a row: beyond the command horizon (150),
    #                                  so a stall the loop rides through is no sensor fault

    @classmethod
    def for_rig(cls, rig, **overrides) -> SensorLimits:
        """Defaults scaled to a rig: implausible beyond 1.5 x the touchdown stops, in
        contact beyond 0.9 x."""
        return cls(**{'max_abs_position': 1.5 * rig.stops.lateral,
                      'contact_position': 0.9 * rig.stops.lateral, **overrides})


class SensorMonitor:
    """Per-channel validity, coasting count and the latched fault (arithmetic in
    :mod:`.kernel`; its state lives in ``mi``, ``mf``, ``win``)."""

    # the limits in the kernel's order; all but coast_limit (it sizes the window) can change
    ORDER = ('max_abs_position', 'innovation_gate', 'frozen_samples', 'coast_limit',
             'contact_position', 'missing_limit')
    LIVE = tuple(n for n in ORDER if n != 'coast_limit')

    def __init__(self, limits: SensorLimits) -> None:
        self.limits = limits
        self.lim = np.array([getattr(limits, n) for n in self.ORDER], float)
        self.mi = np.zeros(kernel.N_MON, dtype=np.int64)
        self.mf = np.full(2, np.nan)
        self.win = np.zeros((2, max(1, 2 * limits.coast_limit)), dtype=np.int8)

    def set_limit(self, name: str, value: float) -> None:
        """Change one limit from the next sample on (one of :attr:`LIVE`)."""
        if name not in self.LIVE:
            raise ValueError(f'{name} cannot change while running; live: {", ".join(self.LIVE)}')
        typed = type(getattr(self.limits, name))(value)
        self.limits = dataclasses.replace(self.limits, **{name: typed})
        self.lim[self.ORDER.index(name)] = float(value)

    @property
    def fault(self) -> bool:
        return bool(self.mi[kernel.MON_FAULT])

    @property
    def reason(self) -> str:
        """Why the fault was declared ('' before)."""
        code, n = int(self.mi[kernel.MON_REASON]), int(self.mi[kernel.MON_REASON_COUNT])
        if code == 1:
            return f'{n} measurement samples missing in a row'
        if code >= 2:
            return (f'position sensor {kernel.REASONS[code]}: {n} of the last '
                    f'{int(self.mi[kernel.MON_FILL])} samples invalid')
        return ''

    @property
    def invalid_total(self) -> np.ndarray:
        return self.mi[kernel.MON_INVALID:kernel.MON_INVALID + 2].copy()

    @property
    def missing_total(self) -> int:
        return int(self.mi[kernel.MON_MISSING])

    @property
    def missing_run(self) -> int:
        return int(self.mi[kernel.MON_MISSING_RUN])

    def missing(self, n: int) -> None:
        """``n`` more samples in a row never arrived (predicted through). Not invalid
        readings: they count against ``missing_limit``, not the coasting window."""
        kernel.monitor_missing(self.mi, self.lim, int(n))

    def check(self, y: np.ndarray, innovation: np.ndarray | None) -> np.ndarray:
        """Validity of the two position readings ``y`` [m] given their ``innovation`` [m]
        (None at the first sample); updates the fault state."""
        valid = np.ones(2, dtype=np.bool_)
        has = innovation is not None
        kernel.monitor_check(self.mi, self.mf, self.win, self.lim,
                             np.asarray(y, dtype=float),
                             np.asarray(innovation if has else (0.0, 0.0), dtype=float),
                             has, valid)
        return valid
