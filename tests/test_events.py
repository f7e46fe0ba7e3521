"""maglev_msgs_py.node.events: the middleware wakes a select() through an eventfd per
subscription, and a closed MessageEvents leaves no callback behind."""
from __future__ import annotations

import os
import select

import pytest
import rclpy
from rigprocs import fresh_env
from std_msgs.msg import String

from maglev_msgs_py.node.events import MessageEvents


@pytest.fixture
def node():
    env = fresh_env()
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(env['ROS_DOMAIN_ID']))
    n = rclpy.create_node('events_test', context=ctx)
    yield n
    n.destroy_node()
    rclpy.shutdown(context=ctx)


def _readable(fd: int, timeout: float) -> bool:
    return bool(select.select([fd], [], [], timeout)[0])


def test_a_message_makes_the_eventfd_readable_and_a_take_empties_the_queue(node):
    sub = node.create_subscription(String, 'events_t', lambda m: None, 10)
    pub = node.create_publisher(String, 'events_t', 10)
    with sub.handle, MessageEvents() as events:
        fd = events.watch(sub.handle.pointer)
        assert not _readable(fd, 0.05)                  # nothing sent yet
        for i in range(3):
            pub.publish(String(data=f'm{i}'))
        assert _readable(fd, 5.0)
        events.clear(fd)
        got = []
        while (m := sub.handle.take_message(String, False)) is not None:
            got.append(m[0].data)
        assert got[0] == 'm0'
        # the others may still be on their way: each one wakes the eventfd again
        while len(got) < 3:
            assert _readable(fd, 5.0)
            events.clear(fd)
            while (m := sub.handle.take_message(String, False)) is not None:
                got.append(m[0].data)
        assert got == ['m0', 'm1', 'm2']
        events.clear(fd)
        assert not _readable(fd, 0.05)                  # cleared, and nothing new


def test_close_removes_the_callback_before_the_descriptor(node):
    sub = node.create_subscription(String, 'events_c', lambda m: None, 10)
    pub = node.create_publisher(String, 'events_c', 10)
    with sub.handle:
        events = MessageEvents()
        fd = events.watch(sub.handle.pointer)
        events.close()
        assert events.fds == {}
        with pytest.raises(OSError):
            os.fstat(fd)                                   # closed
        # the next descriptor gets the old number; the middleware must not write into it
        other = os.eventfd(0, os.EFD_NONBLOCK)
        try:
            assert other == fd
            pub.publish(String(data='after close'))
            assert not _readable(other, 0.3)
        finally:
            os.close(other)
