"""The fast path of :func:`~maglev_tools.bagread.read_bag` for the recorder's own MCAP
files: chunk by chunk (:mod:`.mcapfast`), each rig topic decoded as one byte array
(:mod:`.fastcdr`); messages off the topic's layout and the small topics (diagnostics,
parameter events) go through rosbags' deserialiser. Tested field by field against the
generic path."""
from __future__ import annotations

from typing import Any

import numpy as np

from maglev_msgs_py import contract as c

from .decode import _JOINT, _finite, assemble, decoder_for
from .fastcdr import decode_rows, decode_wrench_rows
from .mcapfast import ChannelMessages


class _Topic:
    """Accumulates one rig topic: vectorised parts plus the generic leftovers."""

    def __init__(self, key: str, conn) -> None:
        self.key, self.conn = key, conn
        self.ref: bytes | None = None
        self.parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.slow: list = []
        self.generic = decoder_for(conn, key, 'generic')

    def add(self, cm: ChannelMessages) -> None:
        if self.ref is None:
            self.ref = cm.raw(0)
        if self.key in _JOINT or self.key in (c.LOAD.name, c.CLOCK.name):
            same, rows = cm.fixed(len(self.ref))
            st, vals, ok = self._decode(rows)
            idx = np.flatnonzero(same)
            self.parts.append((cm.log_ns[idx[ok]], st[ok], vals[ok]))
            rest = np.concatenate([np.flatnonzero(~same), idx[~ok]])
        else:
            rest = np.arange(len(cm.log_ns))
        self.slow += [self.generic(cm.raw(i), int(cm.log_ns[i])) for i in np.sort(rest)]

    def _decode(self, rows: np.ndarray):
        if self.key in _JOINT:
            st, pos, names, ok = decode_rows(rows, self.ref)
            if names != _JOINT[self.key].channels:
                ok[:] = False
            return st, pos, ok
        if self.key == c.LOAD.name:
            st, w, ok = decode_wrench_rows(rows, self.ref)
            vals = w[:, [1, 5]].copy()
            vals[np.any(w[:, [0, 2, 3, 4]] != 0, axis=1)] = np.nan   # off the contract
            return st, vals, ok
        sec = rows[:, 4:8].copy().view('<i4').ravel().astype(np.int64)   # Clock
        nsec = rows[:, 8:12].copy().view('<u4').ravel().astype(np.int64)
        ok = np.full(len(rows), len(self.ref) == 12)
        return sec * 1_000_000_000 + nsec, np.zeros((len(rows), 0)), ok

    def columns(self, out) -> Any:
        from .bagread import Columns
        if self.key == c.DIAGNOSTICS.name or (not self.parts and self.key not in _JOINT
                                              and self.key not in (c.LOAD.name, c.CLOCK.name)):
            return assemble(self.key, self.slow, out)
        names = (_JOINT[self.key].channels if self.key in _JOINT else
                 c.LOAD.channels if self.key == c.LOAD.name else ())
        width = len(names)
        parts = self.parts or [(np.zeros(0, np.int64), np.zeros(0, np.int64),
                                np.zeros((0, width)))]
        rx, st, vals = (np.concatenate(x) for x in zip(*parts))
        if self.slow:
            gen = assemble(self.key, self.slow, out)
            rx, st = np.concatenate([rx, gen.receive_ns]), np.concatenate([st, gen.stamp_ns])
            vals = np.concatenate([vals, gen.values.reshape(len(gen.stamp_ns), width)])
        o = np.argsort(rx, kind='stable')
        return _finite(Columns(self.key, tuple(names), rx[o], st[o], vals[o]), out)


def read_direct(chunks, chans: dict[int, str], conns: dict[str, Any], keys: dict[str, str],
                out, bar=None) -> None:
    """Fill ``out.columns`` from the chunks; ``conns``/``keys`` map topic -> connection /
    contract key (only the rig topics)."""
    topics: dict[int, _Topic] = {}
    for cid, topic in chans.items():
        if topic in keys:
            topics[cid] = _Topic(keys[topic], conns[topic])
    for chunk in chunks:
        for cid, cm in chunk.items():
            t = topics.get(cid)
            if t is not None and len(cm.log_ns):
                t.add(cm)
            if bar is not None:
                bar.update(len(cm.log_ns))
    for t in topics.values():
        out.columns[t.key] = t.columns(out)
