"""Offline analysis of a rig bag (no ROS): align the topics, compute the metrics."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from maglev_msgs_py import contract as c
from maglev_plant.rig import RigConfigError, load_rig, rig_from_dict

from .bagread import BagData, BagError, read_bag
from .metrics import Series, summarize


def rig_of(bag: BagData):
    """The rig the run used (from the bag's context), else the shipped default (warned)."""
    import yaml
    text = bag.context.get('rig')
    if text:
        try:
            data = yaml.safe_load(text)
            data.get('permanent_magnets', {}).pop('map_file', None)   # predictions are linear
            return rig_from_dict(data, f'{bag.path} (context)')
        except RigConfigError as exc:
            bag.warnings.append(f'rig in the bag context is invalid ({exc}); using the default')
    else:
        bag.warnings.append('no rig in the bag metadata: predictions use the default rig file')
    return load_rig()


def series_from_bag(bag: BagData) -> Series:
    """Measurement, command and load aligned on the measurement stamps."""
    meas = bag.columns.get(c.MEASUREMENT.name)
    if meas is None or len(meas.stamp_ns) == 0:
        raise BagError(f'{bag.path}: no {c.MEASUREMENT.name} messages; nothing to analyse')
    order = np.argsort(meas.stamp_ns, kind='stable')
    st = meas.stamp_ns[order]
    v = meas.values[order]
    n = len(st)

    def aligned(key: str, width: int, hold: bool) -> np.ndarray:
        """Values of ``key`` per measurement: the answer with the same stamp, or with
        ``hold`` the newest one stamped at or before it (zero-order hold)."""
        col = bag.columns.get(key)
        out = np.zeros((n, width))
        if col is None or len(col.stamp_ns) == 0:
            bag.warnings.append(f'no {key} messages: taken as zero')
            return out
        o = np.argsort(col.stamp_ns, kind='stable')
        cs, cv = col.stamp_ns[o], col.values[o]
        if hold:
            idx = np.searchsorted(cs, st, side='right') - 1
            ok = idx >= 0
            out[ok] = cv[idx[ok]]
            return out
        idx = np.searchsorted(st, cs)
        ok = (idx < n) & (st[np.minimum(idx, n - 1)] == cs)
        out[idx[ok]] = cv[ok]
        if (~ok).any():
            bag.warnings.append(f'{key}: {int((~ok).sum())} messages match no measurement')
        return out
    t = (st - st[0]) * 1e-9
    return Series(t, v[:, 0], v[:, 1], v[:, 2] - v[:, 3], v[:, 4] - v[:, 5],
                  aligned(c.COMMAND.name, 2, False), aligned(c.LOAD.name, 2, True))


def analyze_bag(path: str | Path, decode: str = 'generic', progress: bool = False
                ) -> dict[str, Any]:
    """Metrics and context of a bag (see docs/analysis.md for the schema)."""
    bag = read_bag(path, decode=decode, progress=progress)
    rig = rig_of(bag)
    series = series_from_bag(bag)
    from .quality import fault_events, loop_timing, observer_quality, true_state
    truth = true_state(bag, rig)
    if truth is not None:
        st = np.sort(bag.columns[c.MEASUREMENT.name].stamp_ns)
        idx = np.clip(np.searchsorted(truth[0], st), 0, len(truth[0]) - 1)
        if np.array_equal(truth[0][idx], st):
            series.touch_y = truth[1][idx, 6:8]
    metrics = summarize(series, rig)
    metrics['observer'] = observer_quality(bag, rig)
    metrics['timing'] = loop_timing(bag)
    metrics['faults'] = fault_events(bag)
    return {'bag': str(bag.path), 'context': {k: v for k, v in bag.context.items()
                                            if k in ('rig_name', 'scenario_name', 'mode',
                                                     'rate_hz', 'seed', 'plant', 'version')},
            'counts': bag.counts, 'metrics': metrics, 'warnings': bag.warnings,
            '_bag': bag, '_series': series, '_rig': rig}
