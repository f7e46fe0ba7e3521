"""Per-message decoders of the rig topics (generic rosbags deserialisation) and the
assembly of decoded rows into columns."""
from __future__ import annotations

from typing import Any, Callable

import numpy as np

from maglev_msgs_py import contract as c

_JOINT = {t.name: t for t in (c.MEASUREMENT, c.STATE, c.INNOVATION, c.COMMAND, c.TRUTH)}


def _ns(t) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def decoder_for(conn, key: str, mode: str = 'generic') -> Callable[[bytes, int], Any]:
    """Function ``(raw, receive_ns) -> row`` for one connection."""
    from .bagread import STORE
    des = STORE.deserialize_cdr
    msgtype = conn.msgtype
    if key in _JOINT:
        if mode == 'fast':
            from .fastcdr import joint_state_decoder
            return joint_state_decoder(len(_JOINT[key].channels))

        def joint(raw, t):
            m = des(raw, msgtype)
            return t, _ns(m.header.stamp), tuple(m.name), m.position
        return joint
    if key == c.LOAD.name:
        def load(raw, t):
            m = des(raw, msgtype)
            return t, _ns(m.header.stamp), (), (m.wrench.force.y, m.wrench.torque.z)
        return load
    if key == c.CLOCK.name:
        return lambda raw, t: (t, _ns(des(raw, msgtype).clock), (), ())
    if key == c.DIAGNOSTICS.name:
        def diag(raw, t):
            m = des(raw, msgtype)
            return t, _ns(m.header.stamp), [
                {'name': s.name, 'level': int(s.level), 'message': s.message,
                 'values': {kv.key: kv.value for kv in s.values}} for s in m.status]
        return diag
    return lambda raw, t: (t, 0, (), ())


def assemble(key: str, rows: list, out) -> Any:
    """Rows of one topic into :class:`~maglev_tools.bagread.Columns` (or diagnostics)."""
    from .bagread import Columns
    if key == c.DIAGNOSTICS.name:
        for t, st, statuses in rows:
            for s in statuses:
                out.diagnostics.append({'receive_ns': t, 'stamp_ns': st, **s})
        return None
    if key in _JOINT and rows and len(rows[0]) == 2:     # fast path: raw bytes
        return _assemble_fast(key, rows, out)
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
    return Columns(key, tuple(names), rx, st, vals)


def _assemble_fast(key: str, rows: list, out):
    """Vectorised JointState columns; a topic with any message off the fixed layout is
    decoded generically instead (always the same result as rosbags)."""
    from .bagread import Columns
    from .fastcdr import decode_many
    names = _JOINT[key].channels
    st, pos, got, match = decode_many([r[1] for r in rows])
    if got == names and match.all():
        rx = np.fromiter((r[0] for r in rows), dtype=np.int64, count=len(rows))
        return Columns(key, names, rx, st, pos)
    generic = decoder_for(_Conn('sensor_msgs/msg/JointState'), key)
    return assemble(key, [generic(raw, t) for t, raw in rows], out)


class _Conn:
    def __init__(self, msgtype: str) -> None:
        self.msgtype = msgtype
