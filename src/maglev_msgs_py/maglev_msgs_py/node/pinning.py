"""Endpoint pinning: a node takes a topic only from the publishers that own it.

Without DDS security any process on the domain can publish on the rig's topics. Each
message's publisher GID (from rcl's message info) is checked against the publisher
endpoints of the owning node (``contract.OWNERS``, in the subscriber's namespace) in the
ROS graph; a message from any other endpoint is rejected and counted with the foreign
node's name. What it does and does not protect against: docs/reliability.md.

:class:`Pins` is the decision (no ROS); :class:`SerializedTaker` takes a message with its
publisher GID through rcl (ctypes), which rclpy's ``take_message`` does not return.
"""
from __future__ import annotations

import ctypes
import os
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterable

UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'     # rmw: an endpoint whose node is not discovered yet
OWNER_UNDISCOVERED = 'the owner, not yet discovered'   # an owner's message refused too early
UNVERIFIED = 'unverified'                # a publisher that discovery has not named (yet)
REFRESH_S = 0.05                         # at most one graph query per topic this often


class Pins:
    """Which publisher GIDs a node accepts, per topic.

    Parameters
    ----------
    lookup : callable
        ``lookup(topic) -> [(node_namespace, node_name, gid bytes), ...]``: the publisher
        endpoints of ``topic`` in the graph now.
    clock : callable
        Monotonic time [s] (for the refresh limit).
    """

    def __init__(self, lookup: Callable[[str], Iterable[tuple[str, str, bytes]]],
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.lookup, self.clock = lookup, clock
        self.owners: dict[str, tuple[str, tuple[str, ...]]] = {}   # topic -> (ns, names)
        self.allowed: dict[str, set[bytes]] = {}
        self.foreign: dict[str, dict[bytes, str]] = {}     # topic -> gid -> node name
        self.rejected: Counter = Counter()                  # (topic, node name) -> messages
        self.unverified = 0       # refused: their publisher not (yet) known by name
        self.pending: Counter = Counter()                   # (topic, gid) of those
        self._refreshed: dict[str, float] = {}

    def pin(self, topic: str, namespace: str, names: tuple[str, ...]) -> None:
        """Take ``topic`` only from nodes ``names`` in ``namespace``."""
        self.owners[topic] = (namespace, tuple(names))
        self.allowed.setdefault(topic, set())
        self.foreign.setdefault(topic, {})

    def accept(self, topic: str, gid: bytes) -> bool:
        """True if a message of ``topic`` from publisher ``gid`` is to be used."""
        if gid in self.allowed[topic]:
            return True
        known = self.foreign[topic].get(gid)
        if known is None:
            known = self._refresh(topic, gid)
            if gid in self.allowed[topic]:
                return True
        if known is None:          # not in the graph yet, or its node not named yet
            self.unverified += 1
            self.pending[(topic, gid)] += 1
            return False
        self.rejected[(topic, known)] += 1
        return False

    def _refresh(self, topic: str, gid: bytes) -> str | None:
        """Re-read the publishers of ``topic``; the node name of ``gid`` if it is foreign,
        None if it is an owner's (then allowed) or not known yet."""
        now = self.clock()
        if now - self._refreshed.get(topic, -1e9) < REFRESH_S:
            return None
        self._refreshed[topic] = now
        ns, names = self.owners[topic]
        found = None
        for node_ns, name, g in self.lookup(topic):
            if name == UNKNOWN_NODE:
                continue
            if node_ns == ns and name in names:
                self.allowed[topic].add(g)
            else:
                self.foreign[topic][g] = f'{node_ns.rstrip("/")}/{name}'
            if g == gid:
                found = g
        if found is None or found in self.allowed[topic]:
            return None
        return self.foreign[topic][found]

    def settle(self) -> list[tuple[str, bytes, str, int]]:
        """Name the publishers of messages refused as unverified, now that discovery may
        know them (a graph query per topic: not for the sample path). Returns the
        ``(topic, gid, name, messages)`` named now."""
        for topic in {t for t, _ in self.pending}:
            self._refreshed.pop(topic, None)
            self._refresh(topic, b'')
        named = []
        for (topic, gid), n in list(self.pending.items()):
            name = self.foreign[topic].get(gid)
            if name is None and gid in self.allowed[topic]:
                name = OWNER_UNDISCOVERED
            if name is None:
                continue
            self.rejected[(topic, name)] += n
            self.unverified -= n
            del self.pending[(topic, gid)]
            named.append((topic, gid, name, n))
        return named

    def report(self) -> dict[str, int]:
        """Rejected messages by 'topic from node' (for diagnostics)."""
        return {f'{t.rsplit("/", 1)[-1]} from {n}': c
                for (t, n), c in sorted(self.rejected.items())}


class _Allocator(ctypes.Structure):
    _fields_ = [('allocate', ctypes.c_void_p), ('deallocate', ctypes.c_void_p),
                ('reallocate', ctypes.c_void_p), ('zero_allocate', ctypes.c_void_p),
                ('state', ctypes.c_void_p)]


class _Bytes(ctypes.Structure):          # rcutils_uint8_array_t (rcl_serialized_message_t)
    _fields_ = [('buffer', ctypes.POINTER(ctypes.c_uint8)), ('buffer_length', ctypes.c_size_t),
                ('buffer_capacity', ctypes.c_size_t), ('allocator', _Allocator)]


class _Gid(ctypes.Structure):            # rmw_gid_t (Jazzy: 16 bytes)
    _fields_ = [('implementation_identifier', ctypes.c_char_p), ('data', ctypes.c_uint8 * 16)]


class _Info(ctypes.Structure):           # rmw_message_info_t (Jazzy)
    _fields_ = [('source_timestamp', ctypes.c_int64), ('received_timestamp', ctypes.c_int64),
                ('publication_sequence_number', ctypes.c_uint64),
                ('reception_sequence_number', ctypes.c_uint64), ('publisher_gid', _Gid),
                ('from_intra_process', ctypes.c_bool)]


class SerializedTaker:
    """Takes one serialized message and its publisher GID from an rcl subscription
    (``rcl_take_serialized_message``; rclpy's take returns no GID). One per process;
    from the spin thread only."""

    def __init__(self) -> None:
        rcl = ctypes.CDLL(ros_library('librcl.so'))
        rcutils = ctypes.CDLL(ros_library('librcutils.so'))
        rcutils.rcutils_get_default_allocator.restype = _Allocator
        rcutils.rcutils_uint8_array_init.argtypes = [ctypes.POINTER(_Bytes), ctypes.c_size_t,
                                                     ctypes.POINTER(_Allocator)]
        self._take = rcl.rcl_take_serialized_message
        self._take.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Bytes), ctypes.POINTER(_Info),
                               ctypes.c_void_p]
        self._alloc = rcutils.rcutils_get_default_allocator()
        self._buf = _Bytes()
        if rcutils.rcutils_uint8_array_init(ctypes.byref(self._buf), 4096,
                                            ctypes.byref(self._alloc)) != 0:
            raise MemoryError('rcutils_uint8_array_init failed')
        self._info = _Info()
        self._buf_ref, self._info_ref = ctypes.byref(self._buf), ctypes.byref(self._info)

    def take(self, pointer: int) -> tuple[bytes, bytes, int, int] | None:
        """(CDR bytes, publisher GID, source timestamp [ns], publication sequence number)
        of the next message of the rcl subscription at ``pointer``; None if none."""
        if self._take(pointer, self._buf_ref, self._info_ref, None) != 0:
            return None
        info = self._info
        return (ctypes.string_at(self._buf.buffer, self._buf.buffer_length),
                bytes(info.publisher_gid.data), info.source_timestamp,
                info.publication_sequence_number)


def ros_library(name: str) -> str:
    """The path of the ROS shared library ``name``: in the venv's lib folder (where the ROS
    wheels put it), else the bare name (wherever the dynamic loader finds it)."""
    path = os.path.join(sys.prefix, 'lib', name)
    return path if os.path.exists(path) else name
