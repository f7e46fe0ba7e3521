"""The spin loop of every rig process (rclpy, no node logic): one thread, one ``select``
on the hot subscriptions' eventfds, the nodes' own file descriptors and the tick's
deadline, with rclpy's executor run every ``service_period`` for everything else (timers,
parameter services). docs/benchmarks.md ("Ninth session") says why it is one thread."""
from __future__ import annotations

import contextlib
import gc
import select
import time
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import rclpy
from rclpy.callback_groups import CallbackGroup
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from . import rtsched
from .events import MessageEvents
from .pinning import Pins
from .takes import take_for


class HotGroup(CallbackGroup):
    """Callback group of the per-sample subscriptions: rclpy's executor never runs them;
    :func:`spin` takes their messages in a lean loop instead."""

    def __init__(self) -> None:
        super().__init__()
        self.batch: set[int] = set()          # subscription handles served in batches
        self.info: set[int] = set()           # handles whose callback takes (msg, info)
        self.pins: Pins | None = None         # (endpoint pinning, maglev_msgs_py.node.pinning)

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


_GROUPS: weakref.WeakKeyDictionary[Node, HotGroup] = weakref.WeakKeyDictionary()


def hot_group(node: Node) -> HotGroup:
    """The callback group of ``node``'s hot subscriptions (made on first use)."""
    group = _GROUPS.get(node)
    if group is None:
        group = _GROUPS[node] = HotGroup()
    return group


def hot_group_of(node: Node) -> HotGroup | None:
    """``node``'s hot group, or None if it has no hot subscription."""
    return _GROUPS.get(node)


class Ticker:
    """A wall-clock tick served by :func:`spin`'s own loop, in the spin thread: the loop
    wakes for ``deadline()`` (``time.perf_counter_ns``; None: no tick due) as for a message,
    and calls ``tick()``. So a realtime node has one Python thread, and no other thread of
    it can hold the GIL while its tick is due (docs/benchmarks.md, "Stalls")."""

    def __init__(self, deadline: Callable[[], int | None], tick: Callable[[], None]) -> None:
        self.deadline, self.tick = deadline, tick


def _serve_batch(s, take) -> None:
    """Take every queued message of ``s`` and give them to its callback as one list."""
    msgs = []
    while True:
        got = take(s)
        if got is None:
            break
        msgs.append(got[0])
    if msgs:
        s.callback(msgs)


def serve_now(subscription) -> int:
    """Take every message queued on a hot ``subscription`` and run its callback, now (from
    a tick, e.g. to take a command that arrived while the tick was publishing); returns
    how many. Only from the spin loop's thread."""
    return _drain(subscription, take_for(subscription), info=False)


def _drain(s, take, info: bool) -> int:
    """Take every message queued on hot subscription ``s`` and run its callback on each
    (``callback(msg, info)`` for an ``info`` subscription); returns how many."""
    n = 0
    while True:
        got = take(s)
        if got is None:
            return n
        if info:
            s.callback(got[0], got[1])
        else:
            s.callback(got[0])
        n += 1


@dataclass
class _LoopParts:
    """What a node adds to its process's spin loop besides its subscriptions."""

    ticker: Ticker | None = None
    readers: dict[int, Callable[[], None]] = field(default_factory=dict)


_PARTS: weakref.WeakKeyDictionary[Node, _LoopParts] = weakref.WeakKeyDictionary()


_READERS_CHANGED = [0]      # bumped by add_reader/remove_reader: the loop rebuilds its wait


def _parts(node: Node) -> _LoopParts:
    return _PARTS.setdefault(node, _LoopParts())


def set_ticker(node: Node, ticker: Ticker) -> None:
    """Serve ``ticker`` from the spin loop of ``node``'s process."""
    _parts(node).ticker = ticker


def add_reader(node: Node, fd: int, callback: Callable[[], None]) -> None:
    """Run ``callback()`` from the spin loop of ``node``'s process whenever file descriptor
    ``fd`` (e.g. a non-blocking socket) is readable: the same thread and the same wait as
    the node's messages, so no second thread of the process competes for the GIL. May be
    called while the loop runs (a lifecycle transition); it is served once when added."""
    _parts(node).readers[fd] = callback
    _READERS_CHANGED[0] += 1


def remove_reader(node: Node, fd: int) -> None:
    """Stop watching ``fd`` (before closing it)."""
    if _parts(node).readers.pop(fd, None) is not None:
        _READERS_CHANGED[0] += 1


def quiet_gc() -> None:
    """Move start-up objects out of the collector and make full collections rare: a
    full collection can pause a 1 kHz node for milliseconds."""
    gc.collect()
    gc.freeze()
    gc.set_threshold(20000, 50, 1000)


_REALTIME: list = []          # the RealtimeReport of this process, once entered


def _enter_realtime(node: Node) -> None:
    """With ``MAGLEV_RT_PRIORITY`` set, the spin thread and the DDS data threads go to
    SCHED_FIFO now that the nodes are built (:mod:`maglev_msgs_py.node.rtsched`); logged once."""
    prio = rtsched.requested()
    if prio is None or _REALTIME:
        return
    rep = rtsched.enter_realtime(prio)
    _REALTIME.append(rep)
    log = node.get_logger()
    (log.warn if rep.error else log.info)(rep.summary())


def leave_realtime() -> None:
    """Before a node is destroyed: its threads back to normal priority (the shutdown, like
    the start-up, is no real-time work; see :func:`rtsched.leave_realtime`)."""
    while _REALTIME:
        rep = _REALTIME.pop()
        if not rep.error:
            rtsched.leave_realtime(rep)


def spin(node: Node | Sequence[Node], stop: Callable[[], bool] = lambda: False,
         service_period: float = 0.02) -> None:
    """Spin ``node`` (or several nodes composed in one process): hot subscriptions in a
    lean wait loop (one ``select``, every queued message taken per wake-up), everything else
    (timers, parameter services) through a standard executor every ``service_period``
    seconds. Returns when ``stop()`` is true;
    raises ExternalShutdownException when the context shuts down (Ctrl-C, SIGTERM).

    Measured on the rig graph: rclpy's executor spends ~300 us of CPU per message on
    rebuilding its wait set; this loop removes that from the 1 kHz path.
    """
    nodes = [node] if isinstance(node, Node) else list(node)
    ctx = nodes[0].context
    quiet_gc()
    _enter_realtime(nodes[0])
    try:
        std = rclpy.executors.SingleThreadedExecutor(context=ctx)
        for n in nodes:
            std.add_node(n)
        _lean_loop(nodes, std, ctx, stop, service_period)
    except (ExternalShutdownException, KeyboardInterrupt):
        raise
    except Exception:
        if _shutting_down(ctx):   # shut down (Ctrl-C, SIGTERM) at any point here: not an error
            raise ExternalShutdownException() from None
        raise
    if not ctx.ok():
        raise ExternalShutdownException()


def _shutting_down(ctx, wait: float = 0.5) -> bool:
    """True if ``ctx`` is shut down or goes down within ``wait`` [s]. An rclpy call cut by
    Ctrl-C/SIGTERM can fail before the context reports the shutdown (seen once: a
    RuntimeError from ``take_message`` in the plant, mid-run SIGINT)."""
    deadline = time.monotonic() + wait
    while ctx.ok():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


def _lean_loop(nodes: list[Node], std, ctx, stop, service_period: float) -> None:
    """One thread, one ``select``: the hot subscriptions' eventfds (the middleware writes
    them, :mod:`maglev_msgs_py.node.events`), the nodes' readers (e.g. the board's socket),
    the tickers' deadlines, and the standard executor every ``service_period``."""
    hot = [s for n in nodes for s in n.subscriptions if isinstance(s.callback_group, HotGroup)]
    tickers = [t for n in nodes if (t := _parts(n).ticker) is not None]
    batch = {p for n in nodes for p in hot_group(n).batch}
    info = {p for n in nodes for p in hot_group(n).info}
    with contextlib.ExitStack() as stack:
        for s in hot:
            stack.enter_context(s.handle)
        stack.enter_context(ctx.handle)
        events = stack.enter_context(MessageEvents())
        messages: dict[int, Callable[[], None]] = {}
        for s in hot:
            p = s.handle.pointer
            fd = events.watch(p)
            messages[fd] = _server(fd, s, take_for(s), p in batch, p in info)
        for fd in messages:     # what is queued already (a watch may not wake for it)
            messages[fd]()
        serve: dict[int, Callable[[], None]] = messages
        fds = list(serve)
        timeout_ns = int(service_period * 1e9)
        next_service = 0.0
        version = None
        while ctx.ok() and not stop():
            if version != _READERS_CHANGED[0]:      # readers added or removed
                version = _READERS_CHANGED[0]
                readers = {fd: cb for n in nodes for fd, cb in _parts(n).readers.items()}
                new = [fd for fd in readers if fd not in serve]
                serve = {**messages, **readers}
                fds = list(serve)
                for fd in new:
                    serve[fd]()
            wait_ns = timeout_ns
            for t in tickers:
                due = t.deadline()
                if due is not None:
                    wait_ns = max(0, min(wait_ns, due - time.perf_counter_ns()))
            ready = select.select(fds, (), (), wait_ns / 1e9)[0] if fds else ()
            for fd in ready:
                serve[fd]()
            for t in tickers:
                t.tick()
            now = time.monotonic()
            if now >= next_service or not fds:
                std.spin_once(timeout_sec=0 if fds else service_period)
                next_service = now + service_period


def _server(fd: int, s, take, batch: bool, info: bool) -> Callable[[], None]:
    """What the loop runs when ``s``'s eventfd ``fd`` is readable: reset it, then take
    every queued message (in one list for a ``batch`` subscription)."""
    fd_clear = MessageEvents.clear

    def serve() -> None:
        fd_clear(fd)
        if batch:
            _serve_batch(s, take)
        else:
            _drain(s, take, info)
    return serve


def drain(publishers, timeout: float = 2.0, total: float | None = None) -> bool:
    """Wait until every reliable reader has acknowledged what ``publishers`` sent (at most
    ``timeout`` [s] each, or ``total`` [s] for all): a node that ends loses nothing still
    in flight to a lagging reader such as the recorder. True if all were acknowledged."""
    from rclpy.duration import Duration
    end = None if total is None else time.monotonic() + total
    ok = True
    for p in publishers:
        left = timeout if end is None else max(0.0, end - time.monotonic())
        ok = p.wait_for_all_acked(Duration(seconds=left)) and ok
    return ok
