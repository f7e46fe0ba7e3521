"""A run on a track (issue 21), against speed and track position (no ROS):
`maglev track BAG [--plot F.png] [--json]`.

From the bag's /truth (x and the speed along the track, the simulator's) and the
measurements: the lateral positions (as the sensors read them, against the
electromagnets' rail) and the coil current differences per speed band (RMS Δi, peak |y|),
and the spatial spectrum of the positions over the track (the rails' wavelengths λ; at
speed V they are felt at f = V/λ). A plot: positions and currents along the track, RMS
current and peak deviation over speed, the spectrum.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SETTLE_S = 1.0        # the first second (the loop taking the load, the drive starting) left out


@dataclass
class TrackRun:
    """One run's samples on the track (row k = sample k)."""

    t: np.ndarray        # s
    x: np.ndarray        # m, the centre of gravity along the track
    v: np.ndarray        # m/s
    y: np.ndarray        # (N, 2) m, y_a, y_b as measured
    di: np.ndarray       # (N, 2) A, i1 - i2, i3 - i4 as measured


def speed_bands(run: TrackRun, bands: int = 8, settle_s: float = SETTLE_S) -> list[dict]:
    """RMS Δi [A] and peak |y| [m] per axis in ``bands`` equal speed bands (after
    ``settle_s``), each with its speed range and sample count; bands without samples are
    left out."""
    keep = run.t >= settle_s
    v = run.v[keep]
    if not len(v):
        return []
    lo, hi = float(v.min()), float(v.max())
    edges = np.linspace(lo, hi if hi > lo else lo + 1e-9, bands + 1)
    idx = np.clip(np.searchsorted(edges, v, side='right') - 1, 0, bands - 1)
    y, di = run.y[keep], run.di[keep]
    out = []
    for b in range(bands):
        m = idx == b
        if not m.any():
            continue
        out.append({'speed_lo_m_s': float(edges[b]), 'speed_hi_m_s': float(edges[b + 1]),
                    'samples': int(m.sum()),
                    'rms_di_a_a': float(np.sqrt(np.mean(di[m, 0] ** 2))),
                    'rms_di_b_a': float(np.sqrt(np.mean(di[m, 1] ** 2))),
                    'peak_y_a_m': float(np.max(np.abs(y[m, 0]))),
                    'peak_y_b_m': float(np.max(np.abs(y[m, 1])))})
    return out


def spatial_spectrum(run: TrackRun, settle_s: float = SETTLE_S, step: float = 1e-3
                     ) -> tuple[np.ndarray, np.ndarray]:
    """(1/λ [1/m], amplitude [m]) of y_a along the track: y_a resampled on an even grid of
    x (``step`` [m]) where the platform moves forward, mean removed, Hann window, the
    amplitude of a sine of that wavenumber. Empty where the platform does not move."""
    keep = (run.t >= settle_s) & (run.v > 1e-6)
    x, y = run.x[keep], run.y[keep, 0]
    if len(x) < 16 or x[-1] - x[0] < 20 * step:
        return np.zeros(0), np.zeros(0)
    grid = np.arange(x[0], x[-1], step)
    yy = np.interp(grid, x, y)
    yy = yy - yy.mean()
    w = np.hanning(len(grid))
    amp = 2 * np.abs(np.fft.rfft(yy * w)) / w.sum()
    return np.fft.rfftfreq(len(grid), step), amp


def from_bag(bag: str | Path) -> TrackRun:
    """The run's samples on the track from its bag (ValueError: no /truth with x)."""
    from maglev_msgs_py import contract as c
    from maglev_tools.analysis.pipeline import rig_of
    from maglev_tools.bag.read import read_bag
    data = read_bag(bag)
    truth, meas = data.columns.get(c.TRUTH.name), data.columns.get(c.MEASUREMENT.name)
    if truth is None or not len(truth.stamp_ns) or 'x' not in truth.names:
        raise ValueError(f'{bag}: no /truth with x (a simulator run on a track: its '
                         'scenario names a track and a motion)')
    period = rig_of(data).period
    period_ns = int(round(period * 1e9))
    n = int(np.rint(meas.stamp_ns.max() / period_ns)) + 1
    tr, ms = truth.per_sample(period_ns, n), meas.per_sample(period_ns, n)
    ok = np.isfinite(tr[:, 0]) & np.isfinite(ms[:, 0])
    col = {name: i for i, name in enumerate(truth.names)}
    if not np.any(tr[ok, col['vx']]):
        raise ValueError(f'{bag}: the platform did not move along a track in this run (its '
                         'scenario names no track and motion)')
    return TrackRun(np.arange(n)[ok] * period, tr[ok, col['x']], tr[ok, col['vx']],
                    ms[ok][:, 0:2], np.column_stack([ms[ok, 2] - ms[ok, 3],
                                                     ms[ok, 4] - ms[ok, 5]]))


def report(run: TrackRun) -> dict:
    f, a = spatial_spectrum(run)
    peaks = [i for i in range(1, len(a) - 1) if a[i] > a[i - 1] and a[i] >= a[i + 1]]
    top = sorted(peaks, key=lambda i: -a[i])[:3]       # local maxima: one per wave
    return {'x_start_m': float(run.x[0]), 'x_end_m': float(run.x[-1]),
            'speed_max_m_s': float(np.max(np.abs(run.v))), 'speed_bands': speed_bands(run),
            'spectrum_peaks': [{'per_m': float(f[i]), 'wavelength_m': float(1 / f[i]),
                                'amplitude_m': float(a[i])} for i in top if f[i] > 0]}


def plot(run: TrackRun, path: str | Path) -> Path:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(2, 2, figsize=(11, 7))
    ax[0, 0].plot(run.x, run.y[:, 0] * 1e3, lw=0.7, label='y_a')
    ax[0, 0].plot(run.x, run.y[:, 1] * 1e3, lw=0.7, label='y_b')
    ax[0, 0].set(xlabel='x along the track [m]', ylabel='position, measured [mm]')
    ax[0, 0].legend()
    ax[0, 1].plot(run.x, run.di[:, 0], lw=0.7, label='Δi_a')
    ax[0, 1].plot(run.x, run.di[:, 1], lw=0.7, label='Δi_b')
    ax[0, 1].set(xlabel='x along the track [m]', ylabel='current difference [A]')
    ax[0, 1].legend()
    bands = speed_bands(run)
    mid = [(b['speed_lo_m_s'] + b['speed_hi_m_s']) / 2 for b in bands]
    ax[1, 0].plot(mid, [b['rms_di_a_a'] * 1e3 for b in bands], 'o-', label='RMS Δi_a [mA]')
    ax[1, 0].plot(mid, [b['rms_di_b_a'] * 1e3 for b in bands], 'o-', label='RMS Δi_b [mA]')
    twin = ax[1, 0].twinx()
    twin.plot(mid, [b['peak_y_a_m'] * 1e3 for b in bands], 's--', color='grey',
              label='peak |y_a| [mm]')
    ax[1, 0].set(xlabel='speed [m/s]', ylabel='RMS current difference [mA]')
    twin.set_ylabel('peak |y_a| [mm]')
    ax[1, 0].legend(loc='upper left')
    f, a = spatial_spectrum(run)
    if len(f):
        ax[1, 1].loglog(f[1:], a[1:] * 1e6, lw=0.7)
    ax[1, 1].set(xlabel='1/λ along the track [1/m] (felt at f = V/λ)',
                 ylabel='amplitude of y_a [µm]')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def add_parser(sub) -> None:
    p = sub.add_parser('track', help='a run on a track: response against speed and track '
                       'position, the spectrum the track excites (no ROS)')
    p.add_argument('bag', help='a run folder or its bag')
    p.add_argument('--plot', help='write the plot here (PNG)')
    p.add_argument('--json', action='store_true', help='print the figures as JSON')

    def run(a) -> int:
        try:
            tr = from_bag(a.bag)
        except ValueError as exc:
            print(f'error: {exc}')
            return 2
        doc = report(tr)
        if a.plot:
            doc['plot'] = str(plot(tr, a.plot))
        if a.json:
            print(json.dumps(doc, indent=2))
            return 0
        print(f'x {doc["x_start_m"]:.3f} -> {doc["x_end_m"]:.3f} m, up to '
              f'{doc["speed_max_m_s"]:.2f} m/s')
        for b in doc['speed_bands']:
            print(f'  {b["speed_lo_m_s"]:.2f}-{b["speed_hi_m_s"]:.2f} m/s: RMS Δi '
                  f'{b["rms_di_a_a"] * 1e3:.1f} / {b["rms_di_b_a"] * 1e3:.1f} mA, peak |y| '
                  f'{b["peak_y_a_m"] * 1e3:.3f} / {b["peak_y_b_m"] * 1e3:.3f} mm')
        for s in doc['spectrum_peaks']:
            print(f'  track content: λ = {s["wavelength_m"]:.3f} m, {s["amplitude_m"] * 1e6:.1f}'
                  ' µm of y_a')
        if a.plot:
            print(f'plot: {doc["plot"]}')
        return 0
    p.set_defaults(func=run)
