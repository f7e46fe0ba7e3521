"""Runs on a track (issue 21), against speed and track position (no ROS):
`maglev track BAG [BAG ...] [--plot F.png] [--json]` and
`maglev track --scenario SC --speeds V1,V2,... [--rig R] [--plot F.png] [--json]`.

From a run's /truth (x and the speed along the track, the simulator's) and its
measurements: the lateral position and yaw (as the sensors read them, against the
electromagnets' rail: y = (y_a + y_b)/2, ψ = (y_a − y_b)/(2·a2)) and the coil current
differences along the track and per speed band (RMS Δi, peak |y|, peak |ψ|), and the
spatial spectrum of y_a over the track (the rails' wavelengths λ; at speed V they are felt
at f = V/λ). Several runs (bags, or the offline runs `--speeds` makes: the scenario at each
constant speed, its loads and track) make a speed sweep: one row per run (its speed, RMS
current, peak deviation) and a plot of them over speed.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SETTLE_S = 1.0        # the first second (the loop taking the load, the drive starting) left out
SPEED_RESOLUTION = 1e-3   # m/s: speeds closer than this are one band


@dataclass
class TrackRun:
    """One run's samples on the track (row k = sample k)."""

    t: np.ndarray        # s
    x: np.ndarray        # m, the centre of gravity along the track
    v: np.ndarray        # m/s
    y: np.ndarray        # (N, 2) m, y_a, y_b as measured
    di: np.ndarray       # (N, 2) A, i1 - i2, i3 - i4 as measured
    a2: float            # m, the sensors' distance from the centre of gravity
    name: str = 'run'

    @property
    def lateral(self) -> np.ndarray:
        """y = (y_a + y_b)/2 [m] against the electromagnets' rail."""
        return 0.5 * (self.y[:, 0] + self.y[:, 1])

    @property
    def yaw(self) -> np.ndarray:
        """ψ = (y_a − y_b)/(2·a2) [rad]."""
        return (self.y[:, 0] - self.y[:, 1]) / (2 * self.a2)


def from_sim(res, a2: float, name: str = 'run') -> TrackRun:
    """A :class:`TrackRun` from an offline run on a track (``SimResult``)."""
    if res.motion is None:
        raise ValueError(f'{name}: the run is not on a track')
    m = res.meas
    return TrackRun(res.t, res.motion[:, 0], res.motion[:, 1], m[:, :2],
                    np.column_stack([m[:, 2] - m[:, 3], m[:, 4] - m[:, 5]]), a2, name)


def speed_bands(run: TrackRun, bands: int = 8, settle_s: float = SETTLE_S) -> list[dict]:
    """RMS Δi [A] and peak |y| [m] per axis in ``bands`` equal speed bands (after
    ``settle_s``), each with its speed range and sample count; bands without samples are
    left out."""
    keep = run.t >= settle_s
    v = run.v[keep]
    if not len(v):
        return []
    lo, hi = float(v.min()), float(v.max())
    if hi - lo < SPEED_RESOLUTION:          # one speed (the drive's servo's µm/s aside)
        bands, hi = 1, lo + SPEED_RESOLUTION
    edges = np.linspace(lo, hi, bands + 1)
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
                    'peak_y_b_m': float(np.max(np.abs(y[m, 1]))),
                    'peak_lateral_m': float(np.max(np.abs(run.lateral[keep][m]))),
                    'peak_yaw_rad': float(np.max(np.abs(run.yaw[keep][m])))})
    return out


def sweep_row(run: TrackRun, settle_s: float = SETTLE_S) -> dict:
    """One run of a speed sweep: its speed (the median after ``settle_s``), RMS Δi and
    RMS and peak y per axis, peak lateral |y| and yaw |ψ| over the same samples."""
    keep = run.t >= settle_s
    if not keep.any():
        raise ValueError(f'{run.name}: shorter than the {settle_s:g} s left out to settle')
    y, di = run.y[keep], run.di[keep]
    return {'run': run.name, 'speed_m_s': float(np.median(run.v[keep])),
            'rms_di_a_a': float(np.sqrt(np.mean(di[:, 0] ** 2))),
            'rms_di_b_a': float(np.sqrt(np.mean(di[:, 1] ** 2))),
            'rms_y_a_m': float(np.sqrt(np.mean(y[:, 0] ** 2))),
            'rms_y_b_m': float(np.sqrt(np.mean(y[:, 1] ** 2))),
            'peak_y_a_m': float(np.max(np.abs(y[:, 0]))),
            'peak_y_b_m': float(np.max(np.abs(y[:, 1]))),
            'peak_lateral_m': float(np.max(np.abs(run.lateral[keep]))),
            'peak_yaw_rad': float(np.max(np.abs(run.yaw[keep])))}


def speed_runs(scenario, speeds, rig, gains, progress: bool = False) -> list[TrackRun]:
    """The offline runs of a speed sweep: ``scenario`` (on a track) at each constant speed
    [m/s] from its x0, with its loads and duration (:func:`at_speed`)."""
    from maglev_tools.analysis.offline import simulate
    runs = []
    it = list(speeds)
    if progress:
        from tqdm import tqdm
        it = tqdm(it, unit='run', desc='speed sweep')
    for v in it:
        res = simulate(rig, gains, at_speed(scenario, v), compiled=False)
        runs.append(from_sim(res, rig.platform.a2, f'{scenario.name}@{v:g}m/s'))
    return runs


def at_speed(scenario, speed: float):
    """``scenario`` with its drive at a constant ``speed`` [m/s] from its x0 (ValueError:
    no track, or the run would reach an end stop: the sweep's figures would hold the
    impact)."""
    import dataclasses

    from maglev_plant.track import Motion
    if scenario.track is None:
        raise ValueError(f'{scenario.name}: a speed sweep needs a scenario on a track '
                         f'(track: and motion:)')
    x0, length = scenario.motion.x0, scenario.track.length
    motion = Motion(x0, float(speed))
    if motion.reaches_stop(scenario.track, scenario.duration):
        end = motion.at(scenario.duration)[0]
        raise ValueError(f'{scenario.name} at {speed:g} m/s: from x0 = {x0:g} m the platform '
                         f'reaches the end stop before {scenario.duration:g} s (x = {end:g} m '
                         f'on the {length:g} m track); lower the speed or shorten the run '
                         f'(duration)')
    return dataclasses.replace(scenario, motion=motion)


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
                                                     ms[ok, 4] - ms[ok, 5]]),
                    rig_of(data).platform.a2, Path(bag).name)


def report(run: TrackRun) -> dict:
    f, a = spatial_spectrum(run)
    peaks = [i for i in range(1, len(a) - 1) if a[i] > a[i - 1] and a[i] >= a[i + 1]]
    top = sorted(peaks, key=lambda i: -a[i])[:3]       # local maxima: one per wave
    return {'x_start_m': float(run.x[0]), 'x_end_m': float(run.x[-1]),
            'speed_max_m_s': float(np.max(np.abs(run.v))), 'speed_bands': speed_bands(run),
            'spectrum_peaks': [{'per_m': float(f[i]), 'wavelength_m': float(1 / f[i]),
                                'amplitude_m': float(a[i])} for i in top if f[i] > 0]}


def plot(run: TrackRun, path: str | Path) -> Path:
    """One run (Figure 4 of the paper against the track position): lateral position and
    yaw, and the current differences, along the track; RMS current and peak deviation per
    speed band; the spatial spectrum."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(2, 2, figsize=(11, 7))
    ax[0, 0].plot(run.x, run.lateral * 1e3, lw=0.7, label='lateral y')
    ax[0, 0].set(xlabel='x along the track [m]', ylabel='lateral y, measured [mm]',
                 title=run.name)
    twin = ax[0, 0].twinx()
    twin.plot(run.x, run.yaw * 1e6, lw=0.7, color='tab:orange', label='yaw ψ')
    twin.set_ylabel('yaw ψ [µrad]')
    ax[0, 0].legend(loc='upper left')
    twin.legend(loc='upper right')
    ax[0, 1].plot(run.x, run.di[:, 0], lw=0.7, label='Δi_a (front)')
    ax[0, 1].plot(run.x, run.di[:, 1], lw=0.7, label='Δi_b (rear)')
    ax[0, 1].set(xlabel='x along the track [m]', ylabel='current difference [A]')
    ax[0, 1].legend()
    bands = speed_bands(run)
    mid = [(b['speed_lo_m_s'] + b['speed_hi_m_s']) / 2 for b in bands]
    _over_speed(ax[1, 0], mid, bands)
    f, a = spatial_spectrum(run)
    if len(f):
        ax[1, 1].loglog(f[1:], a[1:] * 1e6, lw=0.7)
    ax[1, 1].set(xlabel='1/λ along the track [1/m] (felt at f = V/λ)',
                 ylabel='amplitude of y_a [µm]')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def _over_speed(ax, speed, rows) -> None:
    ax.plot(speed, [b['rms_di_a_a'] * 1e3 for b in rows], 'o-', label='RMS Δi_a [mA]')
    ax.plot(speed, [b['rms_di_b_a'] * 1e3 for b in rows], 'o-', label='RMS Δi_b [mA]')
    twin = ax.twinx()
    twin.plot(speed, [b['peak_y_a_m'] * 1e3 for b in rows], 's--', color='grey',
              label='peak |y_a|')
    twin.plot(speed, [b['peak_y_b_m'] * 1e3 for b in rows], 'd:', color='black',
              label='peak |y_b|')
    ax.set(xlabel='speed [m/s]', ylabel='RMS current difference [mA]')
    twin.set_ylabel('peak deviation [mm]')
    ax.legend(loc='upper left')
    twin.legend(loc='lower right')


def plot_sweep(rows: list[dict], path: str | Path) -> Path:
    """A speed sweep: RMS current and peak deviation of each run over its speed."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    rows = sorted(rows, key=lambda r: r['speed_m_s'])
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    v = [r['speed_m_s'] for r in rows]
    _over_speed(ax[0], v, rows)
    ax[0].set_title('speed sweep: current and deviation')
    ax[1].plot(v, [r['peak_lateral_m'] * 1e3 for r in rows], 'o-', label='peak |y| [mm]')
    twin = ax[1].twinx()
    twin.plot(v, [r['peak_yaw_rad'] * 1e6 for r in rows], 's--', color='tab:orange',
              label='peak |ψ| [µrad]')
    ax[1].set(xlabel='speed [m/s]', ylabel='peak lateral |y| [mm]', title='lateral and yaw')
    twin.set_ylabel('peak yaw |ψ| [µrad]')
    ax[1].legend(loc='upper left')
    twin.legend(loc='lower right')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def add_parser(sub) -> None:
    p = sub.add_parser('track', help='runs on a track: response against speed and track '
                       'position, the spectrum the track excites, speed sweeps (no ROS)')
    p.add_argument('bag', nargs='*', help='run folders or bags (several: a speed sweep)')
    p.add_argument('--scenario', help='with --speeds: run this scenario (on a track) '
                   'offline at each speed')
    p.add_argument('--speeds', help='constant speeds [m/s], comma separated')
    p.add_argument('--rig', help='rig file for --speeds (default: the shipped rig)')
    p.add_argument('--poles', help='pole file for --speeds (default: the shipped poles)')
    p.add_argument('--plot', help='write the plot here (PNG)')
    p.add_argument('--json', action='store_true', help='print the figures as JSON')
    p.set_defaults(func=_main)


def _runs(a) -> list[TrackRun]:
    if bool(a.scenario) != bool(a.speeds):
        raise ValueError('--scenario and --speeds go together')
    if a.scenario and a.bag:
        raise ValueError('give bags or --scenario with --speeds, not both')
    if not a.scenario:
        if not a.bag:
            raise ValueError('give a bag (or several), or --scenario with --speeds')
        return [from_bag(b) for b in a.bag]
    from maglev_controller.design import design, load_poles
    from maglev_controller.gains import gains_of
    from maglev_plant.rig import load_rig
    from maglev_plant.scenario import load_scenario
    try:
        speeds = [float(v) for v in a.speeds.split(',') if v.strip()]
    except ValueError:
        raise ValueError(f'--speeds {a.speeds!r}: give numbers [m/s], e.g. 0.5,1,2') from None
    rig = load_rig(a.rig) if a.rig else load_rig()
    sc = load_scenario(a.scenario, rig)
    for v in speeds:
        at_speed(sc, v)                          # refuse before the first run
    gains = gains_of(design(rig, load_poles(a.poles) if a.poles else load_poles()))
    return speed_runs(sc, speeds, rig, gains, progress=not a.json)


def _main(a) -> int:
    from maglev_plant.rig import RigConfigError
    from maglev_plant.scenario import ScenarioError
    try:
        runs = _runs(a)
    except (ValueError, RigConfigError, ScenarioError) as exc:
        print(f'error: {exc}')
        return 2
    if len(runs) == 1:
        doc = report(runs[0])
        if a.plot:
            doc['plot'] = str(plot(runs[0], a.plot))
    else:
        doc = {'runs': [sweep_row(r) for r in runs]}
        if a.plot:
            doc['plot'] = str(plot_sweep(doc['runs'], a.plot))
    if a.json:
        print(json.dumps(doc, indent=2))
        return 0
    if len(runs) == 1:
        _print_run(doc)
    else:
        print('speed sweep: speed, RMS Δi front / rear, peak |y_a| / |y_b|, peak |y|, |ψ|')
        for r in sorted(doc['runs'], key=lambda r: r['speed_m_s']):
            print(f'  {r["speed_m_s"]:5.2f} m/s: {r["rms_di_a_a"] * 1e3:6.1f} / '
                  f'{r["rms_di_b_a"] * 1e3:6.1f} mA, {r["peak_y_a_m"] * 1e3:.3f} / '
                  f'{r["peak_y_b_m"] * 1e3:.3f} mm, {r["peak_lateral_m"] * 1e3:.3f} mm, '
                  f'{r["peak_yaw_rad"] * 1e6:.1f} µrad  ({r["run"]})')
    if a.plot:
        print(f'plot: {doc["plot"]}')
    return 0


def _print_run(doc: dict) -> None:
    print(f'x {doc["x_start_m"]:.3f} -> {doc["x_end_m"]:.3f} m, up to '
          f'{doc["speed_max_m_s"]:.2f} m/s')
    for b in doc['speed_bands']:
        print(f'  {b["speed_lo_m_s"]:.2f}-{b["speed_hi_m_s"]:.2f} m/s: RMS Δi '
              f'{b["rms_di_a_a"] * 1e3:.1f} / {b["rms_di_b_a"] * 1e3:.1f} mA, peak |y| '
              f'{b["peak_y_a_m"] * 1e3:.3f} / {b["peak_y_b_m"] * 1e3:.3f} mm, peak |ψ| '
              f'{b["peak_yaw_rad"] * 1e6:.1f} µrad')
    for s in doc['spectrum_peaks']:
        print(f'  track content: λ = {s["wavelength_m"]:.3f} m, {s["amplitude_m"] * 1e6:.1f}'
              ' µm of y_a')
