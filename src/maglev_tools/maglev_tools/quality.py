"""Observer quality and loop timing from a bag (no ROS)."""
from __future__ import annotations

from typing import Any

import numpy as np

from maglev_msgs_py import contract as c

from .bagread import BagData

PER_SAMPLE = (c.MEASUREMENT, c.STATE, c.INNOVATION, c.COMMAND, c.TRUTH)


def true_state(bag: BagData, rig) -> tuple[np.ndarray, np.ndarray] | None:
    """(stamps, (N, 8) true [Δi, ẏ, q, y] at the sensor points) from /truth, if recorded."""
    tr = bag.columns.get(c.TRUTH.name)
    if tr is None or len(tr.stamp_ns) == 0:
        return None
    o = np.argsort(tr.stamp_ns, kind='stable')
    x = tr.values[o]
    col = {n: x[:, i] for i, n in enumerate(tr.names)}
    a2, he = rig.platform.a2, rig.electromagnets.height
    dia, dib = col['i1'] - col['i2'], col['i3'] - col['i4']
    T = rig.period
    qa = np.concatenate([[0.0], np.cumsum(dia)[:-1]]) * T   # the digital integral
    qb = np.concatenate([[0.0], np.cumsum(dib)[:-1]]) * T
    z = np.column_stack([dia, dib,
                         col['vy'] + a2 * col['vpsi'] - he * col['vphi'],
                         col['vy'] - a2 * col['vpsi'] - he * col['vphi'],
                         qa, qb,
                         col['y'] + a2 * col['psi'] - he * col['phi'],
                         col['y'] - a2 * col['psi'] - he * col['phi']])
    return tr.stamp_ns[o], z


def observer_quality(bag: BagData, rig) -> dict[str, Any] | None:
    """RMS and peak estimation error per state (estimate vs truth, same stamps), up to a
    declared sensor fault (after it the estimate is not used)."""
    truth = true_state(bag, rig)
    est = bag.columns.get(c.STATE.name)
    if truth is None or est is None or len(est.stamp_ns) == 0:
        return None
    ts, z = truth
    idx = np.searchsorted(ts, est.stamp_ns)
    ok = (idx < len(ts)) & (ts[np.minimum(idx, len(ts) - 1)] == est.stamp_ns)
    st = bag.columns.get(c.SENSOR_STATUS.name)
    if st is not None and (st.col('fault') > 0).any():
        ok &= est.stamp_ns < st.stamp_ns[np.flatnonzero(st.col('fault') > 0)[0]]
    err = est.values[ok] - z[idx[ok]]
    return {'samples': int(ok.sum()),
            'rms': {n: float(np.sqrt(np.mean(err[:, i] ** 2))) for i, n in enumerate(est.names)},
            'peak': {n: float(np.max(np.abs(err[:, i]))) for i, n in enumerate(est.names)},
            'units': dict(zip(c.STATE.channels, c.STATE.units))}


def _pct(x: np.ndarray) -> dict[str, float]:
    if len(x) == 0:
        return {}
    return {'p50': float(np.percentile(x, 50)), 'p99': float(np.percentile(x, 99)),
            'max': float(np.max(x))}


def loop_timing(bag: BagData) -> dict[str, Any]:
    """Sample intervals, sensor-to-command latency (recorder receive times), late/missing
    commands (the plant's own counters) and messages lost per topic (stamp gaps)."""
    out: dict[str, Any] = {}
    meas = bag.columns.get(c.MEASUREMENT.name)
    if meas is None or len(meas.stamp_ns) < 2:
        return out
    st = np.sort(meas.stamp_ns)
    period = int(np.median(np.diff(st)))
    out['period_s'] = period * 1e-9
    out['receive_interval_s'] = _pct(np.diff(np.sort(meas.receive_ns)) * 1e-9)
    cmd = bag.columns.get(c.COMMAND.name)
    if cmd is not None and len(cmd.stamp_ns):
        rx = dict(zip(meas.stamp_ns.tolist(), meas.receive_ns.tolist()))
        lat = np.array([r - rx[s] for s, r in zip(cmd.stamp_ns.tolist(), cmd.receive_ns.tolist())
                        if s in rx]) * 1e-9
        out['sensor_to_command_latency_s'] = _pct(lat)
    cols = [bag.columns.get(t.name) for t in PER_SAMPLE]
    stamps = [c_.stamp_ns for c_ in cols if c_ is not None and len(c_.stamp_ns)]
    lo, hi = min(x.min() for x in stamps), max(x.max() for x in stamps)
    expected = (hi - lo) // period + 1      # samples the run produced, on any topic
    lost = {t.name: (int(expected - len(np.unique(c_.stamp_ns))) if c_ is not None else None)
            for t, c_ in zip(PER_SAMPLE, cols)}
    out['lost_messages'] = lost
    plant = [d for d in bag.diagnostics if d['name'].endswith(('plant_sim', 'hardware_driver'))]
    if plant:
        v = plant[-1]['values']
        out['commands'] = {k: int(v[f'commands_{k}']) for k in ('on_time', 'late', 'missing')
                           if f'commands_{k}' in v}
        total = sum(out['commands'].get(k, 0) for k in ('on_time', 'late'))
        out['on_time_fraction'] = out['commands'].get('on_time', 0) / total if total else None
        out['watchdog'] = v.get('watchdog')
    return out


def fault_events(bag: BagData) -> dict[str, Any]:
    """What went wrong, from /diagnostics and sensor_status: the first WARN/ERROR status of
    each node and message (with how often it was sent), and when the observer declared a
    sensor fault (sample time from the first measurement) [s]."""
    seen: dict[tuple[str, str], dict[str, Any]] = {}
    for d in bag.diagnostics:
        if d['level'] < 1:
            continue
        key = (d['name'], d['message'])
        if key not in seen:
            seen[key] = {'node': d['name'], 'level': 'ERROR' if d['level'] >= 2 else 'WARN',
                         'message': d['message'], 'count': 0}
        seen[key]['count'] += 1
    fault_at = None
    st = bag.columns.get(c.SENSOR_STATUS.name)
    meas = bag.columns.get(c.MEASUREMENT.name)
    if st is not None and len(st.stamp_ns):
        hit = np.flatnonzero(st.col('fault') > 0)
        if hit.size:
            t0 = int(meas.stamp_ns.min()) if meas is not None and len(meas.stamp_ns) else 0
            fault_at = float((st.stamp_ns[hit[0]] - t0) * 1e-9)
    return {'sensor_fault_at_s': fault_at,
            'coasted_samples': int((st.values[:, :2] > 0).sum()) if st is not None else 0,
            'events': [e for e in seen.values() if e['level'] == 'ERROR']
            + [e for e in seen.values() if e['level'] == 'WARN']}
