"""Bag writer core (no rclpy): raw CDR messages into a rosbag2 bag in MCAP storage.

Wraps :class:`rosbags.rosbag2.Writer`. The run context is stored twice: in the bag's
``custom_data`` (metadata.yaml and the MCAP's rosbag2 record, written at close) and at
open in ``run_context.yaml`` beside the MCAP file, so a bag whose recorder was killed
still explains itself after ``maglev bag reindex``. Every ``flush_interval`` seconds the
pending MCAP chunk is closed and flushed to disk: that bounds what a crash can lose.

Each message has two times, as in the MCAP files rosbag2 writes: ``log_time`` (when the
recorder took it) and ``publish_time`` (when its publisher sent it, the DDS
source timestamp). rosbags' writer sets both to one value; :meth:`BagWriter.write` puts
the send time into the record it just wrote (docs/analysis.md, "Loop stalls").
"""
from __future__ import annotations

import json
import struct
import time
from pathlib import Path

import yaml
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer

from maglev_msgs_py.contract import QosSpec
from maglev_tools.bag.columns import STORE  # built at import: before a recorder joins

CONTEXT_FILE = 'run_context.yaml'
FOREIGN_SUFFIX = '/foreign'   # TOPIC/foreign: messages of publishers that do not own TOPIC
CHUNK_LIMIT = 2 ** 20      # rosbags closes a chunk past this many bytes (pinned version)
_PUBLISH_TIME_AT = 1 + 8 + 2 + 4 + 8   # message record: op, length, channel, sequence, log


def rosbags_qos(spec: QosSpec) -> Qos:
    inf = QosTime(0x7FFFFFFF, 0xFFFFFFFF)   # rosbag2's "infinite"/default duration
    return Qos(history=QosHistory.KEEP_LAST, depth=spec.depth,
               reliability=QosReliability.RELIABLE if spec.reliable else QosReliability.BEST_EFFORT,
               durability=(QosDurability.TRANSIENT_LOCAL if spec.transient_local
                           else QosDurability.VOLATILE),
               deadline=inf, lifespan=inf, liveliness=QosLiveliness.AUTOMATIC,
               liveliness_lease_duration=inf, avoid_ros_namespace_conventions=False)


def header_stamp_ns(data: bytes) -> int:
    """Header stamp of a CDR message whose first field is a std_msgs/Header."""
    sec, nsec = struct.unpack_from('<iI', data, 4)
    return sec * 1_000_000_000 + nsec


def write_message(writer: Writer, conn, log_ns: int, data: bytes,
                  publish_ns: int | None = None) -> None:
    """One message through rosbags' ``writer`` with its MCAP ``publish_time`` (the send
    time [ns]; None: the log time, as rosbags writes it). rosbags writes both times as
    ``log_ns``; the send time is put into the record just written, in the open chunk of
    the pinned rosbags MCAP writer (closed first if this record would overflow it)."""
    storage = writer.storage
    if publish_ns is None or publish_ns == log_ns:
        writer.write(conn, log_ns, data)
        return
    if storage.chunk.bio.tell() + _PUBLISH_TIME_AT + 8 + len(data) > CHUNK_LIMIT:
        storage.close_chunk()
    at = storage.chunk.bio.tell()
    writer.write(conn, log_ns, data)
    chunk = storage.chunk.bio
    if chunk.tell() > at:             # still in the open chunk (not a >1 MiB message)
        end = chunk.tell()
        chunk.seek(at + _PUBLISH_TIME_AT)
        chunk.write(struct.pack('<Q', publish_ns))
        chunk.seek(end)


class SequenceGaps:
    """Messages a reader never got, from the publisher's sequence numbers (DDS numbers
    each writer's samples 1, 2, ...): per topic, the numbers skipped between two received
    messages (``lost``) and before the first one (``before_first``: the reader matched late,
    or lost the start). A topic with more than one writer (numbers that go back) cannot be
    judged this way: its count becomes None."""

    def __init__(self) -> None:
        self.last: dict[str, int] = {}
        self.lost: dict[str, int | None] = {}
        self.before_first: dict[str, int] = {}

    def add(self, topic: str, seq: int) -> None:
        last = self.last.get(topic)
        if last is None:
            self.before_first[topic] = max(0, seq - 1)
            self.lost.setdefault(topic, 0)
        elif seq <= last:
            self.lost[topic] = None              # another writer on the topic
        elif self.lost.get(topic) is not None:
            self.lost[topic] += seq - last - 1
        self.last[topic] = max(seq, last or 0)


class BagWriter:
    """Context-managed writer for the rig's topics."""

    def __init__(self, path: str | Path, topics: list[tuple[str, str, QosSpec]],
                 context: dict[str, str], flush_interval: float = 0.5) -> None:
        self.path = Path(path)
        self.topics = topics
        self.context = context
        self.flush_interval = flush_interval
        self.counts: dict[str, int] = {t: 0 for t, _, _ in topics}
        self.sequence = SequenceGaps()      # what the recorder never got (sequence numbers)
        self.foreign: dict[str, dict[str, int]] = {}   # topic -> foreign node -> messages
        self._writer: Writer | None = None
        self._conns = {}
        self._last_flush = time.monotonic()

    def open(self) -> BagWriter:
        """Create the bag folder; FileExistsError (an OSError naming the fix) if it exists."""
        if self.path.exists():
            raise FileExistsError(f'bag folder {self.path} exists already (a bag of an earlier '
                                  f'run, e.g. from a reused params file?); give the recorder '
                                  f'another output')
        w = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        for k, v in self.context.items():
            w.set_custom_data(k, v)
        w.open()
        for topic, msgtype, qos in self.topics:
            self._conns[topic] = w.add_connection(topic, msgtype, typestore=STORE,
                                                  offered_qos_profiles=[rosbags_qos(qos)])
        (self.path / CONTEXT_FILE).write_text(yaml.safe_dump(self.context, sort_keys=False))
        self._writer = w
        self.flush()
        return self

    def __enter__(self) -> BagWriter:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def write(self, topic: str, receive_ns: int, data: bytes,
              send_ns: int | None = None, seq: int | None = None) -> None:
        """One raw message: received at ``receive_ns``, sent at ``send_ns`` [ns, system
        clock] (None: the receive time), ``seq``: its publisher's sequence number (None:
        unknown)."""
        write_message(self._writer, self._conns[topic], receive_ns, data, send_ns)
        if seq:
            self.sequence.add(topic, seq)
        self.counts[topic] += 1
        if time.monotonic() - self._last_flush > self.flush_interval:
            self.flush()

    def write_foreign(self, topic: str, node: str, receive_ns: int, data: bytes,
                      send_ns: int | None = None) -> None:
        """A message of ``topic`` from ``node``, which does not own it (endpoint pinning):
        kept apart, on ``TOPIC/foreign`` (not a contract topic: the analysis leaves it out),
        and counted by node."""
        key = f'{topic}{FOREIGN_SUFFIX}'
        if key not in self._conns:
            base = self._conns[topic]
            self._conns[key] = self._writer.add_connection(
                key, base.msgtype, typestore=STORE)
        write_message(self._writer, self._conns[key], receive_ns, data, send_ns)
        by_node = self.foreign.setdefault(topic, {})
        by_node[node] = by_node.get(node, 0) + 1
        self.counts[key] = self.counts.get(key, 0) + 1
        if time.monotonic() - self._last_flush > self.flush_interval:
            self.flush()

    def rename_foreign(self, topic: str, old: str, new: str, n: int) -> None:
        """Move ``n`` foreign messages of ``topic`` counted under node ``old`` to ``new``
        (a publisher that discovery named only after its messages came)."""
        by_node = self.foreign.get(topic, {})
        n = min(n, by_node.get(old, 0))
        if n <= 0:
            return
        by_node[old] -= n
        if not by_node[old]:
            del by_node[old]
        by_node[new] = by_node.get(new, 0) + n

    def flush(self) -> None:
        """Put everything received so far on disk (closes the pending MCAP chunk)."""
        storage = self._writer.storage   # rosbags' McapWriter (pinned version, tested)
        if storage.chunk.bio.tell():
            storage.close_chunk()
        storage.bio.flush()
        self._last_flush = time.monotonic()

    def close(self) -> None:
        if self._writer is None:
            return
        self._writer.set_custom_data('recorder_counts', json.dumps(self.counts))
        self._writer.set_custom_data('recorder_lost', json.dumps(
            {'lost': self.sequence.lost, 'before_first': self.sequence.before_first,
             'foreign': self.foreign}))
        self._writer.close()
        self._writer = None
