"""Direct reading of the recorder's MCAP files, chunk by chunk (numpy only, no ROS).

The recorder (rosbags' MCAP writer) writes uncompressed chunks of about 1 MiB, each
followed by one message index per channel: (log time, offset) pairs. With those, every
message of a channel in a chunk is located without walking the records one by one, and a
topic whose messages all have the same size becomes one 2-D byte array, decoded by
:mod:`.fastcdr` in a few numpy operations. Files this reader does not understand
(compressed chunks, no index, no summary) make :func:`open_chunks` return None: the
caller uses the generic rosbags path instead.
"""
from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

MAGIC = b'\x89MCAP0\r\n'
OP_CHANNEL, OP_CHUNK, OP_MESSAGE_INDEX, OP_DATA_END = 0x04, 0x06, 0x07, 0x0F
_MSG_HEADER = 1 + 8 + 2 + 4 + 8 + 8      # op, length, channel, sequence, log, publish time


@dataclass
class ChannelMessages:
    """The messages of one channel in one chunk."""

    log_ns: np.ndarray        # (n,) int64 receive times
    pub_ns: np.ndarray        # (n,) int64 send times (publish_time; = log_ns if not set)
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


def _string(buf: bytes, off: int) -> tuple[str, int]:
    (n,) = struct.unpack_from('<I', buf, off)
    return buf[off + 4:off + 4 + n].decode(), off + 4 + n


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
            topic, _ = _string(summary, off + 9 + 4)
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
