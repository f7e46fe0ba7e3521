"""Fast columnar decoding of sensor_msgs/JointState (no ROS, numpy only).

Every message of a rig topic has the same frame id and channel names, so its doubles sit
at a fixed offset: the first message is parsed once (CDR, little endian), every message of
the same length and identical prefix is then decoded in one ``np.frombuffer`` over all of
them. Messages that do not match (other names, lengths) go to the generic deserialiser,
so the result is always the same as rosbags' (tests compare every field).
"""
from __future__ import annotations

import struct

import numpy as np

from maglev_msgs_py.wire import align as _align


def layout(raw: bytes) -> tuple[int, int, int, tuple[str, ...]]:
    """(offset of position data, count, prefix length, names) of one JointState message.

    Offsets count from the start of ``raw`` (CDR alignment is relative to byte 4).
    """
    b = memoryview(raw)[4:]
    off = 8                                   # stamp sec, nanosec
    (n,) = struct.unpack_from('<I', b, off); off += 4 + n     # frame_id
    off = _align(off, 4)
    (count,) = struct.unpack_from('<I', b, off); off += 4     # name sequence
    names = []
    for _ in range(count):
        off = _align(off, 4)
        (n,) = struct.unpack_from('<I', b, off); off += 4
        names.append(bytes(b[off:off + n - 1]).decode()); off += n
    off = _align(off, 4)
    (npos,) = struct.unpack_from('<I', b, off); off += 4
    off = _align(off, 8)
    return off + 4, npos, off + 4, tuple(names)


def joint_state_decoder():
    """Row function for the fast path: keeps the raw bytes for :func:`decode_many`."""
    return lambda raw, t: (t, bytes(raw))


def decode_many(raws: list[bytes]) -> tuple[np.ndarray, np.ndarray, tuple[str, ...], np.ndarray]:
    """Stamps [ns], positions (N, n) and names of many JointState messages, plus a mask of
    the messages that matched the fast layout (the rest need the generic path)."""
    if not raws:
        return np.zeros(0, np.int64), np.zeros((0, 0)), (), np.zeros(0, bool)
    size = len(raws[0])
    same = np.fromiter((len(r) == size for r in raws), bool, count=len(raws))
    rows = np.frombuffer(b''.join(r for r, m in zip(raws, same) if m),
                         dtype=np.uint8).reshape(int(same.sum()), size)
    st, pos, names, ok = decode_rows(rows, raws[0])
    match = same.copy()
    match[same] = ok
    return st[ok], pos[ok], names, match


def decode_rows(rows: np.ndarray, ref: bytes) -> tuple[np.ndarray, np.ndarray, tuple[str, ...],
                                                        np.ndarray]:
    """Like :func:`decode_many` for messages already in an (N, len(ref)) uint8 array;
    returns all N rows and the mask of those with the layout of ``ref``."""
    pos_off, npos, prefix, names = layout(ref)
    head = np.frombuffer(ref[12:prefix], np.uint8)   # frame id .. position count: constant
    match = (rows[:, 12:prefix] == head).all(axis=1)
    sec = rows[:, 4:8].copy().view('<i4').ravel().astype(np.int64)
    nsec = rows[:, 8:12].copy().view('<u4').ravel().astype(np.int64)
    pos = rows[:, pos_off:pos_off + 8 * npos].copy().view('<f8').reshape(len(rows), npos)
    return sec * 1_000_000_000 + nsec, pos, names, match


def wrench_layout(ref: bytes) -> int:
    """Offset of the six doubles (force xyz, torque xyz) in a WrenchStamped message."""
    (n,) = struct.unpack_from('<I', ref, 12)
    return _align(8 + 4 + n, 8) + 4


def decode_wrench_rows(rows: np.ndarray, ref: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stamps [ns], (N, 6) wrench values and the mask of rows with ``ref``'s frame id."""
    off = wrench_layout(ref)
    head = np.frombuffer(ref[12:off], np.uint8)
    match = (rows[:, 12:off] == head).all(axis=1)
    sec = rows[:, 4:8].copy().view('<i4').ravel().astype(np.int64)
    nsec = rows[:, 8:12].copy().view('<u4').ravel().astype(np.int64)
    vals = rows[:, off:off + 48].copy().view('<f8').reshape(len(rows), 6)
    return sec * 1_000_000_000 + nsec, vals, match
