"""Stalls of each loop process, read from the send and receive times in the bag (no ROS).

The recorder stores two times per message (:mod:`.bagwrite`): when its publisher sent it
(the DDS source timestamp) and when the recorder took it. With send times every
process's delay is a difference of two send times on the machine's one clock, so neither
the recorder nor the delivery is in it:

* **plant side** (simulator or hardware driver): how late each measurement was sent
  against the wall-clock schedule of the samples (send − stamp, minus its minimum over the
  next 100 samples). A simulator pause (overrun) moves the schedule on; the plant reports
  those itself (``timing.simulator_overruns``);
* **observer**: estimate sent − measurement sent, per sample;
* **controller**: command sent − estimate sent, per sample;
* **recorder**: measurement received − measurement sent: the delivery to the recorder
  (its own scheduling: it runs below the loop's priority). Not a stall of the loop.

A bag without send times (another recorder, or the generic reader) falls back to the
receive times: then each delay also holds the recorder's reception of the later message,
and ``times`` says ``receive``.

The first 200 samples (the plant's warm-up, paced by the graph rather than the wall clock)
are left out.

A sample a process skipped on purpose after a backlog (``skipped_stale``: it answered only
the newest) is delayed until the process's next answer: a stopped observer that wakes to a
backlog shows as the run of samples it skipped. An episode is a run of consecutive samples
over the threshold; its length is the longest delay in it. Which command the plant applied
meanwhile (on time, the horizon, the hold) is in the plant's own counts
(``timing.commands``); the episode says how many samples the process skipped.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from maglev_plant.appliedlog import AppliedRecord

THRESHOLD_MS = 3.0   # as the plant's stall detector (plant_sim.stall_threshold)
KEEP = 50            # episodes listed in the result (the longest ones); all are counted
PROCESSES = ('plant', 'observer', 'controller', 'recorder')
BASELINE_SAMPLES = 100   # look-ahead of the plant side's schedule baseline [samples]
WARMUP_SAMPLES = 200     # the plant's warm-up (plant_sim.warmup_ticks): paced by the graph


@dataclass
class Episode:
    """One stall of one process, as the bag shows it."""

    process: str        # one of PROCESSES
    at_s: float         # first sample concerned [s from the run's first measurement]
    longest_ms: float   # the longest delay in it [ms]
    samples: int        # samples over the threshold
    skipped: int        # of those, samples the process did not answer (skipped_stale):
    #                     their delay runs to its next answer
    first_sample: int = -1   # the samples concerned (their stamps / period)
    last_sample: int = -1


class _Runs:
    """Episodes of one process from per-sample delays, in consecutive parts."""

    def __init__(self, process: str, threshold_ns: float) -> None:
        self.process = process
        self.thr = threshold_ns
        self.done: list[Episode] = []
        self.open: dict[str, Any] | None = None    # k1, t0, longest_ns, samples, skipped
        self.last_ok_k = -1                        # newest sample with a delay under thr

    def feed(self, k: np.ndarray, t_s: np.ndarray, delay_ns: np.ndarray,
             skipped: np.ndarray) -> None:
        """Sample indices ``k`` (ascending), their times [s], delays [ns] (NaN: none
        defined) and which samples the process skipped (their delay runs to its next
        answer)."""
        have = ~np.isnan(delay_ns)
        over = have & (delay_ns > self.thr)
        ok_k = k[have & ~over]
        for i in np.flatnonzero(over):
            ki = int(k[i])
            j = np.searchsorted(ok_k, ki) - 1               # newest ok sample before ki
            last_ok = max(self.last_ok_k, int(ok_k[j]) if j >= 0 else -1)
            ep = self.open
            if ep is None or last_ok > ep['k1']:
                self._close()
                ep = self.open = {'k0': ki, 'k1': ki, 't0': float(t_s[i]),
                                  'longest_ns': 0.0, 'samples': 0, 'skipped': 0}
            ep['k1'] = ki
            ep['samples'] += 1
            ep['skipped'] += int(skipped[i])
            ep['longest_ns'] = max(ep['longest_ns'], float(delay_ns[i]))
        if len(ok_k):
            self.last_ok_k = max(self.last_ok_k, int(ok_k[-1]))
            if self.open is not None and self.last_ok_k > self.open['k1']:
                self._close()

    def _close(self) -> None:
        ep, self.open = self.open, None
        if ep is not None:
            self.done.append(Episode(self.process, round(ep['t0'], 4),
                                     round(ep['longest_ns'] * 1e-6, 2), ep['samples'],
                                     ep['skipped'], ep['k0'], ep['k1']))

    def finish(self) -> list[Episode]:
        self._close()
        return self.done


_FIELDS = ('k', 't', 'stamp', 'meas', 'state', 'cmd', 'meas_rx')


class LoopStalls:
    """Accumulates the episodes of every loop process over the blocks of a bag.

    Parameters
    ----------
    period_ns : int
        The loop's sample period [ns].
    threshold_ms : float
        A delay over this is a stall [ms].
    """

    def __init__(self, period_ns: int, threshold_ms: float = THRESHOLD_MS) -> None:
        self.period_ns = period_ns
        self.threshold_ms = threshold_ms
        self.runs = {p: _Runs(p, threshold_ms * 1e6) for p in PROCESSES}
        self.times: str | None = None   # 'send' (the bag's send times) or 'receive'
        self.first_k: int | None = None
        # samples not decided yet: they wait for a later estimate and command (a skipped
        # sample's delay runs to the next answer) and for the plant side's look-ahead
        self._pending = {f: np.zeros(0) for f in _FIELDS}

    def feed_block(self, blk) -> None:
        """One :class:`~maglev_tools.analysis.stream.Block` (stamp order, consecutive blocks)."""
        st, mrx = blk.stamp_ns, blk.meas_rx
        if not len(st):
            return
        if self.times is None:        # decided on the first block: send times, if stored
            tx = blk.sent
            self.times = ('send' if tx is not None and (tx.measurement > 0).all()
                          and np.any(tx.measurement != mrx) else 'receive')
        if self.times == 'send':      # when each process sent its message of the sample
            m, e, u = blk.sent.measurement, blk.sent.state, blk.sent.command
        else:                         # when the recorder received it
            m, u = mrx, blk.cmd_rx
            e = blk.state_rx if blk.state_rx is not None else np.full(len(st), -1)
        k = np.round(st / self.period_ns).astype(np.int64)
        if self.first_k is None:
            self.first_k = int(k[0])
        run = k >= self.first_k + WARMUP_SAMPLES   # the warm-up is not on the wall clock
        new = dict(zip(_FIELDS, (k, blk.series.t, st, m, e, u, mrx)))
        for f in _FIELDS:
            self._pending[f] = np.concatenate([self._pending[f], new[f][run].astype(float)])
        self._decide(final=False)

    def _decide(self, final: bool) -> None:
        p = self._pending
        n = len(p['k'])
        if not final:
            answered = np.flatnonzero((p['state'] >= 0) & (p['cmd'] >= 0))
            n = min(n - BASELINE_SAMPLES + 1, answered[-1] + 1 if len(answered) else 0)
        if n <= 0:
            return
        d = {f: v[:n] for f, v in p.items()}
        self._pending = {f: v[n:] for f, v in p.items()}
        k, t = d['k'].astype(np.int64), d['t']
        e, u = _next_answer(d['state']), _next_answer(d['cmd'])
        if self.times == 'send':
            self.runs['recorder'].feed(k, t, d['meas_rx'] - d['meas'], np.zeros(n, bool))
        self.runs['observer'].feed(k, t, e - d['meas'], d['state'] < 0)
        has_state = d['state'] >= 0
        self.runs['controller'].feed(k, t, np.where(has_state, u - d['state'], np.nan),
                                     has_state & (d['cmd'] < 0))
        # plant side: lateness against the wall-clock schedule, (time − stamp) minus its
        # minimum over the next BASELINE_SAMPLES samples (a simulator pause moves the
        # schedule on; the plant reports those itself, timing.simulator_overruns)
        late = d['meas'] - d['stamp']
        rest = self._pending
        ahead = np.concatenate([late, (rest['meas'] - rest['stamp'])[:BASELINE_SAMPLES - 1],
                                np.full(BASELINE_SAMPLES, np.inf)])
        base = np.lib.stride_tricks.sliding_window_view(
            ahead[:n + BASELINE_SAMPLES - 1], BASELINE_SAMPLES).min(axis=1)
        self.runs['plant'].feed(k, t, late - base, np.zeros(n, bool))

    def result(self) -> dict[str, Any]:
        """``threshold_ms``; ``times`` ('send' or 'receive'); per process ``count``,
        ``worst_ms`` and ``worst_at_s`` (the recorder only with send times); ``episodes``:
        the longest :data:`KEEP`, in time order."""
        self._decide(final=True)
        eps = [e for r in self.runs.values() for e in r.finish()]
        by = {}
        for p in PROCESSES:
            if p == 'recorder' and self.times != 'send':
                continue
            mine = [e for e in eps if e.process == p]
            worst = max(mine, key=lambda e: e.longest_ms) if mine else None
            by[p] = {'count': len(mine), 'worst_ms': worst.longest_ms if worst else 0.0,
                     'worst_at_s': worst.at_s if worst else None}
        kept = sorted(sorted(eps, key=lambda e: -e.longest_ms)[:KEEP], key=lambda e: e.at_s)
        return {'threshold_ms': self.threshold_ms, 'times': self.times or 'receive',
                'by_process': by, 'episodes': [asdict(e) for e in kept]}


def _next_answer(x: np.ndarray) -> np.ndarray:
    """Each sample's time, or for one the process skipped (-1) the time of its next
    answer (NaN if none follows)."""
    v = np.where(x >= 0, x, np.nan)
    idx = np.where(~np.isnan(v), np.arange(len(v)), len(v))
    nxt = np.minimum.accumulate(idx[::-1])[::-1]
    return np.append(v, np.nan)[nxt]


def format_line(r: dict[str, Any]) -> str:
    """One summary line of a :meth:`LoopStalls.result`."""
    names = {'plant': 'plant side', 'observer': 'observer', 'controller': 'controller',
             'recorder': 'delivery to the recorder'}
    parts = []
    for p, b in r['by_process'].items():
        parts.append(f'{names[p]} {b["count"]}' + (
            f' (worst {b["worst_ms"]:.1f} ms at {b["worst_at_s"]:.3f} s)' if b['count'] else ''))
    return (f'  loop stalls in the bag ({r["times"]} times, over {r["threshold_ms"]:g} ms): '
            + ', '.join(parts))


def format_applied(r: dict[str, Any]) -> str | None:
    """One summary line: what the plant applied during the longest stall of a loop
    process (the episodes carry ``applied`` when the run folder has the plant's per-tick
    record); None without it."""
    eps = [e for e in r.get('episodes', []) if 'applied' in e and e['process'] != 'recorder']
    if not eps:
        return None
    e = max(eps, key=lambda e: e['longest_ms'])
    did = ', '.join(f'{k.replace("_", " ")} {n}' for k, n in e['applied'].items() if n)
    return (f'  the longest loop stall ({e["process"]}, {e["longest_ms"]:.1f} ms at '
            f'{e["at_s"]:.3f} s, samples {e["first_sample"]}-{e["last_sample"]}): the plant '
            f'applied {did or "nothing recorded"}')


def add_applied(metrics: dict[str, Any], record: AppliedRecord) -> None:
    """Totals of the plant's per-tick record (``timing.applied``), and for each loop stall
    what the ticks that needed its samples' commands applied (``episode['applied']``: the
    command answering sample k is due at tick k + 1)."""
    metrics['timing']['applied'] = record.totals()
    for e in (metrics.get('loop_stalls') or {}).get('episodes', []):
        if e.get('first_sample', -1) >= 0:
            e['applied'] = record.counts(e['first_sample'] + 1, e['last_sample'] + 1)
