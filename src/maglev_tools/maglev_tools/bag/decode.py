"""Per-message decoders of the rig topics (generic rosbags deserialisation) and the
assembly of decoded rows into columns."""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from maglev_msgs_py import contract as c
from maglev_tools.bag.columns import STORE, Columns

_JOINT = {t.name: t for t in (c.MEASUREMENT, c.STATE, c.INNOVATION, c.COMMAND, c.TRUTH,
                              c.SENSOR_STATUS)}


def _ns(t) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def decoder_for(conn, key: str, mode: str = 'generic') -> Callable[[bytes, int], Any]:
    """Function ``(raw, receive_ns) -> row`` for one connection; the row is None for bytes
    that do not decode as the connection's type (anything can be in a bag)."""
    fn = _decoder_for(conn, key, mode)

    def safe(raw, t):
        try:
            return fn(raw, t)
        except Exception:      # rosbags raises several types for bytes it cannot read
            return None
    return fn if (key in _JOINT and mode == 'fast') else safe


def _undecodable(key: str, rows: list, out) -> list:
    """``rows`` without the None of messages that did not decode (counted in a warning)."""
    good = [r for r in rows if r is not None]
    if len(good) < len(rows):
        out.warnings.append(f'{key}: {len(rows) - len(good)} messages that do not decode '
                            f'skipped')
    return good


def _decoder_for(conn, key: str, mode: str) -> Callable[[bytes, int], Any]:
    des = STORE.deserialize_cdr
    msgtype = conn.msgtype
    if key in _JOINT:
        if mode == 'fast':
            from maglev_tools.bag.fastcdr import joint_state_decoder
            return joint_state_decoder()

        def joint(raw, t):
            m = des(raw, msgtype)
            return t, _ns(m.header.stamp), tuple(m.name), m.position
        return joint
    if key == c.LOAD.name:
        def load(raw, t):
            m = des(raw, msgtype)
            f, q = m.wrench.force, m.wrench.torque
            if f.x or f.z or q.x or q.y:      # off the contract (the plant rejected it)
                return t, _ns(m.header.stamp), (), (np.nan, np.nan)
            return t, _ns(m.header.stamp), (), (f.y, q.z)
        return load
    if key == c.CLOCK.name:
        return lambda raw, t: (t, _ns(des(raw, msgtype).clock), (), ())
    if key == c.COMMAND_HORIZON.name:     # the stamp only (header first: bytes 4-12)
        from maglev_tools.bag.write import header_stamp_ns
        return lambda raw, t: (t, header_stamp_ns(raw), (), ())
    if key == c.DIAGNOSTICS.name:
        def diag(raw, t):
            m = des(raw, msgtype)
            return t, _ns(m.header.stamp), [
                {'name': s.name, 'level': int(s.level), 'message': s.message,
                 'values': {kv.key: kv.value for kv in s.values}} for s in m.status]
        return diag
    return lambda raw, t: (t, 0, (), ())


def assemble(key: str, rows: list, out) -> Any:
    """Rows of one topic into :class:`~maglev_tools.bag.columns.Columns` (or diagnostics)."""
    if not isinstance(rows, FastRows):
        rows = _undecodable(key, rows, out)
    if key == c.DIAGNOSTICS.name:
        for t, st, statuses in rows:
            for s in statuses:
                out.diagnostics.append({'receive_ns': t, 'stamp_ns': st, **s})
        return None
    if key in _JOINT and (isinstance(rows, FastRows) or (rows and len(rows[0]) == 2)):
        return _assemble_fast(key, rows, out)      # fast path: raw bytes
    if key in _JOINT:
        names = _JOINT[key].channels
        good = [r for r in rows if len(r[3]) == len(names) and (not r[2] or tuple(r[2]) == names)]
        if len(good) < len(rows):
            out.warnings.append(f'{key}: {len(rows) - len(good)} messages with other channels '
                                f'skipped')
        rows = good
    elif key == c.LOAD.name:
        names = c.LOAD.channels
    else:
        names = ()
    n = len(rows)
    rx = np.fromiter((r[0] for r in rows), dtype=np.int64, count=n)
    st = np.fromiter((r[1] for r in rows), dtype=np.int64, count=n)
    vals = (np.array([np.asarray(r[3], dtype=float) for r in rows]).reshape(n, len(names))
            if names else np.zeros((n, 0)))
    return _finite(Columns(key, tuple(names), rx, st, vals), out)


def _finite(cols, out):
    """Drop rows with NaN/Inf: off the contract, every node rejected them too."""
    ok = np.isfinite(cols.values).all(axis=1)
    if ok.all():
        return cols
    out.warnings.append(f'{cols.topic}: {int((~ok).sum())} messages with NaN/Inf skipped')
    return cols.select(ok)


BATCH = 20000   # messages decoded at once on the fast path (bounds the raw bytes held)


class FastRows:
    """One JointState topic on the fast path, decoded in batches: at most BATCH raw
    messages are held at a time. Every batch is decoded against the layout of the topic's
    first message; messages off that layout are kept raw for the generic decoder."""

    def __init__(self, key: str) -> None:
        self.key = key
        self.ref: bytes | None = None
        self.pending: list[tuple[int, bytes]] = []
        self.parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.misfits: list[tuple[int, bytes]] = []

    def append(self, row: tuple[int, bytes]) -> None:
        if self.ref is None:
            self.ref = row[1]
        self.pending.append(row)
        if len(self.pending) >= BATCH:
            self.flush()

    def flush(self) -> None:
        from maglev_tools.bag.fastcdr import decode_many
        if not self.pending:
            return
        # the reference goes first: it fixes the layout and always matches itself;
        # st/pos hold the matching messages only, in order (reference first)
        st, pos, got, match = decode_many([self.ref] + [r[1] for r in self.pending])
        m = match[1:]
        if got != _JOINT[self.key].channels:
            m[:] = False
        if m.any():
            rx = np.fromiter((r[0] for r, ok in zip(self.pending, m) if ok), dtype=np.int64,
                             count=int(m.sum()))
            self.parts.append((rx, st[1:], pos[1:]))
        self.misfits += [r for r, ok in zip(self.pending, m) if not ok]
        self.pending = []


def _assemble_fast(key: str, rows, out):
    """Vectorised JointState columns; off-layout messages go through rosbags (the values
    are the same either way: tests compare both paths field by field)."""
    names = _JOINT[key].channels
    if not isinstance(rows, FastRows):
        fr = FastRows(key)
        for r in rows:
            fr.append(r)
        rows = fr
    rows.flush()
    if not rows.misfits:
        if not rows.parts:
            return Columns(key, names, np.zeros(0, np.int64), np.zeros(0, np.int64),
                           np.zeros((0, len(names))))
        rx, st, pos = (np.concatenate(x) for x in zip(*rows.parts))
        return _finite(Columns(key, names, rx, st, pos), out)
    generic = decoder_for(_Conn('sensor_msgs/msg/JointState'), key)
    fast = [(t, s_, names, p) for rx, st, pos in rows.parts for t, s_, p in zip(rx, st, pos)]
    slow = _undecodable(key, [generic(raw, t) for t, raw in rows.misfits], out)
    return assemble(key, sorted(fast + slow, key=lambda r: r[0]), out)


class _Conn:
    def __init__(self, msgtype: str) -> None:
        self.msgtype = msgtype
