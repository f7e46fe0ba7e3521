"""Message arrivals as file descriptors, so that one thread can wait for DDS messages,
sockets and deadlines in one ``select``.

An rcl wait set cannot wait on a socket, and a second thread to read one (the hardware
driver's old UDP thread) competes with the loop for the GIL. Instead, each hot
subscription gets an ``eventfd``. rcl's on-new-message callback is set to libc's own
``eventfd_write`` with the descriptor as its user data: the middleware's receive thread
calls it for every message, in C, without Python and without the GIL. (The callback's
signature is ``void (const void *user_data, size_t n)``; ``eventfd_write(int fd, uint64_t
value)`` takes the same two register arguments, so the descriptor is passed as the
pointer's value and the count is added to the eventfd's counter.)

No ROS import: the subscription is given by its rcl pointer (``sub.handle.pointer``).
"""
from __future__ import annotations

import ctypes
import os

from .pinning import ros_library


class EventsError(RuntimeError):
    """The middleware refused the on-new-message callback (an rmw without it)."""


class MessageEvents:
    """An eventfd per watched rcl subscription; use as a context manager (``close``
    removes every callback before its descriptor is closed: a callback left set would
    write into whatever file later gets the same number)."""

    def __init__(self) -> None:
        self._set = ctypes.CDLL(ros_library('librcl.so')) \
            .rcl_subscription_set_on_new_message_callback
        self._set.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        self._set.restype = ctypes.c_int
        self._write = ctypes.cast(ctypes.CDLL(None).eventfd_write, ctypes.c_void_p)
        self.fds: dict[int, int] = {}          # subscription pointer -> its eventfd

    def watch(self, pointer: int) -> int:
        """The eventfd that becomes readable when the subscription at ``pointer`` has a new
        message. Messages queued already wake it at once only if no earlier watch counted
        them (rmw marks them read): a loop takes what is queued when it starts."""
        fd = os.eventfd(0, os.EFD_NONBLOCK | os.EFD_CLOEXEC)
        ret = self._set(pointer, self._write, ctypes.c_void_p(fd))
        if ret != 0:
            os.close(fd)
            raise EventsError(f'rcl_subscription_set_on_new_message_callback returned {ret} '
                              f'(RMW_IMPLEMENTATION={os.environ.get("RMW_IMPLEMENTATION", "")!r}'
                              '): this rmw cannot wake the loop; use rmw_fastrtps_cpp')
        self.fds[pointer] = fd
        return fd

    @staticmethod
    def clear(fd: int) -> None:
        """Reset ``fd``'s counter (after a wake-up, before taking the messages)."""
        try:
            os.eventfd_read(fd)
        except BlockingIOError:
            pass

    def close(self) -> None:
        """Remove every callback, then close the descriptors."""
        for pointer, fd in self.fds.items():
            self._set(pointer, None, None)
            os.close(fd)
        self.fds.clear()

    def __enter__(self) -> MessageEvents:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
