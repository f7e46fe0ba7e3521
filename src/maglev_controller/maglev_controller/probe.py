"""Probing signals for measuring the loop (no ROS): a periodic multisine added to the
controller's output at the plant input of one axis.

A multisine of period ``N`` samples excites exactly the DFT bins it names, so the loop's
response at those frequencies is read from whole periods without leakage, and the spread
between periods says how much of what was measured is noise (the coherence,
:mod:`maglev_tools.analysis.response`). The phases are random (from ``seed``) and the sum
is scaled so that its peak is ``amplitude``: the rig's voltage margin bounds the probe.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

AXES = ('a', 'b')


class ProbeError(ValueError):
    """A probe that cannot be made (the field, the value and what would do)."""


@dataclass(frozen=True)
class Multisine:
    """A sum of cosines at DFT bins ``bins`` of a period of ``period`` samples, peak
    ``amplitude`` [V]."""

    period: int
    bins: tuple[int, ...]
    amplitude: float
    seed: int = 0
    _one: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n, bins = self.period, tuple(int(b) for b in self.bins)
        if n < 8:
            raise ProbeError(f'probe period: {n} samples; at least 8')
        if not bins or list(bins) != sorted(set(bins)) or bins[0] < 1 or bins[-1] >= n / 2:
            raise ProbeError(f'probe bins: {bins}; distinct, ascending, from 1 to below '
                             f'{n // 2} (half the period: the Nyquist frequency)')
        if not (np.isfinite(self.amplitude) and self.amplitude > 0):
            raise ProbeError(f'probe amplitude: {self.amplitude} V; a positive number')
        phases = np.random.default_rng(self.seed).uniform(0.0, 2 * np.pi, len(bins))
        k = np.arange(n)
        one = np.cos(2 * np.pi * np.outer(k, bins) / n + phases).sum(axis=1)
        object.__setattr__(self, 'bins', bins)
        object.__setattr__(self, '_one', self.amplitude * one / np.max(np.abs(one)))

    @classmethod
    def log_spaced(cls, period: int, count: int, f_lo_hz: float, f_hi_hz: float,
                   sample_s: float, amplitude: float, seed: int = 0) -> Multisine:
        """About ``count`` bins spread logarithmically from ``f_lo_hz`` to ``f_hi_hz``
        (rounded to the bins of the period; fewer where bins coincide at low frequency)."""
        df = 1.0 / (period * sample_s)
        lo, hi = max(1, round(f_lo_hz / df)), min(period // 2 - 1, round(f_hi_hz / df))
        if hi <= lo:
            raise ProbeError(f'probe band {f_lo_hz:g}-{f_hi_hz:g} Hz: no bins of a '
                             f'{period}-sample period ({df:g} Hz apart) in it')
        bins = np.unique(np.round(np.geomspace(lo, hi, count)).astype(int))
        return cls(period, tuple(int(b) for b in bins), amplitude, seed)

    def values(self) -> np.ndarray:
        """One period [V] (a copy)."""
        return self._one.copy()

    def at(self, k: int) -> float:
        """The probe at sample ``k`` [V]."""
        return float(self._one[k % self.period])

    def frequencies_hz(self, sample_s: float) -> np.ndarray:
        """The excited frequencies [Hz] at a sample period of ``sample_s`` [s]."""
        return np.asarray(self.bins, dtype=float) / (self.period * sample_s)


AXES_CHOICES = ('a', 'b', 'ab')
PERIOD_S = 2.0          # default multisine period [s]: 0.5 Hz between excited frequencies
FREQUENCIES = 40        # default number of excited frequencies (per probe, shared by axes)


@dataclass(frozen=True)
class Probe:
    """Multisines added to the controller's output from sample ``start`` on: one per probed
    axis (``signals``: axis name -> its multisine). Two axes probed at once get disjoint
    bins of one period (alternate frequencies of one log-spaced set), so at each excited
    frequency only one axis is excited and each loop is measured with the other closed."""

    signals: dict[str, Multisine]
    start: int = 0          # sample index the probe starts at (stamp / sample period)

    def __post_init__(self) -> None:
        if not self.signals or set(self.signals) - set(AXES):
            raise ProbeError(f'probe axes: {sorted(self.signals)}; one or both of {AXES}')
        if len({s.period for s in self.signals.values()}) != 1:
            raise ProbeError('probe: both axes\' multisines need one period')
        if self.start < 0:
            raise ProbeError(f'probe start: sample {self.start}; zero or later')

    @classmethod
    def make(cls, axes: str, amplitude: float, sample_s: float, period_s: float = PERIOD_S,
             band_hz: tuple[float, float] | None = None, count: int = FREQUENCIES,
             start: int = 0, seed: int = 0, limit: float | None = None) -> Probe:
        """The standard probe: ``count`` log-spaced frequencies per axis over ``band_hz``
        (default from 1/period to 0.45 of the sample rate) with a period of ``period_s``
        [s], peak ``amplitude`` [V] on each axis in ``axes`` ('a', 'b' or 'ab'). ``limit``: the
        actuator's limit [V]; the probe may take at most half of it (the rest is the
        controller's)."""
        if axes not in AXES_CHOICES:
            raise ProbeError(f'probe axes: {axes!r}; one of {AXES_CHOICES}')
        if limit is not None and not amplitude <= 0.5 * limit:
            raise ProbeError(f'probe amplitude: {amplitude:g} V is more than half the '
                             f'actuator limit ({limit:g} V): the controller needs the rest; '
                             f'at most {0.5 * limit:g} V')
        n = int(round(period_s / sample_s))
        lo, hi = band_hz if band_hz is not None else (1.0 / period_s, 0.45 / sample_s)
        base = Multisine.log_spaced(n, count * len(axes), lo, hi, sample_s, amplitude, seed)
        if len(axes) == 1:
            return cls({axes: base}, start)
        if len(base.bins) < 2:
            raise ProbeError(f'probe band {lo:g}-{hi:g} Hz: {len(base.bins)} frequency for two '
                             'axes; widen the band or lengthen the period')
        return cls({ax: Multisine(n, base.bins[i::2], amplitude, seed + i)
                    for i, ax in enumerate(AXES)}, start)

    @property
    def period(self) -> int:
        """Samples per period of the multisines."""
        return next(iter(self.signals.values())).period

    @property
    def axes(self) -> str:
        """The probed axes ('a', 'b' or 'ab')."""
        return ''.join(a for a in AXES if a in self.signals)

    def describe(self, sample_s: float) -> str:
        """One line for a log: axes, start, period, frequencies, peak."""
        sig = list(self.signals.values())
        f = np.concatenate([s.frequencies_hz(sample_s) for s in sig])
        return (f'probe on axis {self.axes} from sample {self.start}: period {self.period} '
                f'samples, {len(f)} frequencies {f.min():g}-{f.max():g} Hz, peak '
                f'{sig[0].amplitude:g} V')

    def at(self, k: int) -> np.ndarray:
        """What is added to the command answering sample ``k`` [V] (dv_a, dv_b); zero
        before ``start``."""
        r = np.zeros(len(AXES))
        if k >= self.start:
            for i, a in enumerate(AXES):
                if a in self.signals:
                    r[i] = self.signals[a].at(k - self.start)
        return r

    def series(self, n: int) -> np.ndarray:
        """``at(k)`` for k = 0..n-1, (n, 2) [V]."""
        out = np.zeros((n, len(AXES)))
        for i, a in enumerate(AXES):
            if a in self.signals and n > self.start:
                out[self.start:, i] = np.resize(self.signals[a].values(), n - self.start)
        return out
