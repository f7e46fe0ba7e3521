"""Node-edge helpers shared by every rig node: the Jazzy ``main()`` pattern, typed
parameter declaration with ranges, and a diagnostics publisher."""
from __future__ import annotations

import contextlib
import gc
import os
import select
import sys
import time
import weakref
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.callback_groups import CallbackGroup
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from . import contract, rtsched
from . import stop as stop_request
from .parent import die_with_parent
from .looplog import LoopLog
from .events import MessageEvents
from .pinning import Pins
from .takes import TAKES, info_take, pinned_take, take_for
from .qos import profile

OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
                          DiagnosticStatus.STALE)


def localhost_default() -> None:
    """Discovery stays on this machine unless the user chose otherwise (README)."""
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def publisher(node: Node, msg_type, topic: contract.Topic):
    """A publisher on a contract topic with its QoS. No default QoS-event handlers: each
    adds a waitable that rclpy's executor rebuilds on every wake-up (measured: most of a
    1 kHz node's CPU)."""
    return node.create_publisher(msg_type, topic.name, profile(topic),
                                 event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))


class HotGroup(CallbackGroup):
    """Callback group of the per-sample subscriptions: rclpy's executor never runs them;
    :func:`spin` takes their messages in a lean loop instead."""

    def __init__(self) -> None:
        super().__init__()
        self.batch: set[int] = set()          # subscription handles served in batches
        self.info: set[int] = set()           # handles whose callback takes (msg, info)
        self.pins: Pins | None = None         # (endpoint pinning, maglev_msgs_py.pinning)

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


def subscribe(node: Node, msg_type, topic: contract.Topic, callback, raw: bool = False,
              name: str | None = None, hot: bool = True, batch: bool = False,
              info: bool = False, full_history: bool = False):
    """A subscription on a contract topic with its QoS (see :func:`publisher`). ``hot``
    subscriptions (the per-sample data path) are served by the lean loop of :func:`spin`.
    ``batch`` (hot only): ``callback`` gets the list of every message queued at one wake-up
    (after a stall: a backlog, of which a node can check every one and use the newest).
    ``info`` (hot only, not with ``batch``): ``callback(msg, info)`` also gets the rmw
    message info: ``source_timestamp`` [ns, system clock], ``publication_sequence_number``
    and ``publisher_gid`` (16 bytes; rclpy's own take has no GID, so rcl is asked).
    The reader keeps the topic's ``reader_depth`` (a loop node: at most 1 s of backlog);
    ``full_history``: the writers' whole history (the recorder).
    A hot subscription to a topic with an owner in ``contract.OWNERS`` (not with ``info``)
    takes it only from that node's publishers in this node's namespace, unless the node's
    parameter ``pin_publishers`` is false (:mod:`maglev_msgs_py.pinning`)."""
    group = _hot_group(node) if hot else None
    sub = node.create_subscription(
        msg_type, name or topic.name, callback, profile(topic, reader=not full_history),
        raw=raw, callback_group=group,
        event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
    if batch:
        _hot_group(node).batch.add(sub.handle.pointer)
    if info:
        _hot_group(node).info.add(sub.handle.pointer)
        TAKES[sub.handle.pointer] = info_take
    elif hot and topic.name in contract.OWNERS and _pinning(node):
        g = _hot_group(node)
        if g.pins is None:
            g.pins = Pins(lambda t: [(e.node_namespace, e.node_name, bytes(e.endpoint_gid))
                                     for e in node.get_publishers_info_by_topic(t)])
        resolved = sub.topic_name
        g.pins.pin(resolved, node.get_namespace(), contract.OWNERS[topic.name])
        TAKES[sub.handle.pointer] = pinned_take(g.pins, resolved, node)
    return sub


def crowded(node: Node) -> list[str]:
    """What else is on this node's graph that should not be: more than one publisher on a
    rig topic (each has one owner; a node left from another run answers as ours, and
    pinning cannot tell two nodes of one name apart), or two nodes of one name in its
    namespace. Endpoint counts come from DDS discovery, so they are known as soon as the
    node's own peers matched; node names can come later."""
    ns = node.get_namespace()
    out = [f'{contract.resolve(t, ns)}: {n} publishers' for t in contract.RIG_TOPICS
           if (n := node.count_publishers(contract.resolve(t, ns))) > 1]
    names = [n for n, n_ns in node.get_node_names_and_namespaces() if n_ns == ns]
    out += [f'{ns.rstrip("/")}/{n}: two nodes of this name' for n in sorted(set(names))
            if names.count(n) > 1]
    return out


def stop_if_crowded(node: Node) -> None:
    """Log what :func:`crowded` finds and stop the node (exit code 7) if anything: a plant
    side must not start its clock beside another graph."""
    others = crowded(node)
    if others:
        node.get_logger().error('another graph is on this run\'s topics: ' + '; '.join(others)
                                + '; stop it, or use another namespace or ROS_DOMAIN_ID')
        raise StopNode(7)


def _pinning(node: Node) -> bool:
    """The node's ``pin_publishers`` parameter (declared here on first use)."""
    if not node.has_parameter('pin_publishers'):
        node.declare_parameter('pin_publishers', True, ParameterDescriptor(
            description='take each rig topic only from the publishers of the node that owns '
                        'it (contract.OWNERS); false: from any publisher', read_only=True))
    return bool(node.get_parameter('pin_publishers').value)


def _hot_group(node: Node) -> 'HotGroup':
    group = getattr(node, '_maglev_hot_group', None)
    if group is None:
        group = node._maglev_hot_group = HotGroup()
    return group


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


_PARTS: 'weakref.WeakKeyDictionary[Node, _LoopParts]' = weakref.WeakKeyDictionary()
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
    SCHED_FIFO now that the nodes are built (:mod:`maglev_msgs_py.rtsched`); logged once."""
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
    them, :mod:`maglev_msgs_py.events`), the nodes' readers (e.g. the board's socket),
    the tickers' deadlines, and the standard executor every ``service_period``."""
    hot = [s for n in nodes for s in n.subscriptions if isinstance(s.callback_group, HotGroup)]
    tickers = [t for n in nodes if (t := _parts(n).ticker) is not None]
    batch = {p for n in nodes for p in _hot_group(n).batch}
    info = {p for n in nodes for p in _hot_group(n).info}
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


def accept(node: Node, convert: Callable[[Any], Any], msg, what: str) -> Any:
    """``convert(msg)``, or None for a message off the contract: counted in
    ``node.rejected`` (reported on /diagnostics) and logged, throttled. The node keeps its
    last valid input and keeps running."""
    from .convert import InterfaceError
    try:
        return convert(msg)
    except InterfaceError as exc:
        refuse(node, what, str(exc))
        return None


def refuse(node: Node, what: str, reason: str) -> None:
    """Count a message the node does not use (``node.rejected``, on /diagnostics) and log
    why, throttled to one line a second."""
    node.rejected = getattr(node, 'rejected', 0) + 1
    now = time.monotonic()      # throttled here: rclpy's own throttle looks up the
    if now - _LAST_REJECT_LOG.get(id(node), -1e9) >= 1.0:   # caller first (LoopLog)
        _LAST_REJECT_LOG[id(node)] = now
        LoopLog(node).warn(f'rejected {what}: {reason} ({node.rejected} rejected so far)')


_LAST_REJECT_LOG: dict[int, float] = {}


FIXED = 'set at start: the node is built from it'   # why most parameters are read-only


def declare(node: Node, name: str, default: Any, description: str, *,
            lo: float | None = None, hi: float | None = None, choices: tuple[str, ...] = (),
            read_only: bool = True, why: str = FIXED) -> Any:
    """Declare a typed parameter with a range/choice constraint and return its value.

    Out-of-range values are refused by rclpy at start (``--ros-args -p``/params file) and on
    ``set_parameters``; ``choices`` are checked here (start-up). A read-only parameter's
    descriptor says why (``why``); a live one (``read_only=False``) needs a
    :func:`tunable` handler.
    """
    if read_only:
        description = f'{description} [read-only while running: {why}]'
    desc = ParameterDescriptor(description=description, read_only=read_only)
    if choices:
        desc.additional_constraints = f'one of: {", ".join(choices)}'
    if lo is not None or hi is not None:
        if isinstance(default, bool):
            pass
        elif isinstance(default, int):
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        else:
            desc.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                            to_value=float(hi), step=0.0)]
    given = node._parameter_overrides.get(name)   # rclpy keeps the file/-p values here
    if (isinstance(default, float) and given is not None
            and given.type_ == Parameter.Type.INTEGER):   # `x:=0` for a float: mean 0.0
        node._parameter_overrides[name] = Parameter(name, Parameter.Type.DOUBLE,
                                                    float(given.value))
    value = node.declare_parameter(name, default, desc).value
    if choices and value not in choices:
        raise ValueError(f'parameter {name} = {value!r}; allowed: {", ".join(choices)}')
    return value


@dataclass(frozen=True)
class Tunable:
    """A parameter that may change while the node runs: ``check(value)`` returns a reason
    to refuse (None: fine), ``apply(value)`` makes the change (in the spin thread)."""

    check: Callable[[Any], str | None]
    apply: Callable[[Any], None]


def tunable(node: Node, handlers: dict[str, Tunable]) -> None:
    """Accept ``set_parameters`` of the live parameters in ``handlers``: every value of a
    request is checked first, and applied only if all are fine (else the reason is
    returned, e.g. to `ros2 param set`). Each change is logged and, as every parameter
    change, published on /parameter_events (which the recorder keeps in the bag)."""
    def cb(params) -> SetParametersResult:
        for p in params:
            if p.name in handlers:
                reason = handlers[p.name].check(p.value)
                if reason:
                    return SetParametersResult(successful=False, reason=f'{p.name}: {reason}')
        for p in params:
            if p.name in handlers:
                handlers[p.name].apply(p.value)
                node.get_logger().info(f'parameter {p.name} = {p.value!r} (live)')
        return SetParametersResult(successful=True)
    node.add_on_set_parameters_callback(cb)


class Diagnostics:
    """Publishes one DiagnosticStatus for this node on /diagnostics."""

    def __init__(self, node: Node, hardware_id: str = 'maglev_rig') -> None:
        self.node = node
        self.name = node.get_fully_qualified_name().lstrip('/')
        self.hardware_id = hardware_id
        self.pub = publisher(node, DiagnosticArray, contract.DIAGNOSTICS)
        self._t_last = time.monotonic()
        self._n_last = 0

    def rate(self, count: int) -> float:
        """Wall-clock rate [Hz] of ``count`` since the previous call."""
        now = time.monotonic()
        r = (count - self._n_last) / max(now - self._t_last, 1e-9)
        self._t_last, self._n_last = now, count
        return r

    def publish(self, level: bytes, message: str, **values: Any) -> None:
        pins = getattr(self.node, '_maglev_hot_group', None)
        pins = pins.pins if pins is not None else None
        if pins is not None and pins.unverified:
            pins.settle()
        if pins is not None and (pins.rejected or pins.unverified):   # endpoint pinning
            values['foreign_messages'] = sum(pins.rejected.values())
            values['foreign_from'] = pins.report()
            values['unverified_messages'] = pins.unverified
            if pins.rejected and level == OK:
                level = WARN
        st = DiagnosticStatus(level=level, name=self.name, message=message,
                              hardware_id=self.hardware_id,
                              values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
        arr = DiagnosticArray()
        arr.header.stamp = self.node.get_clock().now().to_msg()
        arr.status = [st]
        self.pub.publish(arr)


# after Ctrl-C/SIGTERM, at most this long [s] for every reader (the recorder) to take what
# was sent: a recorder 1-2 s behind on a busy machine lost the last 0.2 s of commands with
# 2 s. Well below the bring-up's STOP_TIMEOUT (20 s) before it kills a node that does not
# stop (with 8 s of drain and 10 s of timeout an observer was killed once, busy machine)
STOP_DRAIN_S = 5.0


def run(factory: Callable[[], Node] | Sequence[Callable[[], Node]],
        args: list[str] | None = None) -> int:
    """The Jazzy node ``main()``: init, spin in ``try``, clean shutdown on Ctrl-C/SIGTERM.

    ``factory`` may be several node classes: they are composed in this one process (one
    context, one spin loop; see :func:`spin`). A start-up error (bad parameter, bad file)
    is logged and gives exit code 2.
    """
    localhost_default()
    if wants_help(sys.argv[1:] if args is None else args):
        return print_help(factory, args)
    die_with_parent()
    # Ctrl-C / SIGTERM end the spin, then what was sent is delivered before the node goes
    # (rclpy's own handler would shut the context down at once, and a lagging reader, the
    # recorder, would lose the samples still in the writers' history)
    stop_request.install()     # (the entry point did already: maglev_msgs_py.stop)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    factories = [factory] if callable(factory) else list(factory)
    nodes: list[Node] = []
    code = 0
    try:
        for make in factories:
            nodes.append(make())
        with _profiled(nodes[0].get_name()):
            spin(nodes, stop=stop_request.asked)
        drain([p for n in nodes for p in n.publishers], total=STOP_DRAIN_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except StopNode as stop:
        code = stop.code
    except (ValueError, OSError, rclpy.exceptions.ParameterException) as exc:
        print(f'[FATAL] {exc}', file=sys.stderr, flush=True)
        code = 2
    finally:
        leave_realtime()
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def wants_help(argv: list[str]) -> bool:
    """``-h`` or ``--help`` among the arguments before ``--ros-args``."""
    user = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    return any(a in ('-h', '--help') for a in user)


def parameter_help(node: Node) -> str:
    """Every parameter of ``node``: type, default (or the value given), range or choices,
    whether it can change while running, and its description."""
    names = sorted(node.list_parameters([], 0).names)
    lines = [f'{node.get_name()}: parameters (set with --ros-args -p NAME:=VALUE or '
             f'--params-file FILE)']
    for name, value, desc in zip(names, node.get_parameters(names),
                                 node.describe_parameters(names)):
        if name == 'use_sim_time':
            continue
        rng = ''
        if desc.integer_range:
            rng = f', {desc.integer_range[0].from_value}..{desc.integer_range[0].to_value}'
        elif desc.floating_point_range:
            r = desc.floating_point_range[0]
            rng = f', {r.from_value:g}..{r.to_value:g}'
        if desc.additional_constraints:
            rng += f', {desc.additional_constraints}'
        kind = value.type_.name.lower()
        lines.append(f'  {name} ({kind}) = {value.value!r}{rng}'
                     f'{", live: can change while running" if not desc.read_only else ""}')
        if desc.description:
            lines.append(f'      {desc.description}')
    return '\n'.join(lines)


def print_help(factory, args) -> int:
    """``--help``: build the node(s) with the given parameters, print their parameters and
    exit 0 without spinning (nothing is published)."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    factories = [factory] if callable(factory) else list(factory)
    code = 0
    try:
        for make in factories:
            node = make()
            print(parameter_help(node), flush=True)
            node.destroy_node()
    except (ValueError, OSError, rclpy.exceptions.ParameterException) as exc:
        print(f'[FATAL] {exc}', file=sys.stderr, flush=True)
        code = 2
    finally:
        rclpy.try_shutdown()
    return code


@contextlib.contextmanager
def _profiled(name: str):
    """With ``MAGLEV_PROFILE_DIR`` set, write a cProfile of the spin to ``DIR/<name>.prof``
    (how docs/benchmarks.md found where the loop's time goes)."""
    folder = os.environ.get('MAGLEV_PROFILE_DIR')
    if not folder:
        yield
        return
    import cProfile
    prof = cProfile.Profile()
    prof.enable()
    try:
        yield
    finally:
        prof.disable()
        prof.dump_stats(os.path.join(folder, f'{name}.prof'))


class StopNode(Exception):
    """Raised from a callback to end the node with an exit code (e.g. a finished run)."""

    def __init__(self, code: int = 0) -> None:
        super().__init__(code)
        self.code = code
