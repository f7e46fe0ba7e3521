"""Observer quality, loop timing and fault events of a run (no ROS), accumulated block by
block so memory stays flat: percentiles come from a log-spaced histogram (0.1 %
resolution), lost messages from one bit per sample and topic."""
from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from maglev_msgs_py import contract as c

PER_SAMPLE = (c.MEASUREMENT, c.STATE, c.INNOVATION, c.COMMAND, c.COMMAND_HORIZON, c.TRUTH)


class Percentiles:
    """p50/p99/max of positive durations [s] from a log histogram (1 ns .. 1e3 s)."""

    BINS_PER_DECADE = 1000
    LO, DECADES = 1e-9, 12

    def __init__(self) -> None:
        self.counts = np.zeros(self.BINS_PER_DECADE * self.DECADES + 1, np.int64)
        self.max = -np.inf
        self.n = 0

    def add(self, x: np.ndarray) -> None:
        x = np.asarray(x, float)
        if not len(x):
            return
        self.max = max(self.max, float(x.max()))
        i = np.floor(np.log10(np.maximum(x, self.LO) / self.LO) * self.BINS_PER_DECADE)
        np.add.at(self.counts, np.clip(i.astype(np.int64), 0, len(self.counts) - 1), 1)
        self.n += len(x)

    def _q(self, q: float) -> float:
        k = np.searchsorted(np.cumsum(self.counts), q * self.n, side='left')
        return float(self.LO * 10 ** ((k + 0.5) / self.BINS_PER_DECADE))

    def result(self) -> dict[str, float]:
        if not self.n:
            return {}
        return {'p50': min(self._q(0.5), self.max), 'p99': min(self._q(0.99), self.max),
                'max': self.max}


class _Bits:
    """Which sample indices were seen (one bit each)."""

    def __init__(self) -> None:
        self.bits = np.zeros(0, np.uint8)

    def add(self, k: np.ndarray) -> None:
        k = k[k >= 0]
        if not len(k):
            return
        need = int(k.max()) // 8 + 1
        if need > len(self.bits):
            self.bits = np.concatenate([self.bits, np.zeros(max(need - len(self.bits),
                                                                len(self.bits)), np.uint8)])
        np.bitwise_or.at(self.bits, k >> 3, (1 << (k & 7)).astype(np.uint8))

    def count(self) -> int:
        return int(np.unpackbits(self.bits).sum())


class Timing:
    """Sample period, receive intervals, sensor-to-command latency, lost messages."""

    def __init__(self, period_ns: int) -> None:
        self.period_ns = period_ns
        self.diffs: Counter = Counter()
        self.last_stamp: int | None = None
        self.last_rx: int | None = None
        self.rx = Percentiles()
        self.lat = Percentiles()
        self.lo, self.hi = None, None
        self.seen = {t.name: None for t in PER_SAMPLE}

    def feed_columns(self, cols: dict) -> None:
        """Raw per-chunk columns (receive order): intervals and stamps per topic."""
        m = cols.get(c.MEASUREMENT.name)
        if m is not None and len(m.receive_ns):
            rx = m.receive_ns if self.last_rx is None else np.concatenate([[self.last_rx],
                                                                           m.receive_ns])
            self.rx.add(np.diff(rx) * 1e-9)
            self.last_rx = int(m.receive_ns[-1])
        for t in PER_SAMPLE:
            col = cols.get(t.name)
            if col is None or not len(col.stamp_ns):
                continue
            if self.seen[t.name] is None:
                self.seen[t.name] = _Bits()
            self.seen[t.name].add(np.round(col.stamp_ns / self.period_ns).astype(np.int64))
            lo, hi = int(col.stamp_ns.min()), int(col.stamp_ns.max())
            self.lo = lo if self.lo is None else min(self.lo, lo)
            self.hi = hi if self.hi is None else max(self.hi, hi)

    def feed_block(self, blk) -> None:
        st = blk.stamp_ns
        if len(st):
            d = np.diff(st if self.last_stamp is None else np.concatenate([[self.last_stamp], st]))
            self.diffs.update(d.tolist())
            self.last_stamp = int(st[-1])
        ok = blk.cmd_rx >= 0
        self.lat.add((blk.cmd_rx[ok] - blk.meas_rx[ok]) * 1e-9)

    def result(self, diagnostics: list[dict]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if sum(self.diffs.values()) < 1:
            return out
        vals = sorted(self.diffs.items())
        total, acc, period = sum(self.diffs.values()), 0, vals[0][0]
        for v, n in vals:                       # the median of the stamp intervals
            acc += n
            if acc * 2 >= total:
                period = v
                break
        out['period_s'] = period * 1e-9
        out['receive_interval_s'] = self.rx.result()
        if self.lat.n:
            out['sensor_to_command_latency_s'] = self.lat.result()
        expected = (self.hi - self.lo) // period + 1   # samples the run produced, any topic
        out['lost_messages'] = {k: (int(expected - b.count()) if b is not None else None)
                                for k, b in self.seen.items()}
        skipped = {}          # by design, not lost: after a backlog only the newest is answered
        for node in ('observer', 'controller'):
            last = [d for d in diagnostics if d['name'].endswith(node)
                    and 'skipped_stale' in d['values']]
            if last:
                skipped[node] = int(last[-1]['values']['skipped_stale'])
        if skipped:
            out['skipped_stale'] = skipped
        plant = [d for d in diagnostics if d['name'].endswith(('plant_sim', 'hardware_driver'))]
        if plant:
            v = plant[-1]['values']
            out['commands'] = {k: int(v[f'commands_{k}'])
                               for k in ('on_time', 'late', 'missing', 'on_horizon')
                               if f'commands_{k}' in v}
            if 'horizon_longest_run' in v:      # ticks in a row on the command horizon
                out['horizon_longest_run'] = int(v['horizon_longest_run'])
            if 'horizon_corrected' in v:        # of those, corrected by the plant side
                out['horizon_corrected'] = int(v['horizon_corrected'])
            if int(v.get('board_overruns', '0') or 0):   # the board emulator's clock paused
                out['board_overruns'] = int(v['board_overruns'])
                out['board_overrun_longest_ms'] = float(v['board_overrun_longest_ms'])
                out['board_overrun_at'] = v.get('board_overrun_at', '')
            if int(v.get('simulator_overruns', '0') or 0):   # the simulator paused: void
                out['simulator_overruns'] = int(v['simulator_overruns'])
                out['simulator_overrun_longest_ms'] = float(v['simulator_overrun_longest_ms'])
                out['simulator_overrun_at'] = v.get('simulator_overrun_at', '')
            n = sum(out['commands'].get(k, 0) for k in ('on_time', 'late'))
            out['on_time_fraction'] = out['commands'].get('on_time', 0) / n if n else None
            out['watchdog'] = v.get('watchdog')
            if v.get('stepping_wall_s'):            # the simulator's wall time for its ticks
                out['plant_stepping_wall_s'] = float(v['stepping_wall_s'])
            if v.get('latency_samples', '0') not in ('0', ''):   # measured by the plant itself
                out['sensor_to_command_latency_at_plant_s'] = {
                    q: float(v[f'latency_{q}_us']) * 1e-6 for q in ('p50', 'p99', 'max')}
                out['sensor_to_command_latency_at_plant_s']['n'] = int(v['latency_samples'])
        return out


class ObserverQuality:
    """RMS and peak of estimate − truth per state, up to a declared sensor fault (after it
    the estimate is not used)."""

    def __init__(self) -> None:
        self.n = 0
        self.sq = np.zeros(8)
        self.peak = np.zeros(8)

    def feed_block(self, blk, fault_stamp: int | None) -> None:
        err = blk.est_err
        if fault_stamp is not None:
            err = err[blk.est_stamp < fault_stamp]
        if len(err):
            self.n += len(err)
            self.sq += np.sum(err ** 2, axis=0)
            self.peak = np.maximum(self.peak, np.max(np.abs(err), axis=0))

    def result(self) -> dict[str, Any] | None:
        if not self.n:
            return None
        names = c.STATE.channels
        return {'samples': int(self.n),
                'rms': {k: float(np.sqrt(self.sq[i] / self.n)) for i, k in enumerate(names)},
                'peak': {k: float(self.peak[i]) for i, k in enumerate(names)},
                'units': dict(zip(c.STATE.channels, c.STATE.units))}


class Faults:
    """The first sensor-fault stamp and the coasted readings, from sensor_status."""

    def __init__(self) -> None:
        self.fault_stamp: int | None = None
        self.coasted = 0

    def feed_columns(self, cols: dict) -> None:
        st = cols.get(c.SENSOR_STATUS.name)
        if st is None or not len(st.stamp_ns):
            return
        self.coasted += int((st.col('invalid_a') > 0).sum() + (st.col('invalid_b') > 0).sum())
        hit = st.stamp_ns[st.col('fault') > 0]
        if len(hit):
            first = int(hit.min())
            self.fault_stamp = first if self.fault_stamp is None else min(self.fault_stamp, first)

    def result(self, diagnostics: list[dict], t0_ns: int | None) -> dict[str, Any]:
        """Plus the first WARN/ERROR status of each node and message (and how often)."""
        seen: dict[tuple[str, str], dict[str, Any]] = {}
        for d in diagnostics:
            if d['level'] < 1:
                continue
            key = (d['name'], d['message'])
            if key not in seen:
                seen[key] = {'node': d['name'], 'level': 'ERROR' if d['level'] >= 2 else 'WARN',
                             'message': d['message'], 'count': 0}
            seen[key]['count'] += 1
        at = (None if self.fault_stamp is None else
              float((self.fault_stamp - (t0_ns or 0)) * 1e-9))
        return {'sensor_fault_at_s': at, 'coasted_samples': self.coasted,
                'events': [e for e in seen.values() if e['level'] == 'ERROR']
                + [e for e in seen.values() if e['level'] == 'WARN']}


def format_timing(tm: dict[str, Any]) -> list[str]:
    """The summary's lines of ``metrics['timing']``: commands on time, the recorder's
    losses, foreign publishers, the board's pauses, the horizon, skipped backlogs."""
    lines: list[str] = []
    cm = tm.get('commands') or {}
    if tm.get('on_time_fraction') is not None:
        lines.append(f'  commands on time at the plant: {100 * tm["on_time_fraction"]:.2f} % '
                     f'({cm.get("on_time", 0)} of {cm.get("on_time", 0) + cm.get("late", 0)}; '
                     f'late {cm.get("late", 0)}, missing {cm.get("missing", 0)})')
    rec = tm.get('recorder')
    if rec is not None:
        lost = {k: v for k, v in rec['lost'].items() if v}
        late = {k: v for k, v in rec['before_first'].items() if v}
        lines.append('  recorder (publisher sequence numbers): ' + (
            'lost ' + ', '.join(f'{v} {k}' for k, v in lost.items()) if lost else
            'nothing lost') + ('; missed before its first message: ' + ', '.join(
                f'{v} {k}' for k, v in late.items()) if late else ''))
        if foreign := [f'{n} {topic} from {node}' for topic, by in
                       (rec.get('foreign') or {}).items() for node, n in by.items()]:
            lines.append('  FOREIGN publishers (not the topic\'s owner; refused by the nodes, '
                         'kept apart in the bag as TOPIC/foreign): ' + ', '.join(foreign))
    if n := tm.get('board_overruns'):
        lines.append(f'  the board paused its sample clock {n} times (the emulator, not run by '
                     f'the machine; longest gap {tm["board_overrun_longest_ms"]:.1f} ms)')
    if cm.get('on_horizon'):
        fb = tm.get('horizon_corrected')
        lines.append(f'  ran on the command horizon: {cm["on_horizon"]} ticks, the longest run '
                     f'{tm.get("horizon_longest_run", "?")} ticks'
                     + (f'; the plant side\'s feedback corrected {fb} of them' if fb else ''))
    if any((sk := tm.get('skipped_stale') or {}).values()):
        lines.append('  answered only the newest sample after a backlog (skipped_stale, not '
                     'lost): ' + ', '.join(f'{n} {k}' for k, n in sk.items()))
    return lines
