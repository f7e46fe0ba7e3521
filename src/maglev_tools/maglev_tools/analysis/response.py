"""The loop's frequency response measured with a probe at the plant input (no ROS).

With a probe ``r`` added to the controller's own command ``u_own`` of one axis, the plant
gets ``u = u_own + r``. Broken there (the other axis closed), the loop transfer ``L`` gives
``u_own = −L·u``, so at each excited frequency ``L = −U_own/U``, the input sensitivity
``S = U/R`` and ``T = 1 − S = −U_own/R``. The probe is a multisine
(:class:`maglev_controller.probe.Multisine`): each whole period after the first ``skip``
gives one DFT of both signals; ``L`` is the ratio of their means over the periods, and
the coherence at a bin, ``|mean U|² / mean |U|²``, is 1 for a response that repeats
exactly and falls as noise and disturbances (uncorrelated with the probe) take over.
The margins are read from ``L`` at the excited bins as from a Bode plot.

From a record (:func:`measure_record`) nothing about the probe needs to be known: its
start, period and bins per axis are read from the recorded probe itself
(:func:`excitation`), which repeats exactly, period after period.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from maglev_controller.probe import AXES, Multisine


class ResponseError(ValueError):
    """Too few samples, or signals that do not fit the probe."""


@dataclass(frozen=True)
class LoopResponse:
    """The measured loop at the probe's frequencies."""

    freq_hz: np.ndarray      # (M,)
    loop: np.ndarray         # (M,) complex: L
    sensitivity: np.ndarray  # (M,) complex: S = U/R
    coherence: np.ndarray    # (M,) of U with the probe, 0..1
    periods: int             # whole periods averaged
    left_out: int = 0        # whole periods after the skipped ones left out (not applied)

    @property
    def complementary(self) -> np.ndarray:
        """T = 1 − S (complex)."""
        return 1.0 - self.sensitivity


@dataclass(frozen=True)
class Excitation:
    """What a recorded probe excited: from sample ``start`` on, period ``period`` samples,
    the DFT bins of each probed axis (the fields of a Multisine that :func:`measure` uses)."""

    start: int
    period: int
    bins_of: dict[str, tuple[int, ...]]
    one: np.ndarray | None = None     # (period, 2) one period of the probe [V]

    def deviant(self, probe: np.ndarray) -> np.ndarray:
        """(N,) bool: the samples from ``start`` on whose recorded probe is not the period's
        (less was added at the actuator limit); NaN rows are not."""
        x = np.asarray(probe, dtype=float)
        k = np.arange(len(x))
        out = np.zeros(len(x), bool)
        late = k >= self.start
        ref = self.one[(k[late] - self.start) % self.period]
        tol = 1e-9 * np.abs(self.one).max()
        out[late] = np.any(np.abs(x[late] - ref) > tol, axis=1)
        return out

    def fill(self, probe: np.ndarray) -> np.ndarray:
        """``probe`` (N, 2) with its NaN rows from sample ``start`` on filled from
        ``one`` (the probe repeats exactly), zero before."""
        out = np.array(probe, dtype=float)
        k = np.arange(len(out))
        gap = np.isnan(out).any(axis=1)
        out[gap & (k < self.start)] = 0.0
        late = gap & (k >= self.start)
        out[late] = self.one[(k[late] - self.start) % self.period]
        return out

    def axis(self, name: str) -> Excitation:
        """The excitation of one axis (its ``bins``)."""
        return Excitation(self.start, self.period, {name: self.bins_of[name]}, self.one)

    @property
    def bins(self) -> tuple[int, ...]:
        (only,) = self.bins_of.values()
        return only

    def frequencies_hz(self, sample_s: float) -> np.ndarray:
        return np.asarray(self.bins, dtype=float) / (self.period * sample_s)


MAX_DEVIANT = 0.01    # share of a recorded probe's samples that may differ from its period


def excitation(probe: np.ndarray, min_periods: int = 2) -> Excitation:
    """Start, period and bins of a recorded probe (``probe``: (N, 2) [V] per sample, zero
    where none was added, NaN where none was recorded): the first nonzero sample, the
    shortest shift under which the rest repeats (to 1e-9 of its peak, NaN rows left out,
    all but :data:`MAX_DEVIANT` of the samples: the controller records the probe as it
    was added, and at the actuator limit less was), one period (the median over the
    periods), and per axis the bins of that period above 1e-6 of the largest."""
    probe = np.asarray(probe, dtype=float)
    on = np.flatnonzero(np.any(np.nan_to_num(probe) != 0.0, axis=1))
    if not on.size:
        raise ResponseError('the probe is zero throughout: no probing run (run with the '
                            'controller\'s probe_axes set, e.g. --param '
                            'controller.probe_axes=a)')
    x = probe[on[0]:]
    tol = 1e-9 * np.nanmax(np.abs(x))

    def repeats(d: np.ndarray) -> bool:
        bad = np.any(np.abs(d) > tol, axis=1)          # NaN compares False: left out
        return bool(bad.sum() <= MAX_DEVIANT * len(d))
    for n in range(8, len(x) // min_periods + 1):
        head = min(len(x) - n, 400)
        if repeats(x[n:n + head] - x[:head]) and repeats(x[n:] - x[:-n]):
            break
    else:
        raise ResponseError(f'the probe does not repeat within {len(x) // min_periods} samples '
                            f'({len(x)} recorded from its start): {min_periods} whole periods '
                            'are needed')
    whole = len(x) // n
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)       # an all-NaN phase: below
        one = np.nanmedian(x[:whole * n].reshape(whole, n, -1), axis=0)
    if np.isnan(one).any():
        raise ResponseError('the probe is missing at the same place in every period')
    spectrum = np.abs(np.fft.rfft(one, axis=0))
    bins = {}
    for i, a in enumerate(AXES):
        big = spectrum[:, i].max()
        if big > 0:
            bins[a] = tuple(int(b) for b in np.flatnonzero(spectrum[:, i] > 1e-6 * big))
    return Excitation(int(on[0]), n, bins, one)


def measure_record(own: np.ndarray, probe: np.ndarray, sample_s: float, skip: int = 1,
                   applied: np.ndarray | None = None) -> dict[str, LoopResponse]:
    """Every probed axis's loop from a record: ``own`` the controllers' own commands and
    ``probe`` what was added, (N, 2) [V] per sample from sample 0 (the plant got the sum);
    ``applied``: (N,) bool, whether the plant applied each sample's answer on time (the
    periods with one that it did not are left out)."""
    ex = excitation(probe)
    s = slice(ex.start, None)
    good = None if applied is None else applied[s]
    return {a: measure(own[s, i], probe[s, i], ex.axis(a), sample_s, skip, good)
            for i, a in enumerate(AXES) if a in ex.bins_of}


def measure(own: np.ndarray, probe: np.ndarray, signal: Multisine | Excitation,
            sample_s: float, skip: int = 1, applied: np.ndarray | None = None
            ) -> LoopResponse:
    """``own``: the controller's command of the probed axis [V] per sample; ``probe``: what
    was added to it [V] (the plant got ``own + probe``), both from the probe's first sample.
    The first ``skip`` periods (the transient) are left out, and so is every period in
    which ``applied`` (per sample, if given) says the plant did not apply the answer on
    time: the loop was not closed through the recorded command there (a stall, the board's
    warm-up), and one such period biases the low frequencies, where the plant input is
    20-25 dB below the probe."""
    n = signal.period
    own, probe = np.asarray(own, dtype=float), np.asarray(probe, dtype=float)
    if own.shape != probe.shape or own.ndim != 1:
        raise ResponseError(f'own and probe: {own.shape} and {probe.shape} samples; two '
                            'series of equal length')
    whole = len(own) // n - skip
    if whole < 2:
        raise ResponseError(f'{len(own)} samples are {len(own) // n} probe periods of {n}; '
                            f'at least {skip + 2} (skip {skip}, then two to average)')
    rows = np.arange(skip, skip + whole)
    if applied is not None:
        ok = np.asarray(applied[:len(own)], bool)
        ok = np.concatenate([ok, np.zeros(len(own) - len(ok), bool)])
        rows = rows[ok[:(skip + whole) * n].reshape(-1, n)[skip:].all(axis=1)]
        if len(rows) < 2:
            raise ResponseError(f'{whole - len(rows)} of {whole} probe periods hold samples '
                                'the plant did not apply on time (a stall, a warm-up); at '
                                'least two whole periods without are needed: a longer run')
    bins = np.asarray(signal.bins)

    def dft(x: np.ndarray) -> np.ndarray:
        return np.fft.rfft(x[:(skip + whole) * n].reshape(-1, n)[rows], axis=1)[:, bins]
    fu, fo, fr = dft(own + probe), dft(own), dft(probe)
    mu, mo, mr = fu.mean(axis=0), fo.mean(axis=0), fr.mean(axis=0)
    coherence = np.abs(mu) ** 2 / np.maximum(np.mean(np.abs(fu) ** 2, axis=0), 1e-300)
    return LoopResponse(signal.frequencies_hz(sample_s), -mo / mu, mu / mr, coherence,
                        len(rows), whole - len(rows))


def margins(freq_hz: np.ndarray, loop: np.ndarray) -> dict[str, Any]:
    """Gain crossover [Hz], phase margin [deg] and delay margin [s] there, and the gain
    margins (lower, upper: the factors on the loop gain at the phase crossovers, below and
    above 1) of a loop known at ``freq_hz``, interpolated between the points (magnitude in
    dB and phase over log frequency). Keys are missing where the band holds no crossing."""
    f = np.asarray(freq_hz, dtype=float)
    lf = np.log(f)
    db = 20 * np.log10(np.abs(loop))
    ph = np.degrees(np.unwrap(np.angle(loop)))
    out: dict[str, Any] = {}
    for i in np.flatnonzero(np.diff(np.sign(db)) != 0):
        w = db[i] / (db[i] - db[i + 1])                  # where |L| = 1 (0 dB)
        fc = float(np.exp(lf[i] + w * (lf[i + 1] - lf[i])))
        phase = ph[i] + w * (ph[i + 1] - ph[i])
        pm = (phase + 180.0 + 180.0) % 360.0 - 180.0     # to -180 deg, wrapped
        if 'phase_margin_deg' not in out or abs(pm) < abs(out['phase_margin_deg']):
            out.update(crossover_hz=fc, phase_margin_deg=float(abs(pm)),
                       delay_margin_s=float(np.radians(abs(pm)) / (2 * np.pi * fc)))
    lower, upper = [], []
    shifted = (ph + 180.0) / 360.0                        # integer at -180 deg (mod 360)
    for i in np.flatnonzero(np.floor(shifted[:-1]) != np.floor(shifted[1:])):
        edge = np.floor(max(shifted[i], shifted[i + 1]))
        w = (edge - shifted[i]) / (shifted[i + 1] - shifted[i])
        gain = 10 ** ((db[i] + w * (db[i + 1] - db[i])) / 20)
        (lower if gain > 1 else upper).append(1.0 / gain)
    if lower:
        out['gain_margin_lower'] = float(max(lower))
    if upper:
        out['gain_margin_upper'] = float(min(upper))
    return out


def format_response(r: LoopResponse, axis: str, predicted: np.ndarray | None = None,
                    designed: dict[str, Any] | None = None) -> str:
    """The measured margins beside the designed ones (if given), and every fifth bin."""
    got = margins(r.freq_hz, r.loop)
    want = dict(designed or {})
    if 'crossover_rad_s' in want:                 # verify.loop_margins gives rad/s
        want['crossover_hz'] = want['crossover_rad_s'] / (2 * np.pi)
    left = f' ({r.left_out} left out: not applied on time)' if r.left_out else ''
    lines = [f'loop at the plant input of axis {axis} (the other closed), {r.periods} probe '
             f'periods averaged{left}, coherence {r.coherence.min():.3f} or more:']

    def row(name, key, fmt, conv=lambda v: v):
        a = fmt.format(conv(got[key])) if key in got else '-'
        b = fmt.format(conv(want[key])) if key in want else '-'
        lines.append(f'  {name:<22} measured {a:>10}   designed {b:>10}')
    def db(v):
        return 20 * np.log10(v)

    row('gain crossover [Hz]', 'crossover_hz', '{:.2f}')
    row('phase margin [deg]', 'phase_margin_deg', '{:.1f}')
    row('delay margin [ms]', 'delay_margin_s', '{:.2f}', lambda v: v * 1e3)
    row('gain margin lower [dB]', 'gain_margin_lower', '{:+.1f}', db)
    row('gain margin upper [dB]', 'gain_margin_upper', '{:+.1f}', db)
    lines.append('  f [Hz]     |L| [dB]  phase [deg]  coherence'
                 + ('   design |L| [dB]  phase [deg]' if predicted is not None else ''))
    for i in range(0, len(r.freq_hz), 5):
        line = (f'  {r.freq_hz[i]:7.2f}  {20 * np.log10(abs(r.loop[i])):+9.2f}  '
                f'{np.degrees(np.angle(r.loop[i])):+11.1f}  {r.coherence[i]:9.3f}')
        if predicted is not None:
            line += (f'   {20 * np.log10(abs(predicted[i])):+15.2f}  '
                     f'{np.degrees(np.angle(predicted[i])):+11.1f}')
        lines.append(line)
    return '\n'.join(lines)
