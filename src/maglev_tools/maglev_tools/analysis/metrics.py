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

from maglev_plant.linear import to_platform
from maglev_plant.rig import Rig
from maglev_plant.statics import RestPredictor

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


def segments(load: np.ndarray, t: np.ndarray, tol: float = 1e-6) -> list[tuple[int, int]]:
    """Index ranges [start, end) over which the load is constant (to ``tol``)."""
    if len(t) == 0:
        return []
    change = np.any(np.abs(np.diff(load, axis=0)) > tol, axis=1)
    edges = [0] + list(np.nonzero(change)[0] + 1) + [len(t)]
    # runs of a single sample are transitions (ramps, the limiter's slew): not segments
    return [(a, b) for a, b in zip(edges[:-1], edges[1:]) if b - a > 1]


def window_means(ext: np.ndarray, k: int, p0: int, n: int) -> np.ndarray:
    """Moving average over ``n`` samples that restarts at a segment start. ``ext[:k]`` are
    the segment's values just before (k = min(n - 1, p0)), ``ext[k:]`` the new ones, the
    first at segment position ``p0``; returns, for each new value at position p, the mean
    of positions max(0, p - n + 1)..p. Each window is summed on its own, so the result does
    not depend on how a run is cut into blocks."""
    m = len(ext) - k
    out = np.empty(max(m, 0))
    head = max(0, min(m, n - 1 - p0))             # p < n - 1: the window is still growing
    for j in range(head):
        out[j] = ext[:k + j + 1].sum() / (p0 + j + 1)
    if m > head:
        win = np.lib.stride_tricks.sliding_window_view(ext[k + head - n + 1:], n)
        out[head:] = win.sum(axis=1) / n
    return out


class Summary:
    """The metrics of one run, fed in blocks of consecutive samples (two passes over the
    data: pass 1 finds the segments and their steady states, pass 2 the settling, peaks
    and zero-power times against them). Memory does not grow with the run length."""

    def __init__(self, rig: Rig, settle_window: float = 0.5) -> None:
        self.rig = rig
        self.T = T = rig.period
        self.win = max(1, int(round(settle_window / T)))
        self.n_avg = max(1, int(round(0.02 / T)))   # position smoothing (20 ms)
        self.n_zp = max(1, int(round(0.1 / T)))     # current smoothing (100 ms: passive roll)
        self.n = 0
        self.t0 = self.t_last = None
        self.ax = {k: dict(peak=0.0, u2=0.0, umax=0.0, di2=0.0, sat=0) for k in 'ab'}
        self.touch_prev, self.touch_events, self.touched = None, 0, False
        self.last_load: np.ndarray | None = None
        self.run_start = 0
        self.segs: list[dict[str, Any]] = []
        self.keep = max(self.win, self.n_avg)
        self.ring = np.zeros((0, 6))              # last `keep` rows of [a, b, y, psi, di_a, di_b]
        self.ring_t = np.zeros(0)
        self.run_initial: dict[str, float] | None = None
        self.run_t0 = 0.0
        self.pass2 = False
        self.predict = RestPredictor(rig)   # the zero-power rest per load (nonlinear)

    # ---------------------------------------------------------------- both passes
    def _rows(self, s: Series) -> np.ndarray:
        y, psi = to_platform(self.rig, s.y_a, s.y_b)
        return np.column_stack([s.y_a, s.y_b, y, psi, s.di_a, s.di_b])

    def feed(self, s: Series) -> None:
        """One block of consecutive samples (pass 1, then :meth:`start_pass2` and the same
        blocks again)."""
        if len(s.t) == 0:
            return
        if self.pass2:
            self._feed2(s)
        else:
            self._feed1(s)

    # ---------------------------------------------------------------- pass 1
    def _feed1(self, s: Series) -> None:
        rig, m = self.rig, len(s.t)
        if self.t0 is None:
            self.t0 = float(s.t[0])
        self.t_last = float(s.t[-1])
        rows = self._rows(s)
        for k, ch in (('a', 0), ('b', 1)):
            u, a = s.u[:, ch], self.ax[k]
            a['peak'] = max(a['peak'], float(np.max(np.abs(rows[:, ch]))))
            a['u2'] += float(np.sum(u ** 2))
            a['umax'] = max(a['umax'], float(np.max(np.abs(u))))
            a['di2'] += float(np.sum((s.di_a if k == 'a' else s.di_b) ** 2))
            a['sat'] += int(np.sum(np.abs(u) >= rig.dv_limit * (1 - 1e-9)))
        ya, yb = (s.y_a, s.y_b) if s.touch_y is None else (s.touch_y[:, 0], s.touch_y[:, 1])
        touching = (np.abs(ya) >= rig.stops.lateral) | (np.abs(yb) >= rig.stops.lateral)
        prev = np.concatenate([[self.touch_prev if self.touch_prev is not None else False],
                               touching[:-1]])
        self.touch_events += int(np.sum(touching & ~prev))
        self.touch_prev = bool(touching[-1])
        self.touched |= bool(touching.any())
        # segments: runs of constant load; steady states from the ring of recent rows
        ext = np.concatenate([self.ring, rows])
        ext_t = np.concatenate([self.ring_t, s.t])
        off = self.n - len(self.ring)                 # global index of ext[0]
        loads = s.load if self.last_load is None else np.vstack([self.last_load, s.load])
        change = np.any(np.abs(np.diff(loads, axis=0)) > 1e-6, axis=1)
        starts = np.nonzero(change)[0] + (self.n if self.last_load is not None else 1)
        if self.n == 0:
            self._open_run(0, ext, off, ext_t, s.load[0])
        for b in starts:
            self._close_run(int(b), ext, off, ext_t)
            self._open_run(int(b), ext, off, ext_t, s.load[b - self.n])
        self.last_load = s.load[-1].copy()
        self.n += m
        self.ring, self.ring_t = ext[-self.keep:], ext_t[-self.keep:]

    def _open_run(self, a: int, ext, off: int, ext_t, load) -> None:
        self.run_start, self.run_load = a, np.array(load, dtype=float)
        self.run_t0 = float(ext_t[a - off])
        i = a - off
        before = ext[max(0, i - self.n_avg):i] if a > 0 else ext[i:i + 1]
        self.run_initial = {k: float(np.mean(before[:, j]))
                            for j, k in enumerate(('a', 'b', 'y', 'psi'))}

    def _close_run(self, b: int, ext, off: int, ext_t) -> None:
        a = self.run_start
        if b - a <= 1:          # a transition (ramp, the limiter's slew): not a segment
            return
        i, j = max(a, b - self.win) - off, b - off
        tail = ext[i:j]
        rig = self.rig
        w = self.run_load
        pred = self.predict(float(w[0]), float(w[1]))
        lin = self.predict.linear(float(w[0]), float(w[1]))
        seg: dict[str, Any] = {'start_s': self.run_t0, 'end_s': float(ext_t[j - 1] + self.T),
                               'force_y_n': float(w[0]), 'torque_z_nm': float(w[1]),
                               'predicted_y_m': pred.y, 'predicted_psi_rad': pred.psi,
                               'prediction': pred.model, 'linear_y_m': lin.y,
                               'linear_psi_rad': lin.psi, '_a': a, '_b': b}
        if pred.note:
            seg['prediction_note'] = pred.note
        for col, k in enumerate(('a', 'b', 'y', 'psi')):
            seg[f'{k}_steady'] = float(np.mean(tail[:, col]))
            seg[f'_{k}_initial'] = self.run_initial[k]
            seg[f'{k}_step'] = seg[f'{k}_steady'] - self.run_initial[k]
        for col, k in ((4, 'a'), (5, 'b')):
            seg[f'di_{k}_steady_a'] = float(np.mean(tail[:, col]))
            seg[f'di_{k}_steady_fraction'] = abs(seg[f'di_{k}_steady_a']) / \
                rig.electromagnets.bias_current
        self.segs.append(seg)

    def start_pass2(self) -> None:
        """End of pass 1: close the last segment; feed the blocks again."""
        if self.n:
            ext = self.ring
            self._close_run(self.n, ext, self.n - len(ext), self.ring_t)
        self.pass2, self.pos, self.first = True, 0, 0
        for g in self.segs:
            g.update(_peak={k: 0.0 for k in ('a', 'b', 'y', 'psi')},
                     _last={k: None for k in ('a', 'b', 'y', 'psi', 'di_a', 'di_b')},
                     _t_after={}, _carry={})

    # ---------------------------------------------------------------- pass 2
    def _feed2(self, s: Series) -> None:
        n0, m = self.pos, len(s.t)
        rows = self._rows(s)
        i0 = self.rig.electromagnets.bias_current
        while self.first < len(self.segs) and self.segs[self.first]['_b'] < n0:
            self.segs[self.first]['_carry'] = {}      # done: its history is not needed
            self.first += 1
        for g in self.segs[self.first:]:
            a, b = g['_a'], g['_b']
            if a >= n0 + m:
                break                                  # segments are in time order
            lo, hi = max(a, n0), min(b, n0 + m)
            for name, wait in list(g['_t_after'].items()):   # t of the sample after a mark
                if wait == 'next' and n0 < b:
                    g['_t_after'][name] = float(s.t[0])
            if lo >= hi:
                continue
            for col, k in enumerate(('a', 'b', 'y', 'psi', 'di_a', 'di_b')):
                x = rows[lo - n0:hi - n0, col]
                n = self.n_avg if col < 4 else self.n_zp
                carry = g['_carry'].get(k, np.zeros(0))
                ext = np.concatenate([carry, x])
                if b - a < n or n <= 1:
                    xs = x                               # too short to smooth
                else:
                    xs = window_means(ext, len(carry), lo - a, n)
                # a copy: a view would keep this whole block alive for every segment
                g['_carry'][k] = ext[-(n - 1):].copy() if n > 1 else np.zeros(0)
                if col < 4:
                    init, final = g[f'_{k}_initial'], g[f'{k}_steady']
                    g['_peak'][k] = max(g['_peak'][k], float(np.max(np.abs(x - init))))
                    band = BAND * max(abs(final - init), 1e-9)
                    bad = np.nonzero(np.abs(xs - final) > band)[0]
                else:
                    bad = np.nonzero(np.abs(xs) >= ZERO_POWER_FRACTION * i0)[0]
                if len(bad):
                    p = lo + int(bad[-1])
                    g['_last'][k] = p
                    g['_t_after'][k] = (float(s.t[p + 1 - n0]) if p + 1 < n0 + m else 'next')
        self.pos += m

    # ---------------------------------------------------------------- result
    def result(self) -> dict[str, Any]:
        T, rig = self.T, self.rig
        out: dict[str, Any] = {'duration_s': (self.t_last - self.t0 + T) if self.n else 0.0,
                               'samples': int(self.n)}
        R = rig.electromagnets.resistance
        out['axes'] = {k: {
            'peak_position_m': a['peak'],
            'rms_command_v': float(np.sqrt(a['u2'] / self.n)) if self.n else 0.0,
            'peak_command_v': a['umax'], 'control_energy_j': float(R * a['di2'] * T),
            'saturation_time_s': float(a['sat'] * T)} for k, a in self.ax.items()}
        out['touchdown_events'] = self.touch_events
        segs = []
        for g in self.segs:
            seg = {k: v for k, v in g.items() if not k.startswith('_')}
            b = g['_b']
            for k in ('a', 'b', 'y', 'psi'):
                seg[f'{k}_peak_deviation'] = g['_peak'][k]
                last = g['_last'][k]
                seg[f'{k}_settling_s'] = (0.0 if last is None else None if last >= b - 1
                                          else g['_t_after'][k] - g['start_s'])
            for k in ('a', 'b'):
                last = g['_last'][f'di_{k}']
                seg[f'zero_power_{k}_s'] = (0.0 if last is None else None if last >= b - 1
                                            else g['_t_after'][f'di_{k}'] - g['start_s'])
            seg['zero_power'] = all(seg[f'di_{k}_steady_fraction'] < ZERO_POWER_FRACTION
                                    for k in 'ab')
            err = _relative_error(seg, seg['predicted_y_m'], seg['predicted_psi_rad'])
            if err is not None:
                seg['offset_error'] = err
                seg['linear_offset_error'] = _relative_error(seg, seg['linear_y_m'],
                                                             seg['linear_psi_rad'])
            else:
                seg['offset_error'] = float(max(abs(seg['y_steady']), abs(seg['a_steady'])))
                seg['offset_error_is_absolute_m'] = True
            limit = 5e-5 if seg.get('offset_error_is_absolute_m') else OFFSET_TOLERANCE
            seg['offset_ok'] = bool(seg['offset_error'] < limit)
            segs.append(seg)
        out['segments'] = segs
        loaded = [g for g in segs if abs(g['force_y_n']) > 0 or abs(g['torque_z_nm']) > 0]
        after = (max((max(g['zero_power_a_s'] if g['zero_power_a_s'] is not None else np.inf,
                          g['zero_power_b_s'] if g['zero_power_b_s'] is not None else np.inf)
                      for g in loaded), default=None) if loaded else None)
        out['verdict'] = {
            'levitated': bool(self.n and not self.touched),
            'zero_power': bool(loaded) and all(g['zero_power'] for g in loaded),
            'zero_power_after_s': None if after is None or after == np.inf else float(after),
            'offset_ok': bool(loaded) and all(g['offset_ok'] for g in loaded),
        }
        return out


def _relative_error(seg: dict[str, Any], pred_y: float, pred_psi: float) -> float | None:
    """The larger relative error of the settled y and ψ against a prediction (each only
    where its prediction is not ~0); None if both are ~0 (no load)."""
    errs = [abs(seg[k] - p) / abs(p) for k, p in (('y_steady', pred_y), ('psi_steady', pred_psi))
            if abs(p) > 1e-7]
    return float(max(errs)) if errs else None


def summarize(s: Series, rig: Rig, settle_window: float = 0.5) -> dict[str, Any]:
    """Metrics per axis, per load segment and a verdict table (a JSON-able dict) of a whole
    series at once (:class:`Summary` in one block)."""
    acc = Summary(rig, settle_window)
    acc.feed(s)
    acc.start_pass2()
    acc.feed(s)
    return acc.result()


def _prediction_note(g: dict[str, Any]) -> str:
    """A segment's second line on its prediction: the linear model's rest beside the
    nonlinear one the verdict uses, or why the linear one is used."""
    if g.get('prediction') == 'nonlinear' and g.get('linear_offset_error') is not None:
        parts = [f'y {g["linear_y_m"] * 1e3:+.4f} mm' if abs(g['linear_y_m']) > 1e-7 else '',
                 f'psi {g["linear_psi_rad"] * 1e6:+.1f} urad'
                 if abs(g['linear_psi_rad']) > 1e-7 else '']
        return (f'\n    predicted: the nonlinear rest; the linear model: '
                f'{", ".join(p for p in parts if p)} ({100 * g["linear_offset_error"]:.2f} % off)')
    if g.get('prediction') == 'linear' and g.get('prediction_note'):
        return f'\n    predicted: the linear model ({g["prediction_note"]})'
    return ''


def format_summary(m: dict[str, Any]) -> str:
    """Short human-readable table of a :func:`summarize` result."""
    v = m['verdict']
    # a "yes" holds for the run only if the bag holds all of it (completeness.py)
    yes = {True: 'yes' if v.get('complete', True) else 'INCOMPLETE (yes in what was recorded)',
           False: 'NO'}
    lines = [f'{m["samples"]} samples, {m["duration_s"]:.3f} s',
             f'  levitated ......... {yes[v["levitated"]]}'
             f'  (touchdown events: {m["touchdown_events"]})',
             f'  zero power ........ {yes[v["zero_power"]]}'
             + (f'  (|Δi| < 1 % of i0 after {v["zero_power_after_s"]:.3f} s)'
                if v['zero_power_after_s'] is not None else ''),
             f'  offset as predicted {yes[v["offset_ok"]]}  (tolerance 2 %)']
    if m.get('record') is not None:
        from maglev_tools.analysis.completeness import format_record
        lines.append(format_record(m['record']))
    for g in m['segments']:
        lines.append(f'  segment {g["start_s"]:.3f}-{g["end_s"]:.3f} s: '
                     f'F_y = {g["force_y_n"]:.1f} N, M_z = {g["torque_z_nm"]:.1f} N*m')
        lines.append(f'    y = {g["y_steady"] * 1e3:+.4f} mm (predicted '
                     f'{g["predicted_y_m"] * 1e3:+.4f} mm), '
                     f'psi = {g["psi_steady"] * 1e6:+.1f} urad '
                     f'(predicted {g["predicted_psi_rad"] * 1e6:+.1f} urad)'
                     + _prediction_note(g))
        lines.append(f'    Δi_a = {g["di_a_steady_a"] * 1e3:+.2f} mA, Δi_b = '
                     f'{g["di_b_steady_a"] * 1e3:+.2f} mA; settling (2 %) y: '
                     + ('no step' if abs(g['y_step']) < 1e-6 else
                        f'{g["y_settling_s"]:.3f} s' if g['y_settling_s'] is not None
                        else 'not settled'))
    for k, a in m['axes'].items():
        lines.append(f'  axis {k}: peak |y| {a["peak_position_m"] * 1e3:.3f} mm, command rms '
                     f'{a["rms_command_v"]:.2f} V peak {a["peak_command_v"]:.1f} V, saturated '
                     f'{a["saturation_time_s"]:.3f} s, energy {a["control_energy_j"]:.3f} J')
    from maglev_tools.analysis.quality import format_timing
    tm = m.get('timing') or {}
    lines += format_timing(tm)
    st = m.get('stalls')
    if st is not None:
        where = ', '.join(f'{n} in {w}' for w, n in st['elsewhere'].items()) or 'none'
        lines.append(f'  stalls of the plant\'s tick (over the threshold): {st["count"]}, worst '
                     f'{st["worst_ms"]:.1f} ms; {st["in_wait"]} found the spin thread waiting '
                     f'to be woken (the machine), elsewhere: {where}')
    if m.get('loop_stalls') is not None:
        from maglev_tools.analysis.loopstalls import format_applied, format_line
        lines.append(format_line(m['loop_stalls']))
        if (line := format_applied(m['loop_stalls'])) is not None:
            lines.append(line)
    if m.get('cpu') is not None:
        from maglev_tools.analysis.cpu import format_cpu
        lines.append(format_cpu(m['cpu']))
    if tm.get('applied'):
        lines.append('  what the plant applied, tick by tick (applied.bin): '
                     + ', '.join(f'{k.replace("_", " ")} {n}' for k, n in tm['applied'].items()
                                 if n or k != 'not_reported'))
    f = m.get('faults') or {}
    if f.get('sensor_fault_at_s') is not None:
        lines.append(f'  sensor fault declared at {f["sensor_fault_at_s"]:.3f} s '
                     f'(controller to the safe state)')
    for e in [e for e in f.get('events', []) if e['level'] == 'ERROR']:
        lines.append(f'  ERROR {e["node"]}: {e["message"]} (x{e["count"]})')
    return '\n'.join(lines)
