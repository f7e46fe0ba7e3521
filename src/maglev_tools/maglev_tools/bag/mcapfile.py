"""The project's one MCAP reader, for the recorder's files (numpy and struct, no ROS).

The recorder (rosbags' MCAP writer) writes uncompressed chunks of about 1 MiB, each
followed by one message index per channel: (log time, offset) pairs. Two ways in:

- :func:`open_chunks`, for reading a finished bag: with the indexes, every message of a
  channel in a chunk is located without walking the records one by one, and a topic whose
  messages all have the same size becomes one 2-D byte array (decoded by the wire
  templates, :mod:`.topics`). A file it does not understand (compressed chunks, no index,
  no summary) gives None: the caller reads it through rosbags (:mod:`.sources`).
- :func:`records`, for a file whose recorder died (:mod:`.reindex`): every schema,
  channel and message in file order, up to the first record that is not complete.
"""
from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

MAGIC = b'\x89MCAP0\r\n'
OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_MESSAGE_INDEX, OP_DATA_END = \
    0x03, 0x04, 0x05, 0x06, 0x07, 0x0F
_MSG_HEADER = 1 + 8 + 2 + 4 + 8 + 8      # op, length, channel, sequence, log, publish time


@dataclass
class ChannelMessages:
    """The messages of one channel in one chunk."""

    log_ns: np.ndarray        # (n,) int64 receive times
    pub_ns: np.ndarray | None  # (n,) int64 send times (publish_time); None: not known
    start: np.ndarray         # (n,) int64 offset of each message's data in ``records``
    size: np.ndarray          # (n,) int64 data length [bytes]
    records: np.ndarray       # the chunk's records, uint8

    def fixed(self, size: int) -> tuple[np.ndarray, np.ndarray]:
        """(mask of messages of ``size`` bytes, their data as an (m, size) uint8 array)."""
        m = self.size == size
        idx = self.start[m][:, None] + np.arange(size)
        return m, self.records[idx]

    def raw(self, i: int) -> bytes:
        a = int(self.start[i])
        return self.records[a:a + int(self.size[i])].tobytes()

    @classmethod
    def of(cls, log_ns: list[int], raws: list[bytes]) -> ChannelMessages:
        """Messages read some other way (rosbags) in the same form; ``pub_ns`` is None
        (that reader does not give the send times)."""
        size = np.fromiter((len(r) for r in raws), np.int64, count=len(raws))
        start = np.concatenate([[0], np.cumsum(size)[:-1]]).astype(np.int64)
        return cls(np.asarray(log_ns, np.int64), None, start, size,
                   np.frombuffer(b''.join(raws), np.uint8))


def channels(path: Path) -> dict[int, str] | None:
    """Channel id -> topic from the summary section; None if the file has none."""
    with open(path, 'rb') as fh:
        if fh.read(8) != MAGIC:
            return None
        fh.seek(-37, 2)
        footer = fh.read(37)
        if footer[-8:] != MAGIC or footer[0] != 0x02:
            return None
        (summary_start,) = struct.unpack_from('<Q', footer, 9)
        if not summary_start:
            return None
        fh.seek(summary_start)
        summary = fh.read()
    out: dict[int, str] = {}
    off = 0
    while off + 9 <= len(summary):
        op, n = summary[off], struct.unpack_from('<Q', summary, off + 1)[0]
        if op == OP_CHANNEL:
            (cid,) = struct.unpack_from('<H', summary, off + 9)
            topic = _Cursor(summary, off + 9 + 4).string()
            out[cid] = topic
        off += 9 + n
    return out


def open_chunks(path: str | Path) -> tuple[dict[int, str], Iterator] | None:
    """(channel id -> topic, iterator over chunks) or None if the file is not in the
    recorder's layout. Each chunk is ``{channel id: ChannelMessages}``."""
    path = Path(path)
    chans = channels(path)
    if chans is None:
        return None
    with open(path, 'rb') as fh:      # check the first chunk: uncompressed, indexed
        first = next(_chunks(fh), None)
    if first is False:
        return None
    return chans, _iterate(path)


def _iterate(path: Path) -> Iterator[dict[int, ChannelMessages]]:
    with open(path, 'rb') as fh:
        for chunk in _chunks(fh):
            if chunk is False:
                raise ValueError(f'{path}: a chunk is compressed or unindexed')
            yield chunk


def _chunks(fh) -> Iterator:
    """Chunks with their message indexes; False for one this reader cannot take."""
    fh.seek(8)
    pending: tuple[np.ndarray, dict[int, ChannelMessages]] | None = None
    while True:
        head = fh.read(9)
        if len(head) < 9:
            break
        op, n = head[0], struct.unpack_from('<Q', head, 1)[0]
        if op == OP_CHUNK:
            if pending is not None:
                yield pending[1]
            body = fh.read(n)
            (clen,) = struct.unpack_from('<I', body, 28)
            if clen:                          # compressed: not for this reader
                yield False
                return
            (rlen,) = struct.unpack_from('<Q', body, 32)
            pending = (np.frombuffer(body, np.uint8, rlen, 40), {})
        elif op == OP_MESSAGE_INDEX and pending is not None:
            body = fh.read(n)
            cid, blen = struct.unpack_from('<HI', body, 0)
            pairs = np.frombuffer(body, '<u8', blen // 8, 6).reshape(-1, 2).astype(np.int64)
            recs = pending[0]
            offs = pairs[:, 1]
            lens = recs[(offs + 1)[:, None] + np.arange(8)].copy().view('<u8').ravel()
            pub = recs[(offs + _MSG_HEADER - 8)[:, None] + np.arange(8)].copy().view('<u8')
            pending[1][cid] = ChannelMessages(pairs[:, 0], pub.ravel().astype(np.int64),
                                              offs + _MSG_HEADER,
                                              lens.astype(np.int64) - (_MSG_HEADER - 9), recs)
        elif op == OP_DATA_END:
            break
        else:
            fh.seek(n, 1)
    if pending is not None:
        yield pending[1]


class TornRecord(ValueError):
    """A record cut short (the end of a file whose writer died), or one this reader
    cannot take (a compressed chunk: the recorder never writes one)."""


@dataclass(frozen=True)
class Schema:
    id: int
    name: str           # the message type, e.g. sensor_msgs/msg/JointState
    encoding: str
    data: bytes


@dataclass(frozen=True)
class Channel:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str] = field(default_factory=dict)   # e.g. offered_qos_profiles


@dataclass(frozen=True)
class Message:
    channel_id: int
    sequence: int
    log_time: int       # ns, receive time
    publish_time: int   # ns, send time
    data: bytes


class _Cursor:
    """Reads little-endian MCAP fields from ``buf``; TornRecord past its end."""

    def __init__(self, buf: bytes, off: int = 0) -> None:
        self.buf, self.off = buf, off

    def take(self, fmt: str):
        try:
            got = struct.unpack_from(fmt, self.buf, self.off)
        except struct.error:
            raise TornRecord(f'a record ends inside a field at byte {self.off}') from None
        self.off += struct.calcsize(fmt)
        return got[0] if len(got) == 1 else got

    def bytes_(self, n: int) -> bytes:
        if self.off + n > len(self.buf):
            raise TornRecord(f'a record ends inside a field at byte {self.off}')
        out = bytes(self.buf[self.off:self.off + n])
        self.off += n
        return out

    def string(self) -> str:
        return self.bytes_(self.take('<I')).decode()


def _record(op: int, body: bytes):
    """The Schema, Channel or Message in one record body (None for other records)."""
    cur = _Cursor(body)
    if op == OP_SCHEMA:
        sid, name, enc = cur.take('<H'), cur.string(), cur.string()
        return Schema(sid, name, enc, cur.bytes_(cur.take('<I')))
    if op == OP_CHANNEL:
        cid, sid, topic, enc = cur.take('<H'), cur.take('<H'), cur.string(), cur.string()
        end = cur.take('<I') + cur.off
        meta = {}
        while cur.off < end:
            k = cur.string()
            meta[k] = cur.string()
        return Channel(cid, sid, topic, enc, meta)
    if op == OP_MESSAGE:
        cid, seq, log, pub = cur.take('<HIQQ')
        return Message(cid, seq, log, pub, bytes(body[cur.off:]))
    return None


def records(fh) -> Iterator[Schema | Channel | Message]:
    """Every schema, channel and message of the MCAP file ``fh`` (binary, at its start),
    the ones inside chunks included, in file order. Raises :class:`TornRecord` at the
    first record that is not complete (all before it were yielded); ``fh.tell()`` then
    says how far the file was readable."""
    if fh.read(8) != MAGIC:
        raise TornRecord('not an MCAP file (no magic at its start)')
    while True:
        head = fh.read(9)
        if not head:
            return
        if len(head) < 9:
            raise TornRecord(f'a record header ends at byte {fh.tell()}')
        op, n = head[0], struct.unpack_from('<Q', head, 1)[0]
        body = fh.read(n)
        if len(body) < n:
            raise TornRecord(f'record 0x{op:02x} of {n} bytes ends after {len(body)}')
        if op == OP_DATA_END:
            return
        if op == OP_CHUNK:
            yield from _chunk_records(body)
            continue
        rec = _record(op, body)
        if rec is not None:
            yield rec


def _chunk_records(body: bytes) -> Iterator[Schema | Channel | Message]:
    cur = _Cursor(body, 8 + 8 + 8 + 4)        # start, end, uncompressed size, crc
    compression = cur.string()
    if compression:
        raise TornRecord(f'a chunk compressed with {compression!r}: this reader takes only '
                         'uncompressed chunks (as the recorder writes them)')
    n = cur.take('<Q')
    data = cur.bytes_(n)
    off = 0
    while off < len(data):
        if off + 9 > len(data):
            raise TornRecord('a chunk ends inside a record header')
        op, size = data[off], struct.unpack_from('<Q', data, off + 1)[0]
        if off + 9 + size > len(data):
            raise TornRecord('a record in a chunk runs past its end')
        rec = _record(op, data[off + 9:off + 9 + size])
        if rec is not None:
            yield rec
        off += 9 + size
