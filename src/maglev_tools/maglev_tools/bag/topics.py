"""One rig topic's messages into columns: the one decoder of every bag source
(:mod:`.sources`). No ROS here.

A batch of one topic's messages (:class:`~.mcapfile.ChannelMessages`: receive times, send
times where known, the raw bytes) is decoded at once with the topic's wire template, the
same one the nodes publish with (:func:`maglev_msgs_py.wire.for_topic`): one numpy
operation for all messages of the template's size and layout. The rest (another
publisher's layout, the topics without a fixed layout: diagnostics, parameter events, the
command horizon) go through rosbags' deserialiser one by one. ``vectorised=False`` sends
every message that way: the reference the tests compare the fast path with, field by field.
What is skipped (bytes that do not decode, other channels, NaN/Inf, an off-contract load)
is counted per reason and reported once per topic (:meth:`TopicDecoder.warnings`).
"""
from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from typing import Any

import numpy as np

from maglev_msgs_py import contract as c
from maglev_msgs_py import wire
from maglev_tools.bag.columns import STORE, Columns
from maglev_tools.bag.mcapfile import ChannelMessages

JOINT_TOPICS = {t.name: t for t in c.ALL_TOPICS if t.msgtype == 'sensor_msgs/msg/JointState'}

UNDECODABLE, OTHER_CHANNELS, NOT_FINITE = ('that do not decode', 'with other channels',
                                           'with NaN/Inf')


def channels(key: str) -> tuple[str, ...]:
    """The value columns of contract topic ``key`` (none for the stamp-only topics)."""
    return JOINT_TOPICS[key].channels if key in JOINT_TOPICS else \
        c.LOAD.channels if key == c.LOAD.name else ()


def _ns(t) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def deserializer(key: str, msgtype: str) -> Callable[[bytes], tuple[int, Any]]:
    """``raw -> (stamp [ns], values)`` through rosbags for one topic; values: the
    channels' floats, None for other channels, the statuses for diagnostics."""
    des = STORE.deserialize_cdr
    if key in JOINT_TOPICS:
        names = JOINT_TOPICS[key].channels

        def joint(raw):
            m = des(raw, msgtype)
            ok = len(m.position) == len(names) and (not m.name or tuple(m.name) == names)
            return _ns(m.header.stamp), (np.asarray(m.position, float) if ok else None)
        return joint
    if key == c.LOAD.name:
        def load(raw):
            m = des(raw, msgtype)
            f, q = m.wrench.force, m.wrench.torque
            if f.x or f.z or q.x or q.y:      # off the contract (the plant rejected it)
                return _ns(m.header.stamp), np.array([np.nan, np.nan])
            return _ns(m.header.stamp), np.array([f.y, q.z])
        return load
    if key == c.CLOCK.name:
        return lambda raw: (_ns(des(raw, msgtype).clock), np.zeros(0))
    if key == c.COMMAND_HORIZON.name:     # the stamp only (header first: bytes 4-12)
        from maglev_tools.bag.write import header_stamp_ns
        return lambda raw: (header_stamp_ns(raw), np.zeros(0))
    if key == c.DIAGNOSTICS.name:
        def diag(raw):
            m = des(raw, msgtype)
            return _ns(m.header.stamp), [
                {'name': s.name, 'level': int(s.level), 'message': s.message,
                 'values': {kv.key: kv.value for kv in s.values}} for s in m.status]
        return diag
    return lambda raw: (0, np.zeros(0))


class TopicDecoder:
    """Decodes one rig topic (contract ``key``, bag type ``msgtype``) batch by batch."""

    def __init__(self, key: str, msgtype: str, vectorised: bool = True) -> None:
        self.key = key
        self.names = channels(key)
        self.template = wire.for_topic(key) if vectorised else None
        self.deserialize = deserializer(key, msgtype)
        self.skipped: Counter[str] = Counter()

    def batch(self, cm: ChannelMessages, diagnostics: list[dict]) -> Columns | None:
        """This batch's messages as Columns in receive order (None for diagnostics: they
        are appended to ``diagnostics``), the skipped ones counted."""
        n = len(cm.log_ns)
        if self.key == c.DIAGNOSTICS.name:
            for i in range(n):
                got = self._one(cm.raw(i))
                if got is not None:
                    for s in got[1]:
                        diagnostics.append({'receive_ns': int(cm.log_ns[i]),
                                            'stamp_ns': got[0], **s})
            return None
        if n and self.template is not None:
            self._adopt_frame(cm.raw(0))
        if self.template is None:
            return self._rest(cm, np.zeros(n, bool), np.zeros(n, np.int64),
                              np.zeros((n, len(self.names))))
        same, rows = cm.fixed(self.template.size)
        s_, v_, ok = self.template.decode_rows(rows)
        v_ = self._contract_values(v_)
        if len(s_) == n and ok.all():        # every message on the template: no scatter
            return self._select(cm, np.isfinite(v_).all(axis=1), s_, v_)
        fast = np.zeros(n, bool)
        st = np.zeros(n, np.int64)
        vals = np.zeros((n, len(self.names)))
        idx = np.flatnonzero(same)[ok]
        fast[idx], st[idx], vals[idx] = True, s_[ok], v_[ok]
        return self._rest(cm, fast, st, vals)

    def _rest(self, cm: ChannelMessages, fast: np.ndarray, st: np.ndarray,
              vals: np.ndarray) -> Columns:
        """The messages not ``fast`` (decoded already) through rosbags, one by one."""
        good = fast.copy()
        for i in np.flatnonzero(~fast):
            got = self._one(cm.raw(int(i)))
            if got is None:
                continue
            if got[1] is None:
                self.skipped[OTHER_CHANNELS] += 1
                continue
            st[i], vals[i], good[i] = got[0], got[1], True
        return self._select(cm, good & np.isfinite(vals).all(axis=1), st, vals, good)

    def _select(self, cm: ChannelMessages, keep: np.ndarray, st: np.ndarray,
                vals: np.ndarray, good: np.ndarray | None = None) -> Columns:
        """The rows to ``keep`` as Columns; the decoded ones (``good``; None: all) not
        kept had NaN/Inf (counted)."""
        decoded = np.ones(len(keep), bool) if good is None else good
        self.skipped[NOT_FINITE] += int((decoded & ~keep).sum())
        if keep.all():
            return Columns(self.key, self.names, cm.log_ns, st, vals, cm.pub_ns)
        send = None if cm.pub_ns is None else cm.pub_ns[keep]
        return Columns(self.key, self.names, cm.log_ns[keep], st[keep], vals[keep], send)

    def _adopt_frame(self, first: bytes) -> None:
        """A batch whose first message carries another frame id than the contract's (a bag
        of another recorder, an older rig): the same template with that frame id (the
        values are the same either way; only the speed differs)."""
        if self.template.decode(first) is not None:     # (every valid clock message)
            return
        frame = wire.frame_id(first)
        other = None if frame is None else wire.for_topic(self.key, frame)
        if other is not None and other.decode(first) is not None:
            self.template = other

    def _contract_values(self, v: np.ndarray) -> np.ndarray:
        """The template's doubles as the topic's channels (the load: force y and torque z
        of the wrench, NaN where the others are not zero: off the contract)."""
        if self.key != c.LOAD.name:
            return v
        out = v[:, [1, 5]].copy()
        out[np.any(v[:, [0, 2, 3, 4]] != 0, axis=1)] = np.nan
        return out

    def _one(self, raw: bytes):
        try:
            return self.deserialize(raw)
        except Exception:      # rosbags raises several types for bytes it cannot read
            self.skipped[UNDECODABLE] += 1
            return None

    def warnings(self) -> list[str]:
        """One line per reason messages were skipped (none if none were)."""
        return [f'{self.key}: {n} messages {why} skipped' for why, n in self.skipped.items()
                if n]


def empty(key: str) -> Columns:
    """Columns of ``key`` with no rows."""
    names = channels(key)
    return Columns(key, names, np.zeros(0, np.int64), np.zeros(0, np.int64),
                   np.zeros((0, len(names))))


def concat(key: str, parts: list[Columns]) -> Columns:
    """One topic's per-batch Columns as one."""
    if not parts:
        return empty(key)
    names = channels(key)
    send = (None if any(p.send_ns is None for p in parts) else
            np.concatenate([p.send_ns for p in parts]))
    return Columns(key, names, np.concatenate([p.receive_ns for p in parts]),
                   np.concatenate([p.stamp_ns for p in parts]),
                   np.concatenate([p.values.reshape(len(p.stamp_ns), len(names))
                                   for p in parts]), send)
