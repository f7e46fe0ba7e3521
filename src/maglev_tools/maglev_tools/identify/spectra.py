"""A periodic record averaged period by period at its excited frequencies (no ROS).

The probe and the identification scenario's load repeat with one period, so in steady
state every signal of the loop does too, and what does not repeat is noise. Each whole
period (after the transient, and none in which the plant did not apply every answer on
time) gives one DFT of the inputs (the command answering each sample, the load from it)
and of the outputs (current differences and positions); their means over the periods are
the loop's periodic response with the noise's variance divided by the number of periods,
and that variance, estimated from the spread between periods, weights the fit
(:mod:`.fit`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class IdentifyError(ValueError):
    """A record that cannot be identified from (what is missing and what would do)."""


@dataclass(frozen=True)
class Spectra:
    """The averaged DFTs at the excited bins: ``inputs`` (M, 4) [dv_a, dv_b, F_y, M_z] and
    ``outputs`` (M, 4) [Δi_a, Δi_b, y_a, y_b]; ``variance`` (M, 4): of each mean output."""

    freq_hz: np.ndarray
    inputs: np.ndarray
    outputs: np.ndarray
    variance: np.ndarray
    periods: int
    left_out: int

    @staticmethod
    def combine(parts: list[Spectra]) -> Spectra:
        """Several records (bags) side by side: their bins stacked."""
        return Spectra(*(np.concatenate([getattr(p, f) for p in parts]) for f in
                         ('freq_hz', 'inputs', 'outputs', 'variance')),
                       sum(p.periods for p in parts), sum(p.left_out for p in parts))


def periodic_bins(x: np.ndarray, period: int, rel: float = 1e-6) -> np.ndarray:
    """The DFT bins (1 .. period/2 − 1) of one period of ``x`` (period, C) above ``rel`` of
    its largest, over all columns."""
    spec = np.abs(np.fft.rfft(x, axis=0))[1:period // 2]
    big = spec.max()
    if big == 0:
        return np.zeros(0, int)
    return np.flatnonzero((spec > rel * big).any(axis=1)) + 1


def averaged(inputs: np.ndarray, outputs: np.ndarray, ok: np.ndarray, start: int,
             period: int, bins: np.ndarray, sample_s: float, skip: int = 1) -> Spectra:
    """The means over the whole periods from ``start`` (after ``skip``) in which every
    sample is ``ok``, at ``bins``."""
    inputs, outputs = np.asarray(inputs, float)[start:], np.asarray(outputs, float)[start:]
    ok = np.asarray(ok, bool)[start:]
    whole = len(inputs) // period
    rows = np.arange(skip, whole)
    rows = rows[np.array([ok[r * period:(r + 1) * period].all() and
                          np.isfinite(inputs[r * period:(r + 1) * period]).all() and
                          np.isfinite(outputs[r * period:(r + 1) * period]).all()
                          for r in rows], bool)] if len(rows) else rows
    if len(rows) < 4:
        raise IdentifyError(f'{len(rows)} whole periods of {period} samples with every '
                            f'answer applied on time (of {max(0, whole - skip)} after the '
                            f'first {skip}); at least 4 are needed: a longer run')

    def dft(x: np.ndarray) -> np.ndarray:
        seg = x[:whole * period].reshape(whole, period, -1)[rows]
        return np.fft.rfft(seg, axis=1)[:, bins, :]
    fu, fy = dft(inputs), dft(outputs)
    var = fy.var(axis=0, ddof=1) / len(rows)
    return Spectra(np.asarray(bins) / (period * sample_s), fu.mean(axis=0), fy.mean(axis=0),
                   np.maximum(var, 1e-300), len(rows), max(0, whole - skip) - len(rows))
