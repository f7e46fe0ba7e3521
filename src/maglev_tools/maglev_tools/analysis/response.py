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
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from maglev_controller.probe import Multisine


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

    @property
    def complementary(self) -> np.ndarray:
        """T = 1 − S (complex)."""
        return 1.0 - self.sensitivity


def measure(own: np.ndarray, probe: np.ndarray, signal: Multisine, sample_s: float,
            skip: int = 1) -> LoopResponse:
    """``own``: the controller's command of the probed axis [V] per sample; ``probe``: what
    was added to it [V] (the plant got ``own + probe``), both from the probe's first sample.
    The first ``skip`` periods (the transient) are left out."""
    n = signal.period
    own, probe = np.asarray(own, dtype=float), np.asarray(probe, dtype=float)
    if own.shape != probe.shape or own.ndim != 1:
        raise ResponseError(f'own and probe: {own.shape} and {probe.shape} samples; two '
                            'series of equal length')
    periods = len(own) // n - skip
    if periods < 2:
        raise ResponseError(f'{len(own)} samples are {len(own) // n} probe periods of {n}; '
                            f'at least {skip + 2} (skip {skip}, then two to average)')
    seg = slice(skip * n, (skip + periods) * n)
    bins = np.asarray(signal.bins)
    fu = np.fft.rfft((own[seg] + probe[seg]).reshape(periods, n), axis=1)[:, bins]
    fo = np.fft.rfft(own[seg].reshape(periods, n), axis=1)[:, bins]
    fr = np.fft.rfft(probe[seg].reshape(periods, n), axis=1)[:, bins]
    mu, mo, mr = fu.mean(axis=0), fo.mean(axis=0), fr.mean(axis=0)
    coherence = np.abs(mu) ** 2 / np.maximum(np.mean(np.abs(fu) ** 2, axis=0), 1e-300)
    return LoopResponse(signal.frequencies_hz(sample_s), -mo / mu, mu / mr, coherence,
                        periods)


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
    want = designed or {}
    lines = [f'loop at the plant input of axis {axis} (the other closed), {r.periods} probe '
             f'periods averaged, coherence {r.coherence.min():.3f} or more:']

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
