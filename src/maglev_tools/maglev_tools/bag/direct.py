"""The fast path of :func:`~maglev_tools.bag.read.read_bag` for the recorder's own MCAP
files: chunk by chunk (:mod:`.mcapfast`), each rig topic decoded as one byte array
(:mod:`.fastcdr`); messages off the topic's layout and the small topics (diagnostics,
parameter events) go through rosbags' deserialiser. Tested field by field against the
generic path."""
from __future__ import annotations

from typing import Any

import numpy as np

from maglev_msgs_py import contract as c
from maglev_tools.bag.columns import Columns
from maglev_tools.bag.decode import _JOINT, _finite, assemble, decoder_for
from maglev_tools.bag.fastcdr import decode_rows, decode_wrench_rows
from maglev_tools.bag.mcapfast import ChannelMessages


class _Topic:
    """Decodes one rig topic chunk by chunk: vectorised where the layout allows, rosbags'
    deserialiser for the rest."""

    def __init__(self, key: str, conn) -> None:
        self.key, self.conn = key, conn
        self.ref: bytes | None = None
        self.generic = decoder_for(conn, key, 'generic')
        self.vector = self.key in _JOINT or self.key in (c.LOAD.name, c.CLOCK.name)
        self.names = (_JOINT[key].channels if key in _JOINT else
                      c.LOAD.channels if key == c.LOAD.name else ())

    def chunk(self, cm: ChannelMessages, out) -> Any:
        """This chunk's messages as Columns (diagnostics: appended to ``out``), in
        receive order, NaN/Inf and off-contract rows dropped with a warning."""
        if self.ref is None:
            self.ref = cm.raw(0)
        if not self.vector:
            rows = [self.generic(cm.raw(i), int(cm.log_ns[i])) for i in range(len(cm.log_ns))]
            return assemble(self.key, rows, out)
        same, raws = cm.fixed(len(self.ref))
        st, vals, ok = self._decode(raws)
        idx = np.flatnonzero(same)
        rx, tx, st, vals = cm.log_ns[idx[ok]], cm.pub_ns[idx[ok]], st[ok], vals[ok]
        rest = np.sort(np.concatenate([np.flatnonzero(~same), idx[~ok]]))
        if len(rest):
            rows = [self.generic(cm.raw(i), int(cm.log_ns[i])) for i in rest]
            gen = assemble(self.key, rows, out)
            # rows assemble() dropped (other channels, NaN) leave no send time to match:
            # then the receive time stands in for it
            gtx = cm.pub_ns[rest] if len(gen.stamp_ns) == len(rest) else gen.receive_ns
            rx, st = np.concatenate([rx, gen.receive_ns]), np.concatenate([st, gen.stamp_ns])
            tx = np.concatenate([tx, gtx])
            vals = np.concatenate([vals, gen.values.reshape(len(gen.stamp_ns), len(self.names))])
            o = np.argsort(rx, kind='stable')
            rx, tx, st, vals = rx[o], tx[o], st[o], vals[o]
        return _finite(Columns(self.key, tuple(self.names), rx, st, vals, tx), out)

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


def iter_chunk_columns(chunks, chans: dict[int, str], conns: dict[str, Any],
                       keys: dict[str, str], out, bar=None):
    """Per chunk: {contract key: Columns of that chunk}; diagnostics go to ``out``.
    ``conns``/``keys`` map topic -> connection / contract key (only the rig topics)."""
    topics: dict[int, _Topic] = {}
    for cid, topic in chans.items():
        if topic in keys:
            topics[cid] = _Topic(keys[topic], conns[topic])
    for chunk in chunks:
        cols = {}
        for cid, cm in chunk.items():
            t = topics.get(cid)
            if t is not None and len(cm.log_ns):
                col = t.chunk(cm, out)
                if col is not None:
                    cols[t.key] = col
            if bar is not None:
                bar.update(len(cm.log_ns))
        yield cols


def concat(key: str, parts: list):
    """One topic's per-chunk Columns as one."""
    names = (_JOINT[key].channels if key in _JOINT else
             c.LOAD.channels if key == c.LOAD.name else ())
    if not parts:
        return Columns(key, tuple(names), np.zeros(0, np.int64), np.zeros(0, np.int64),
                       np.zeros((0, len(names))))
    send = (None if any(p.send_ns is None for p in parts) else
            np.concatenate([p.send_ns for p in parts]))
    return Columns(key, tuple(names), np.concatenate([p.receive_ns for p in parts]),
                   np.concatenate([p.stamp_ns for p in parts]),
                   np.concatenate([p.values.reshape(len(p.stamp_ns), len(names))
                                   for p in parts]), send)


def read_direct(per_chunk, keys, out) -> None:
    """Fill ``out.columns`` from the per-chunk columns of :func:`iter_chunk_columns` (the
    in-memory fast path); ``keys`` are the contract keys of the bag's rig topics."""
    parts: dict[str, list] = {k: [] for k in keys if k != c.DIAGNOSTICS.name}
    for cols in per_chunk:
        for k, col in cols.items():
            parts[k].append(col)
    for k, p in parts.items():
        out.columns[k] = concat(k, p)
    if c.DIAGNOSTICS.name in keys:
        out.columns[c.DIAGNOSTICS.name] = None      # as on the generic path: in out.diagnostics
