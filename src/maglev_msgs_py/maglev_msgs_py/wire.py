"""The wire form of the rig's messages: the CDR bytes of one message, built and read
directly (numpy and struct only, no ROS import).

Every message of a rig topic has the same frame id and channel names, so its serialized
bytes are a fixed template in which only the stamp and the doubles change. Packing them
takes ~1 us. Building a rclpy message object and letting rclpy convert it takes 25-40 us
more per message on the project machine, on every hop of the 1 kHz loop
(docs/benchmarks.md).

The bytes are the standard serialization (CDR, little endian, as rmw_fastrtps writes it)
of the declared types ``sensor_msgs/msg/JointState``, ``geometry_msgs/msg/WrenchStamped``
and ``rosgraph_msgs/msg/Clock``, so any ROS node reads them; tests compare them with
rclpy's own serialization. ``decode`` returns None for bytes off the template (another
publisher's names, padding or encoding). The caller then uses the generic deserializer
(:mod:`maglev_msgs_py.convert`), so the result is the same either way.

The same templates read many messages at once (``decode_rows``: one numpy operation over
an (N, size) byte array), which is how a bag's rig topics are decoded
(:mod:`maglev_tools.bag.topics`): one template per topic (:func:`for_topic`) on both sides.
"""
from __future__ import annotations

import struct
from functools import cache

import numpy as np

from . import contract as c

CDR_LE = b'\x00\x01\x00\x00'     # encapsulation header: plain CDR, little endian
_STAMP = struct.Struct('<iI')    # builtin_interfaces/Time: sec, nanosec
_ZERO8 = bytes(8)
_NS = 1_000_000_000


def align(off: int, n: int) -> int:
    """``off`` rounded up to a multiple of ``n`` (CDR alignment counts from byte 4)."""
    return (off + n - 1) // n * n


class _Builder:
    """Append CDR fields to a message, with the alignment of each."""

    def __init__(self) -> None:
        self.buf = bytearray(CDR_LE)

    def pad(self, n: int) -> None:
        self.buf += bytes(align(len(self.buf) - 4, n) - (len(self.buf) - 4))

    def u32(self, v: int) -> None:
        self.pad(4)
        self.buf += struct.pack('<I', v)

    def string(self, s: str) -> None:
        data = s.encode() + b'\0'
        self.u32(len(data))
        self.buf += data

    def header(self, frame_id: str) -> None:
        self.buf += bytes(_STAMP.size)
        self.string(frame_id)

    def doubles(self, n: int) -> int:
        """Room for ``n`` doubles; returns their offset."""
        self.pad(8)
        off = len(self.buf)
        self.buf += bytes(8 * n)
        return off


def _stamp(stamp_ns: int) -> tuple[int, int]:
    sec, nsec = divmod(int(stamp_ns), _NS)
    return sec, nsec


class _Template:
    """A message whose bytes differ only in the stamp (bytes 4-12) and ``n`` doubles at
    ``offset``; ``head`` is every byte between them that must match, ``tail`` the bytes
    right after the doubles."""

    def __init__(self, b: _Builder, offset: int, n: int, tail: bytes) -> None:
        self.offset, self.n = offset, n
        self.end = offset + 8 * n
        b.buf += tail
        self.template = bytes(b.buf)
        self.head = self.template[12:offset]
        self.tail = tail

    def encode(self, stamp_ns: int, values) -> bytes:
        """The message with ``stamp_ns`` [ns] and the ``n`` doubles ``values``."""
        buf = bytearray(self.template)
        _STAMP.pack_into(buf, 4, *_stamp(stamp_ns))
        v = np.asarray(values, dtype='<f8')
        if v.shape != (self.n,):
            raise ValueError(f'expected {self.n} values, got shape {v.shape}')
        buf[self.offset:self.end] = v.tobytes()
        return bytes(buf)

    def decode(self, raw: bytes) -> tuple[int, np.ndarray] | None:
        """(stamp [ns], the doubles) if ``raw`` has this template's layout, else None."""
        if (len(raw) < self.end + len(self.tail) or raw[:2] != CDR_LE[:2]
                or raw[12:self.offset] != self.head
                or raw[self.end:self.end + len(self.tail)] != self.tail):
            return None
        sec, nsec = _STAMP.unpack_from(raw, 4)
        return sec * _NS + nsec, np.frombuffer(raw, '<f8', self.n, self.offset).copy()

    @property
    def size(self) -> int:
        """Bytes of every message with this layout."""
        return len(self.template)

    def decode_rows(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Many messages of :attr:`size` bytes at once, as an (N, size) uint8 array:
        (stamps [ns] (N,), values (N, n), mask of the rows with this layout). Rows off the
        layout get values too, meaningless: use the mask."""
        head = np.frombuffer(self.template, np.uint8)
        match = ((rows[:, :2] == head[:2]).all(axis=1)
                 & (rows[:, 12:self.offset] == head[12:self.offset]).all(axis=1)
                 & (rows[:, self.end:] == head[self.end:]).all(axis=1))
        return _stamps(rows), rows[:, self.offset:self.end].copy().view('<f8'), match


def _stamps(rows: np.ndarray) -> np.ndarray:
    """The header stamps [ns] of messages as an (N, size) uint8 array (bytes 4-12)."""
    sec = rows[:, 4:8].copy().view('<i4').ravel().astype(np.int64)
    nsec = rows[:, 8:12].copy().view('<u4').ravel().astype(np.int64)
    return sec * _NS + nsec


def joint_state(names: tuple[str, ...], frame_id: str) -> _Template:
    """sensor_msgs/JointState with these names and frame id; position only (velocity and
    effort empty)."""
    b = _Builder()
    b.header(frame_id)
    b.u32(len(names))
    for name in names:
        b.string(name)
    b.u32(len(names))
    off = b.doubles(len(names))
    return _Template(b, off, len(names), struct.pack('<II', 0, 0))


def wrench_stamped(frame_id: str) -> _Template:
    """geometry_msgs/WrenchStamped: the six doubles force x, y, z, torque x, y, z."""
    b = _Builder()
    b.header(frame_id)
    off = b.doubles(6)
    return _Template(b, off, 6, b'')


class ClockWire:
    """rosgraph_msgs/Clock: the stamp only."""

    size = 4 + _STAMP.size

    def encode(self, stamp_ns: int) -> bytes:
        return CDR_LE + _STAMP.pack(*_stamp(stamp_ns))

    def decode(self, raw: bytes) -> int | None:
        if len(raw) < self.size or raw[:2] != CDR_LE[:2]:
            return None
        sec, nsec = _STAMP.unpack_from(raw, 4)
        return sec * _NS + nsec

    def decode_rows(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """As :meth:`_Template.decode_rows` (no values: shape (N, 0))."""
        match = (rows[:, :2] == np.frombuffer(CDR_LE[:2], np.uint8)).all(axis=1)
        return _stamps(rows), np.zeros((len(rows), 0)), match


class TrajectoryWire:
    """trajectory_msgs/JointTrajectory with these joint names, frame id and point times
    (``time_from_start`` [ns]); each point has ``len(names)`` positions and empty
    velocities, accelerations and efforts. Only the stamp and the positions change.

    Every point has the same size, so the positions of all points are one strided numpy
    view over the bytes: written in one assignment, read in one copy, and the rest of the
    message (positions zeroed, stamp zeroed) compared with the template: a few us for 38
    points, where numpy's fancy indexing took 40-80 us on the project machine.
    ``times_increase`` says whether the point times rise from a positive first one, as the
    contract asks (checked once, here, not per message).
    """

    def __init__(self, names: tuple[str, ...], frame_id: str, times_ns) -> None:
        b = _Builder()
        b.header(frame_id)
        b.u32(len(names))
        for name in names:
            b.string(name)
        times = [int(t) for t in times_ns]
        b.u32(len(times))
        self.offsets: list[int] = []
        for t in times:
            b.u32(len(names))
            self.offsets.append(b.doubles(len(names)))
            b.u32(0), b.u32(0), b.u32(0)
            sec, nsec = _stamp(t)
            b.buf += struct.pack('<iI', sec, nsec)
        self.template = bytes(b.buf)
        self.times_ns = tuple(times)
        self.times_array = np.array(times, dtype=np.int64)
        self.times_array.flags.writeable = False
        self.times_increase = bool(times) and times[0] > 0 and all(
            a < b for a, b in zip(times, times[1:]))
        self.n, self.m = len(times), len(names)
        # every point has the same size (8 m + 24 bytes, CDR-aligned), so the positions of
        # all points are one strided (n, m) array over the message's bytes
        self._first = self.offsets[0] if self.offsets else len(self.template)
        self._stride = 8 * self.m + 24
        if any(b - a != self._stride for a, b in zip(self.offsets, self.offsets[1:])):
            raise AssertionError('JointTrajectory points of unequal size')  # pragma: no cover

    def _view(self, buf) -> np.ndarray:
        return np.ndarray((self.n, self.m), '<f8', buffer=buf, offset=self._first,
                          strides=(self._stride, 8))

    def encode(self, stamp_ns: int, values) -> bytes:
        """The message with ``stamp_ns`` [ns] and positions ``values`` (n, m)."""
        v = np.asarray(values, dtype=float)
        if v.shape != (self.n, self.m):
            raise ValueError(f'expected ({self.n}, {self.m}) values, got shape {v.shape}')
        buf = bytearray(self.template)
        _STAMP.pack_into(buf, 4, *_stamp(stamp_ns))
        if self.n:
            self._view(buf)[...] = v
        return bytes(buf)

    def decode(self, raw: bytes) -> tuple[int, np.ndarray] | None:
        """(stamp [ns], positions (n, m)) if ``raw`` has this layout, else None."""
        if len(raw) != len(self.template) or raw[:4] != self.template[:4]:
            return None
        buf = bytearray(raw)
        pos = np.zeros((0, self.m))
        if self.n:
            view = self._view(buf)
            pos = view.copy()
            view[...] = 0.0          # what is left must be the template, but for the stamp
        buf[4:12] = _ZERO8
        if buf != self.template:
            return None
        sec, nsec = _STAMP.unpack_from(raw, 4)
        return sec * _NS + nsec, pos


def frame_id(raw: bytes) -> str | None:
    """The header frame id of a message that starts with a std_msgs/Header (None if the
    bytes cannot hold one)."""
    if len(raw) < 16 or raw[:2] != CDR_LE[:2]:
        return None
    (n,) = struct.unpack_from('<I', raw, 12)
    if n == 0 or 16 + n > len(raw):
        return None
    return raw[16:16 + n - 1].decode(errors='replace')


@cache
def for_topic(name: str, frame: str | None = None) -> _Template | ClockWire | None:
    """The template of the rig topic called ``name`` in the contract (JointState topics,
    the load, the clock), with the contract's frame id or ``frame`` (a bag of another
    recorder); None for a topic without a fixed layout (diagnostics, the command
    horizon, whose point times vary)."""
    topic = next((t for t in c.ALL_TOPICS if t.name == name), None)
    if topic is None:
        return None
    if topic.msgtype == 'sensor_msgs/msg/JointState':
        return joint_state(topic.channels, c.FRAME_ID if frame is None else frame)
    if topic.name == c.LOAD.name:
        return wrench_stamped(c.LOAD_FRAME_ID if frame is None else frame)
    if topic.name == c.CLOCK.name:
        return ClockWire()
    return None
