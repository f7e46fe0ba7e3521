"""How a hot subscription's messages are taken: through rcl with the publisher's GID
where a node pins its publishers or wants the message info (rclpy's take has no GID),
else rclpy's own take. One function per subscription, looked up by its handle."""
from __future__ import annotations

import time
from collections.abc import Callable

from rclpy.node import Node
from rclpy.serialization import deserialize_message

from .looplog import LoopLog
from .pinning import Pins, SerializedTaker

_TAKER: list = []     # the process's SerializedTaker, made at the first use
TAKES: dict[int, Callable] = {}    # subscription handle -> its own take


def _taker() -> SerializedTaker:
    if not _TAKER:
        _TAKER.append(SerializedTaker())
    return _TAKER[0]


def pinned_take(pins: Pins, topic: str, node: Node):
    """A take function for a pinned subscription: the next message from an owner, as
    rclpy's take would give it ((msg,) ; raw bytes if the subscription is raw); messages
    of other publishers are counted in ``pins`` and skipped."""
    taker = _taker()

    def take(s):
        while True:
            got = taker.take(s.handle.pointer)
            if got is None:
                return None
            data, gid = got[0], got[1]
            if pins.accept(topic, gid):
                return (data if s.raw else deserialize_message(data, s.msg_type),)
            _log_foreign(node, pins)
    return take


def info_take(s):
    """(message, info with the publisher's GID) of the next message of ``s``; None."""
    got = _taker().take(s.handle.pointer)
    if got is None:
        return None
    data, gid, source, seq = got
    return (data if s.raw else deserialize_message(data, s.msg_type),
            {'source_timestamp': source, 'publication_sequence_number': seq,
             'publisher_gid': gid})


def _log_foreign(node: Node, pins: Pins) -> None:
    now = time.monotonic()
    if now - _LAST_FOREIGN_LOG.get(id(node), -1e9) >= 1.0:
        _LAST_FOREIGN_LOG[id(node)] = now
        named = [f'{n} {k}' for k, n in pins.report().items()]
        unknown = [f'{pins.unverified} from publishers not yet named by discovery'
                   ] if pins.unverified else []
        LoopLog(node).warn('rejected messages from publishers that do not own the topic: '
                           + ', '.join(named + unknown))


_LAST_FOREIGN_LOG: dict[int, float] = {}


def rclpy_take(s):
    """rclpy's own take: ``(message, info)`` or None."""
    return s.handle.take_message(s.msg_type, s.raw)


def take_for(subscription) -> Callable:
    """The take function of ``subscription``."""
    return TAKES.get(subscription.handle.pointer, rclpy_take)
