"""Run metrics from time series (no ROS): used by the offline simulation and bag analysis.

Inputs are measured signals at the loop rate; all units SI. Definitions
(docs/analysis.md): a *segment* is a stretch of constant load; its steady state is the
mean over its last ``settle_window`` seconds; settling time is when the 20 ms moving
average of the position last enters the 2 % band (of the step it made) around that steady
state; zero power is reached when the 100 ms moving average of |Δi| stays below 1 % of the bias
current until the segment ends.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from maglev_plant.linear import to_platform, zero_power_offset
from maglev_plant.rig import Rig

ZERO_POWER_FRACTION = 0.01   # of the bias current
OFFSET_TOLERANCE = 0.02      # relative to the predicted zero-power offset
BAND = 0.02                  # settling band, relative to the step


@dataclass
class Series:
    """Signals of one run, sampled at the loop rate."""

    t: np.ndarray        # (N,) s
    y_a: np.ndarray      # (N,) m, measured
    y_b: np.ndarray
    di_a: np.ndarray     # (N,) A, measured current difference i1 − i2
    di_b: np.ndarray
    u: np.ndarray        # (N, 2) V, differential command
    load: np.ndarray     # (N, 2) F_y [N], M_z [N*m]
    touch_y: np.ndarray | None = None   # (N, 2) m, true y_a, y_b for touchdowns (sim)


def _movavg(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1 or len(x) < n:
        return x.copy()
    c = np.cumsum(np.insert(x, 0, 0.0))
    out = np.empty_like(x)
    out[n - 1:] = (c[n:] - c[:-n]) / n
    out[:n - 1] = c[1:n] / np.arange(1, n)
    return out


def segments(load: np.ndarray, t: np.ndarray, tol: float = 1e-6) -> list[tuple[int, int]]:
    """Index ranges [start, end) over which the load is constant (to ``tol``)."""
    if len(t) == 0:
        return []
    change = np.any(np.abs(np.diff(load, axis=0)) > tol, axis=1)
    edges = [0] + list(np.nonzero(change)[0] + 1) + [len(t)]
    # runs of a single sample are transitions (ramps, the limiter's slew): not segments
    return [(a, b) for a, b in zip(edges[:-1], edges[1:]) if b - a > 1]


def _settling(x: np.ndarray, t: np.ndarray, final: float, initial: float) -> float | None:
    band = BAND * max(abs(final - initial), 1e-9)
    outside = np.nonzero(np.abs(x - final) > band)[0]
    if len(outside) == 0:
        return 0.0
    last = outside[-1]
    return None if last >= len(x) - 1 else float(t[last + 1] - t[0])


def summarize(s: Series, rig: Rig, settle_window: float = 0.5) -> dict[str, Any]:
    """Metrics per axis, per load segment and a verdict table (a JSON-able dict)."""
    T = rig.period
    i0 = rig.electromagnets.bias_current
    R = rig.electromagnets.resistance
    stop = rig.stops.lateral
    n_avg = max(1, int(round(0.02 / T)))   # position smoothing (20 ms)
    n_zp = max(1, int(round(0.1 / T)))     # current smoothing (100 ms: averages out passive roll)
    y, psi = to_platform(rig, s.y_a, s.y_b)
    sig = {'a': s.y_a, 'b': s.y_b, 'y': y, 'psi': psi}
    di = {'a': s.di_a, 'b': s.di_b}
    out: dict[str, Any] = {'duration_s': float(s.t[-1] - s.t[0] + T) if len(s.t) else 0.0,
                           'samples': int(len(s.t))}
    axes = {}
    for k, ch in (('a', 0), ('b', 1)):
        u = s.u[:, ch]
        sat = np.abs(u) >= rig.dv_limit * (1 - 1e-9)
        axes[k] = {
            'peak_position_m': float(np.max(np.abs(sig[k]))) if len(u) else 0.0,
            'rms_command_v': float(np.sqrt(np.mean(u ** 2))) if len(u) else 0.0,
            'peak_command_v': float(np.max(np.abs(u))) if len(u) else 0.0,
            'control_energy_j': float(np.sum(R * di[k] ** 2) * T),
            'saturation_time_s': float(np.sum(sat) * T),
        }
    out['axes'] = axes
    ya, yb = (s.y_a, s.y_b) if s.touch_y is None else (s.touch_y[:, 0], s.touch_y[:, 1])
    touching = (np.abs(ya) >= stop) | (np.abs(yb) >= stop)   # the truth where recorded:
    # a stuck or saturated sensor does not show a touchdown
    out['touchdown_events'] = int(np.sum(np.diff(touching.astype(int)) == 1) + int(touching[0])) \
        if len(touching) else 0
    segs = []
    for a, b in segments(s.load, s.t):
        w = s.load[a]
        pred = zero_power_offset(rig, float(w[0]), float(w[1]))
        pred_y, pred_psi = to_platform(rig, pred[0], pred[1])
        win = max(1, int(round(settle_window / T)))
        tail = slice(max(a, b - win), b)
        seg: dict[str, Any] = {'start_s': float(s.t[a]), 'end_s': float(s.t[b - 1] + T),
                               'force_y_n': float(w[0]), 'torque_z_nm': float(w[1]),
                               'predicted_y_m': float(pred_y), 'predicted_psi_rad': float(pred_psi)}
        for k in ('a', 'b', 'y', 'psi'):
            x = sig[k][a:b]
            xs = _movavg(x, n_avg)
            final = float(np.mean(sig[k][tail]))
            initial = float(np.mean(sig[k][max(0, a - n_avg):a])) if a > 0 else float(x[0])
            seg[f'{k}_steady'] = final
            seg[f'{k}_peak_deviation'] = float(np.max(np.abs(x - initial)))
            seg[f'{k}_step'] = final - initial
            seg[f'{k}_settling_s'] = _settling(xs, s.t[a:b], final, initial)
        for k in ('a', 'b'):
            dseg = di[k][a:b]
            seg[f'di_{k}_steady_a'] = float(np.mean(dseg[tail.start - a:]))
            seg[f'di_{k}_steady_fraction'] = abs(seg[f'di_{k}_steady_a']) / i0
            m = np.abs(_movavg(dseg, n_zp)) >= ZERO_POWER_FRACTION * i0
            bad = np.nonzero(m)[0]
            seg[f'zero_power_{k}_s'] = (0.0 if len(bad) == 0 else
                                        (None if bad[-1] >= len(dseg) - 1 else
                                         float(s.t[a + bad[-1] + 1] - s.t[a])))
        seg['zero_power'] = all(seg[f'di_{k}_steady_fraction'] < ZERO_POWER_FRACTION
                                for k in 'ab')
        if abs(pred_y) > 1e-7 or abs(pred_psi) > 1e-7:
            ey = abs(seg['y_steady'] - pred_y) / max(abs(pred_y), 1e-12) if abs(pred_y) > 1e-7 else 0.0
            ep = abs(seg['psi_steady'] - pred_psi) / max(abs(pred_psi), 1e-12) \
                if abs(pred_psi) > 1e-7 else 0.0
            seg['offset_error'] = float(max(ey, ep))
        else:
            seg['offset_error'] = float(max(abs(seg['y_steady']), abs(seg['a_steady'])))
            seg['offset_error_is_absolute_m'] = True
        limit = 5e-5 if seg.get('offset_error_is_absolute_m') else OFFSET_TOLERANCE
        seg['offset_ok'] = bool(seg['offset_error'] < limit)
        segs.append(seg)
    out['segments'] = segs
    levitated = bool(len(s.t) and not touching.any())
    loaded = [g for g in segs if abs(g['force_y_n']) > 0 or abs(g['torque_z_nm']) > 0]
    out['verdict'] = {
        'levitated': levitated,
        'zero_power': bool(loaded) and all(g['zero_power'] for g in loaded),
        'zero_power_after_s': (max((max(g['zero_power_a_s'] or np.inf, g['zero_power_b_s']
                                        or np.inf) for g in loaded), default=None)
                               if loaded else None),
        'offset_ok': bool(loaded) and all(g['offset_ok'] for g in loaded),
    }
    if out['verdict']['zero_power_after_s'] == np.inf:
        out['verdict']['zero_power_after_s'] = None
    return out


def format_summary(m: dict[str, Any]) -> str:
    """Short human-readable table of a :func:`summarize` result."""
    v = m['verdict']
    yes = {True: 'yes', False: 'NO'}
    lines = [f'{m["samples"]} samples, {m["duration_s"]:.3f} s',
             f'  levitated ......... {yes[v["levitated"]]}'
             f'  (touchdown events: {m["touchdown_events"]})',
             f'  zero power ........ {yes[v["zero_power"]]}'
             + (f'  (|Δi| < 1 % of i0 after {v["zero_power_after_s"]:.3f} s)'
                if v['zero_power_after_s'] is not None else ''),
             f'  offset as predicted {yes[v["offset_ok"]]}  (tolerance 2 %)']
    for g in m['segments']:
        lines.append(f'  segment {g["start_s"]:.3f}-{g["end_s"]:.3f} s: F_y = {g["force_y_n"]:.1f} N,'
                     f' M_z = {g["torque_z_nm"]:.1f} N*m')
        lines.append(f'    y = {g["y_steady"] * 1e3:+.4f} mm (predicted '
                     f'{g["predicted_y_m"] * 1e3:+.4f} mm), psi = {g["psi_steady"] * 1e6:+.1f} urad '
                     f'(predicted {g["predicted_psi_rad"] * 1e6:+.1f} urad)')
        lines.append(f'    Δi_a = {g["di_a_steady_a"] * 1e3:+.2f} mA, Δi_b = '
                     f'{g["di_b_steady_a"] * 1e3:+.2f} mA; settling (2 %) y: '
                     + ('no step' if abs(g['y_step']) < 1e-6 else
                        f'{g["y_settling_s"]:.3f} s' if g['y_settling_s'] is not None
                        else 'not settled'))
    for k, a in m['axes'].items():
        lines.append(f'  axis {k}: peak |y| {a["peak_position_m"] * 1e3:.3f} mm, command rms '
                     f'{a["rms_command_v"]:.2f} V peak {a["peak_command_v"]:.1f} V, saturated '
                     f'{a["saturation_time_s"]:.3f} s, energy {a["control_energy_j"]:.3f} J')
    f = m.get('faults') or {}
    if f.get('sensor_fault_at_s') is not None:
        lines.append(f'  sensor fault declared at {f["sensor_fault_at_s"]:.3f} s '
                     f'(controller to the safe state)')
    for e in [e for e in f.get('events', []) if e['level'] == 'ERROR']:
        lines.append(f'  ERROR {e["node"]}: {e["message"]} (x{e["count"]})')
    return '\n'.join(lines)
