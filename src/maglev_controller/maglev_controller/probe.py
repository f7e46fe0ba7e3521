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


@dataclass(frozen=True)
class Probe:
    """A multisine added to the controller's output of one axis (``'a'`` or ``'b'``)."""

    axis: str
    signal: Multisine

    def __post_init__(self) -> None:
        if self.axis not in AXES:
            raise ProbeError(f'probe axis: {self.axis!r}; one of {AXES}')

    @property
    def channel(self) -> int:
        """The axis as an index (0: a, 1: b)."""
        return AXES.index(self.axis)
