"""Streaming alignment of the rig topics (no ROS): per-chunk columns in, blocks of
consecutive samples out, so the analysis never holds a whole run.

The recorder writes in receive order; a command, truth or load sample arrives within
milliseconds of its measurement, or, re-sent to a recorder that lagged, up to the QoS
history later (``contract.SAMPLE_HISTORY``: 5 s at 1 kHz). The joiner
keeps what arrived and releases every sample stamped more than ``margin`` before the
newest measurement: those can no longer gain a partner. A partner arriving later than that
is counted and ignored.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from maglev_msgs_py import contract as c
from maglev_tools.analysis.metrics import Series

MARGIN_NS = 6_000_000_000   # the QoS history (5 s at 1 kHz) and a second to spare


@dataclass
class Block:
    """Consecutive measurement samples with their partners (NaN / -1 where none)."""

    series: Series            # t from the run's first measurement stamp [s]
    stamp_ns: np.ndarray      # (n,) measurement stamps
    meas_rx: np.ndarray       # (n,) receive time of the measurement at the recorder [ns]
    cmd_rx: np.ndarray        # (n,) receive time of the command answering it, -1: none
    est_stamp: np.ndarray     # (m,) stamps of estimates that have a true state
    est_err: np.ndarray       # (m, 8) estimate - truth, contract.STATE_CHANNELS order
    est_t: np.ndarray         # (m,) s, same origin as series.t
    state_rx: np.ndarray | None = None   # (n,) receive time of the estimate of each
    #                                      sample at the recorder [ns], -1: none
    sent: Sent | None = None           # send times, where the bag has them


@dataclass
class Sent:
    """When each sample's messages were sent (DDS source timestamps [ns], system clock;
    -1: none, or the reader had no send times)."""

    measurement: np.ndarray   # (n,) by the plant side
    state: np.ndarray         # (n,) by the observer
    command: np.ndarray       # (n,) by the controller


class _Buf:
    """Rows of one topic not yet released (stamp, receive time, values)."""

    def __init__(self, width: int) -> None:
        self.st = np.zeros(0, np.int64)
        self.rx = np.zeros(0, np.int64)
        self.tx = np.zeros(0, np.int64)     # send times; -1 where the reader has none
        self.v = np.zeros((0, width))

    def add(self, col) -> None:
        if col is None or len(col.stamp_ns) == 0:
            return
        self.st = np.concatenate([self.st, col.stamp_ns])
        self.rx = np.concatenate([self.rx, col.receive_ns])
        self.tx = np.concatenate([self.tx, col.send_ns if col.send_ns is not None
                                  else np.full(len(col.stamp_ns), -1, np.int64)])
        self.v = np.concatenate([self.v, col.values.reshape(len(col.stamp_ns), -1)])

    def take(self, horizon: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(stamp, receive, send, values) of the rows stamped below ``horizon``, in stamp
        order (stable)."""
        sel = self.st < horizon
        o = np.argsort(self.st[sel], kind='stable')
        out = self.st[sel][o], self.rx[sel][o], self.tx[sel][o], self.v[sel][o]
        self.st, self.rx, self.tx, self.v = (self.st[~sel], self.rx[~sel], self.tx[~sel],
                                             self.v[~sel])
        return out


class Joiner:
    """Aligns command, load and truth on the measurement stamps, and estimates on truth."""

    def __init__(self, rig, margin_ns: int = MARGIN_NS) -> None:
        self.rig = rig
        self.margin = margin_ns
        self.buf = {k: _Buf(w) for k, w in ((c.MEASUREMENT.name, 6), (c.COMMAND.name, 2),
                                            (c.LOAD.name, 2), (c.TRUTH.name, len(c.TRUTH_CHANNELS)),
                                            (c.STATE.name, 8))}
        self.newest = None
        self.released = -np.inf          # every stamp below this is out
        self.t0: int | None = None
        self.last_load = np.zeros(2)
        self.q = np.zeros(2)             # digital integral of the true Δi so far
        self.seen = {k: False for k in self.buf}
        self.late = {k: 0 for k in self.buf}
        self.unmatched = {c.COMMAND.name: 0, c.TRUTH.name: 0}

    def add(self, cols: dict) -> None:
        for k, b in self.buf.items():
            col = cols.get(k)
            if col is None or len(col.stamp_ns) == 0:
                continue
            self.seen[k] = True
            late = col.stamp_ns < self.released
            if late.any():             # arrived after its partners were released
                self.late[k] += int(late.sum())
                col = col.select(~late)
            b.add(col)
        m = cols.get(c.MEASUREMENT.name)
        if m is not None and len(m.stamp_ns):
            top = int(m.stamp_ns.max())
            self.newest = top if self.newest is None else max(self.newest, top)

    def take(self, final: bool = False) -> Block | None:
        """The next block of released samples (None if nothing is ready)."""
        if self.newest is None:
            return None
        horizon = np.inf if final else self.newest - self.margin
        if horizon <= self.released:
            return None
        st, rx, mtx, mv = self.buf[c.MEASUREMENT.name].take(horizon)
        cst, crx, ctx, cv = self.buf[c.COMMAND.name].take(horizon)
        lst, _, _, lv = self.buf[c.LOAD.name].take(horizon)
        tst, _, _, tv = self.buf[c.TRUTH.name].take(horizon)
        est, erx, etx, ev = self.buf[c.STATE.name].take(horizon)
        self.released = horizon
        if len(st) == 0 and len(est) == 0:
            return None
        if self.t0 is None and len(st):
            self.t0 = int(st[0])
        t0 = self.t0 if self.t0 is not None else 0
        n = len(st)
        u = np.zeros((n, 2))
        cmd_rx = np.full(n, -1, np.int64)
        idx = np.searchsorted(st, cst)
        ok = (idx < n) & (st[np.minimum(idx, max(n - 1, 0))] == cst) if n else np.zeros(
            len(cst), bool)
        u[idx[ok]] = cv[ok]                 # the last of equal stamps wins
        cmd_rx[idx[ok]] = crx[ok]
        cmd_tx = np.full(n, -1, np.int64)
        cmd_tx[idx[ok]] = ctx[ok]
        self.unmatched[c.COMMAND.name] += int((~ok).sum())
        state_rx, state_tx = np.full(n, -1, np.int64), np.full(n, -1, np.int64)
        if n and len(est):
            si = np.searchsorted(st, est).clip(0, n - 1)
            hit = st[si] == est
            state_rx[si[hit]] = erx[hit]
            state_tx[si[hit]] = etx[hit]
        # load: zero-order hold of the newest load stamped at or before each sample
        lall = np.vstack([self.last_load[None, :], lv])
        li = np.searchsorted(lst, st, side='right')          # 0: the carried value
        load = lall[li]
        if len(lv):
            self.last_load = lv[-1].copy()
        z_true = self._true_state(tst, tv)
        touch = None
        if len(tst):
            ti = np.searchsorted(tst, st).clip(0, len(tst) - 1)
            if n and np.array_equal(tst[ti], st):
                touch = z_true[ti, 6:8]
        e_ok = np.zeros(len(est), bool)
        err = np.zeros((0, 8))
        if len(tst) and len(est):
            ei = np.searchsorted(tst, est).clip(0, len(tst) - 1)
            e_ok = tst[ei] == est
            err = ev[e_ok] - z_true[ei[e_ok]]
        m = dict(zip(c.MEASUREMENT_CHANNELS, mv.T))
        s = Series((st - t0) * 1e-9, m['y_a'], m['y_b'], m['i_1'] - m['i_2'], m['i_3'] - m['i_4'],
                   u, load, touch)
        return Block(s, st, rx, cmd_rx, est[e_ok], err, (est[e_ok] - t0) * 1e-9, state_rx,
                     Sent(mtx, state_tx, cmd_tx))

    def _true_state(self, st: np.ndarray, v: np.ndarray) -> np.ndarray:
        """[Δi, ẏ, q, y] at the sensor points from /truth rows (stamp order); on a track
        against the electromagnets' rail there, as the sensors read and the observer
        estimates (a bag without the rail channels: a rail of 0)."""
        if len(st) == 0:
            return np.zeros((0, 8))
        col = dict(zip(c.TRUTH_CHANNELS, v.T))
        a2, he, T = self.rig.platform.a2, self.rig.electromagnets.height, self.rig.period
        dia, dib = col['i1'] - col['i2'], col['i3'] - col['i4']
        qa = self.q[0] + np.concatenate([[0.0], np.cumsum(dia)[:-1]]) * T
        qb = self.q[1] + np.concatenate([[0.0], np.cumsum(dib)[:-1]]) * T
        self.q = np.array([qa[-1] + dia[-1] * T, qb[-1] + dib[-1] * T])
        zero = np.zeros(len(st))
        r = {k: col.get(k, zero) for k in ('rail_a', 'rail_b', 'vrail_a', 'vrail_b')}
        return np.column_stack([dia, dib,
                                col['vy'] + a2 * col['vpsi'] - he * col['vphi'] - r['vrail_a'],
                                col['vy'] - a2 * col['vpsi'] - he * col['vphi'] - r['vrail_b'],
                                qa, qb,
                                col['y'] + a2 * col['psi'] - he * col['phi'] - r['rail_a'],
                                col['y'] - a2 * col['psi'] - he * col['phi'] - r['rail_b']])

    def warnings(self) -> list[str]:
        out = []
        for k in (c.COMMAND.name, c.LOAD.name):
            if not self.seen[k]:
                out.append(f'no {k} messages: taken as zero')
        if self.unmatched[c.COMMAND.name]:
            out.append(f'{c.COMMAND.name}: {self.unmatched[c.COMMAND.name]} messages match no '
                       f'measurement')
        for k, n in self.late.items():
            if n:
                out.append(f'{k}: {n} messages arrived more than {self.margin * 1e-9:g} s after '
                           f'their sample was analysed: ignored')
        return out
