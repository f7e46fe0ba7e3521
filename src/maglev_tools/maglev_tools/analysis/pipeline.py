"""Offline analysis of a rig bag (no ROS): align the topics, compute the metrics."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from maglev_msgs_py import contract as c
from maglev_msgs_py.node.stall import STALLS_FILE, read_stalls
from maglev_msgs_py.node.stall import summarize as stall_summary
from maglev_plant.appliedlog import APPLIED_FILE, read_applied
from maglev_plant.rig import Rig, RigConfigError, load_rig, rig_from_dict
from maglev_tools.analysis.metrics import Series
from maglev_tools.bag.read import BagData, BagError, bag_folder, iter_columns, read_bag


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


class PlotData:
    """What the plots need, at most ~LIMIT rows: the full series up to LIMIT samples,
    beyond that a min/max envelope per bin of samples (spikes stay visible)."""

    LIMIT = 20_000

    def __init__(self, n_total: int) -> None:
        self.D = 1 if n_total <= self.LIMIT else -(-n_total // (self.LIMIT // 2))
        self.parts: list[Series] = []
        self.carry: Series | None = None
        self.est: list[tuple[np.ndarray, np.ndarray]] = []
        self.lat: list[tuple[np.ndarray, np.ndarray]] = []

    def feed(self, blk) -> None:
        s, D = blk.series, self.D
        ok = blk.cmd_rx >= 0
        # copies: a strided view would keep the whole block alive
        self.lat.append((s.t[ok][::D].copy(), ((blk.cmd_rx - blk.meas_rx)[ok] * 1e-9)[::D].copy()))
        self.est.append((blk.est_t[::D].copy(), blk.est_err[::D][:, [6, 2]]))
        if D == 1:
            self.parts.append(s)
            return
        if self.carry is not None:
            s = _cat([self.carry, s])
        full = len(s.t) // D * D
        if full:
            self.parts.append(_envelope(s, full, D))
        self.carry = _slice(s, slice(full, None)) if full < len(s.t) else None

    def series(self) -> Series:
        parts = self.parts + ([_envelope(self.carry, len(self.carry.t), len(self.carry.t))]
                              if self.carry is not None and self.D > 1 else [])
        return _cat(parts) if parts else Series(*(np.zeros((0,) + sh) for sh in
                                                  ((), (), (), (), (), (2,), (2,))))

    def extras(self) -> dict[str, np.ndarray]:
        cat = lambda xs, w: (np.concatenate(xs) if xs else np.zeros((0,) + w))   # noqa: E731
        return {'est_t': cat([e[0] for e in self.est], ()),
                'est_err': cat([e[1] for e in self.est], (2,)),
                'lat_t': cat([x[0] for x in self.lat], ()),
                'lat_s': cat([x[1] for x in self.lat], ())}


def _slice(s: Series, sl) -> Series:
    return Series(s.t[sl], s.y_a[sl], s.y_b[sl], s.di_a[sl], s.di_b[sl], s.u[sl], s.load[sl],
                  None if s.touch_y is None else s.touch_y[sl])


def _cat(parts: list[Series]) -> Series:
    touch = (None if any(p.touch_y is None for p in parts) else
             np.concatenate([p.touch_y for p in parts]))
    return Series(*(np.concatenate([getattr(p, f) for p in parts]) for f in
                    ('t', 'y_a', 'y_b', 'di_a', 'di_b', 'u', 'load')), touch)


def _envelope(s: Series, n: int, D: int) -> Series:
    """Two rows per bin of D samples: the minimum at the bin's first time, the maximum at
    its last (the load: its first value)."""
    def env(x):
        x = x[:n].reshape(n // D, D, *x.shape[1:])
        out = np.empty((2 * (n // D),) + x.shape[2:])
        out[0::2], out[1::2] = x.min(axis=1), x.max(axis=1)
        return out
    t = s.t[:n].reshape(-1, D)
    tt = np.empty(2 * len(t))
    tt[0::2], tt[1::2] = t[:, 0], t[:, -1]
    load = np.repeat(s.load[:n:D], 2, axis=0)
    return Series(tt, env(s.y_a), env(s.y_b), env(s.di_a), env(s.di_b), env(s.u), load, None)


@dataclass
class Analysis:
    """What :func:`analyze_bag` found: the report (JSON-able, :meth:`report`; its schema
    is docs/analysis.md) and the data behind it, for the plots."""

    bag: str                          # the bag's folder
    context: dict[str, str]           # rig, scenario, mode, rate, seed, plant, version
    counts: dict[str, int]            # messages per topic
    metrics: dict[str, Any]
    warnings: list[str]
    data: BagData                     # what was read: diagnostics, context, counts
    series: Series                    # the plot's time series (decimated)
    plot_extras: dict[str, np.ndarray]   # estimate error and latency, if recorded
    rig: Rig

    def report(self) -> dict[str, Any]:
        """The JSON-able part: bag, context, counts, metrics, warnings."""
        return {'bag': self.bag, 'context': self.context, 'counts': self.counts,
                'metrics': self.metrics, 'warnings': self.warnings}


def analyze_bag(path: str | Path, decode: str = 'fast', progress: bool = False
                ) -> Analysis:
    """Metrics and context of a bag (see docs/analysis.md for the schema), in two streaming
    passes: memory does not grow with the length of the run on the fast path (the
    recorder's MCAP files); ``decode='generic'`` reads the whole bag through rosbags."""
    from maglev_tools.analysis.completeness import check_record
    from maglev_tools.analysis.cpu import cpu_use
    from maglev_tools.analysis.loopstalls import LoopStalls, add_applied
    from maglev_tools.analysis.metrics import Summary
    from maglev_tools.analysis.quality import Faults, ObserverQuality, Timing
    from maglev_tools.analysis.stream import Joiner
    path = bag_folder(path)
    if decode == 'generic':
        whole = read_bag(path, decode='generic', progress=progress)
        bag, source = whole, lambda: iter([whole.columns])
    else:
        bag, first = iter_columns(path, progress=progress)
        used = {'first': False}

        def source():
            if not used['first']:
                used['first'] = True
                return first
            return iter_columns(path, out=BagData(path, {}, {}))[1]   # pass 2: no duplicates
    rig = rig_of(bag)
    summary, timing, faults = Summary(rig), Timing(int(round(rig.period * 1e9))), Faults()
    joiner = Joiner(rig)
    seen = LoopStalls(int(round(rig.period * 1e9)))
    guard = StampGuard()
    for blk in _blocks(source(), joiner, lambda cols: (timing.feed_columns(cols),
                                                      faults.feed_columns(cols)), guard):
        summary.feed(blk.series)
        timing.feed_block(blk)
        seen.feed_block(blk)
    if summary.n == 0:
        raise BagError(f'{path}: no {c.MEASUREMENT.name} messages; nothing to analyse')
    summary.start_pass2()
    quality, plot = ObserverQuality(), PlotData(summary.n)
    for blk in _blocks(source(), Joiner(rig), lambda cols: None):
        summary.feed(blk.series)
        quality.feed_block(blk, faults.fault_stamp)
        plot.feed(blk)
    metrics = summary.result()
    metrics['observer'] = quality.result()
    metrics['timing'] = timing.result(bag.diagnostics)
    metrics['faults'] = faults.result(bag.diagnostics, joiner.t0)
    metrics['cpu'] = cpu_use(bag.diagnostics,
                             realtime_run=bag.context.get('mode', 'realtime') != 'lockstep')
    if bag.context.get('recorder_lost'):      # the recorder's own count (sequence numbers)
        metrics['timing']['recorder'] = recorder_losses(bag.context['recorder_lost'])
    metrics['record'] = check_record(bag.context, bag.counts, metrics['timing'].get('recorder'),
                                     metrics['timing'], metrics['duration_s'])
    metrics['verdict']['complete'] = metrics['record']['complete']
    if bag.context.get('mode', 'realtime') != 'lockstep':   # wall-clock delays matter
        metrics['loop_stalls'] = seen.result()
    applied = path.parent / APPLIED_FILE
    if applied.exists():           # what each tick applied (plant_sim.applied_file)
        add_applied(metrics, read_applied(applied))
    stalls = path.parent / STALLS_FILE
    if stalls.exists():            # beside the bag in a run folder (`maglev run` realtime)
        metrics['stalls'] = stall_summary(read_stalls(stalls))
    bag.warnings.extend(joiner.warnings())
    if guard.warning():
        bag.warnings.append(guard.warning())
    context = {k: v for k, v in bag.context.items()
               if k in ('rig_name', 'scenario_name', 'mode', 'rate_hz', 'seed', 'plant',
                        'version')}
    return Analysis(str(bag.path), context, bag.counts, metrics, bag.warnings, bag,
                    plot.series(), plot.extras(), rig)


def recorder_losses(text: str) -> dict[str, Any]:
    """The recorder's ``recorder_lost`` record (bag metadata, JSON) by topic short name:
    ``lost`` (None for a topic with several writers), ``before_first``, and ``foreign``
    (messages of publishers that do not own the topic, by node: kept on TOPIC/foreign)."""
    import json
    try:
        data = json.loads(text)
        short = lambda d: {k.rsplit('/', 1)[-1]: v for k, v in (d or {}).items()}  # noqa: E731
        return {'lost': short(data.get('lost')), 'before_first': short(data.get('before_first')),
                'foreign': short(data.get('foreign'))}
    except (ValueError, AttributeError):
        return {'lost': {}, 'before_first': {}, 'foreign': {}, 'unreadable': str(text)[:200]}


class StampGuard:
    """Leaves out messages stamped outside the run: earlier than an hour before, or later
    than 30 days after, the median measurement stamp of the first chunk (an absurd stamp
    would otherwise make the per-sample bookkeeping allocate for years of samples). Counts
    what it left out, per topic, for a warning."""

    BEFORE_NS, AFTER_NS = 3600 * 10**9, 30 * 86400 * 10**9

    def __init__(self) -> None:
        self.ref: int | None = None
        self.dropped: dict[str, int] = {}

    def filter(self, cols: dict) -> dict:
        m = cols.get(c.MEASUREMENT.name)
        if self.ref is None and m is not None and len(m.stamp_ns):
            self.ref = int(np.median(m.stamp_ns))
        if self.ref is None:
            return cols
        out = {}
        for key, col in cols.items():
            if col is not None and len(col.stamp_ns):
                ok = ((col.stamp_ns >= self.ref - self.BEFORE_NS)
                      & (col.stamp_ns <= self.ref + self.AFTER_NS))
                if not ok.all():
                    self.dropped[key] = self.dropped.get(key, 0) + int((~ok).sum())
                    col = col.select(ok)
            out[key] = col
        return out

    def warning(self) -> str | None:
        if not self.dropped:
            return None
        return ('messages stamped outside the run left out (not a sample of it): '
                + ', '.join(f'{n} {k}' for k, n in self.dropped.items()))


def _blocks(chunks, joiner, on_columns, guard: StampGuard | None = None):
    """Blocks of aligned samples from per-chunk columns."""
    guard = guard or StampGuard()
    for cols in chunks:
        cols = guard.filter(cols)
        on_columns(cols)
        joiner.add(cols)
        blk = joiner.take()
        if blk is not None:
            yield blk
    blk = joiner.take(final=True)
    if blk is not None:
        yield blk
