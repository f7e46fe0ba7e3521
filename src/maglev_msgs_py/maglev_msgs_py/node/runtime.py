"""A rig node's edge to ROS: the Jazzy ``main()`` pattern (:func:`run`), publishers and
subscriptions on contract topics with their QoS and endpoint pinning, refusing bad
messages, and the check for another graph on our topics. The spin loop is
:mod:`.spinloop`, parameters :mod:`.params`, the status :mod:`.diagnostics`."""
from __future__ import annotations

import contextlib
import importlib
import inspect
import os
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from .. import contract
from ..contract import QosSpec
from ..exitcodes import NodeExit
from ..qos import profile
from . import gate, matching, teardown
from . import stop as stop_request
from .looplog import LoopLog
from .params import parameter_help, wants_help
from .parent import die_with_parent
from .pinning import UNKNOWN_NODE, Pins
from .spinloop import drain, hot_group, leave_realtime, spin
from .takes import TAKES, info_take, pinned_take


def msg_class(msgtype: str):
    """The rclpy message class of ``msgtype`` ('pkg/msg/Name')."""
    pkg, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


def before_joining(warm: Callable[[], None] | None = None) -> None:
    """What a node pays while it waits at its start gate, not after it joined the domain
    (on the start-up's critical path): ``warm()`` (e.g. numba's set-up), the type support
    of every contract topic's message, and :mod:`inspect`'s map of every imported module
    to its file, which rclpy's logger builds to find the caller of the first log line
    (0.1 s here)."""
    from rclpy.type_support import check_for_type_support
    if warm is not None:
        warm()
    for topic in contract.ALL_TOPICS:
        check_for_type_support(msg_class(topic.msgtype))
    inspect.getframeinfo(sys._getframe())


REPORT_PERIOD_S = 0.02      # s between looks at a node's matched peers, until the run starts


def report_matching(node: Node, environ: dict[str, str] | None = None) -> None:
    """In a bring-up (:data:`.matching.ENV_DIR` set): report ``node``'s writers and
    readers on the rig's topics and /clock with their matched peers (:mod:`.matching`)
    whenever they change, on a steady-clock timer (sim time stands still until the plant
    starts), until the plant side has sent its first sample. A reader counts only the
    writers whose node discovery has named: pinning (:mod:`.pinning`) takes nothing from
    an unnamed one."""
    folder = (os.environ if environ is None else environ).get(matching.ENV_DIR)
    if not folder:
        return
    from rclpy.clock import Clock, ClockType
    ns = node.get_namespace()
    topics = {contract.resolve(t, ns) for t in contract.RIG_TOPICS + (contract.CLOCK,)}
    last: list[matching.Endpoint] = []

    def named(topic: str) -> int:
        return sum(e.node_name != UNKNOWN_NODE for e in node.get_publishers_info_by_topic(topic))

    def look() -> None:
        if matching.started(folder):
            timer.cancel()
            return
        now = [matching.Endpoint(p.topic_name, 'writer', p.get_subscription_count())
               for p in node.publishers if p.topic_name in topics] + \
              [matching.Endpoint(s.topic_name, 'reader', min(s.get_publisher_count(), named(
                  s.topic_name))) for s in node.subscriptions if s.topic_name in topics]
        if now != last:
            matching.write_report(folder, node.get_name(), now)
            last[:] = now
    timer = node.create_timer(REPORT_PERIOD_S, look, clock=Clock(clock_type=ClockType.STEADY_TIME))
    look()


def localhost_default() -> None:
    """Discovery stays on this machine unless the user chose otherwise (README)."""
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def publisher(node: Node, msg_type, topic: contract.Topic):
    """A publisher on a contract topic with its QoS. No default QoS-event handlers: each
    adds a waitable that rclpy's executor rebuilds on every wake-up (measured: most of a
    1 kHz node's CPU)."""
    return node.create_publisher(msg_type, topic.name, profile(topic),
                                 event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))


def subscribe(node: Node, msg_type, topic: contract.Topic, callback, raw: bool = False,
              name: str | None = None, hot: bool = True, batch: bool = False,
              info: bool = False, full_history: bool = False, qos: QosSpec | None = None):
    """A subscription on a contract topic with its QoS (see :func:`publisher`). ``hot``
    subscriptions (the per-sample data path) are served by the lean loop of :func:`spin`.
    ``batch`` (hot only): ``callback`` gets the list of every message queued at one wake-up
    (after a stall: a backlog, of which a node can check every one and use the newest).
    ``info`` (hot only, not with ``batch``): ``callback(msg, info)`` also gets the rmw
    message info: ``source_timestamp`` [ns, system clock], ``publication_sequence_number``
    and ``publisher_gid`` (16 bytes; rclpy's own take has no GID, so rcl is asked).
    The reader keeps the topic's ``reader_depth`` (a loop node: at most 1 s of backlog);
    ``full_history``: the writers' whole history (the recorder); ``qos``: another reader
    QoS (a watcher's, ``contract.WATCHER_QOS``).
    A hot subscription to a topic with an owner in ``contract.OWNERS`` (not with ``info``)
    takes it only from that node's publishers in this node's namespace, unless the node's
    parameter ``pin_publishers`` is false (:mod:`maglev_msgs_py.node.pinning`)."""
    group = hot_group(node) if hot else None
    sub = node.create_subscription(
        msg_type, name or topic.name, callback,
        profile(qos) if qos is not None else profile(topic, reader=not full_history),
        raw=raw, callback_group=group,
        event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
    if batch:
        hot_group(node).batch.add(sub.handle.pointer)
    if info:
        hot_group(node).info.add(sub.handle.pointer)
        TAKES[sub.handle.pointer] = info_take
    elif hot and topic.name in contract.OWNERS and _pinning(node):
        g = hot_group(node)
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
        raise StopNode(NodeExit.ANOTHER_GRAPH)


def _pinning(node: Node) -> bool:
    """The node's ``pin_publishers`` parameter (declared here on first use)."""
    if not node.has_parameter('pin_publishers'):
        node.declare_parameter('pin_publishers', True, ParameterDescriptor(
            description='take each rig topic only from the publishers of the node that owns '
                        'it (contract.OWNERS); false: from any publisher', read_only=True))
    return bool(node.get_parameter('pin_publishers').value)


def accept(node: Node, convert: Callable[[Any], Any], msg, what: str) -> Any:
    """``convert(msg)``, or None for a message off the contract: counted in
    ``node.rejected`` (reported on /diagnostics) and logged, throttled. The node keeps its
    last valid input and keeps running."""
    from ..convert import InterfaceError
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


# after Ctrl-C/SIGTERM, at most this long [s] for every reader (the recorder) to take what
# was sent: a recorder 1-2 s behind on a busy machine lost the last 0.2 s of commands with
# 2 s. Well below the bring-up's STOP_TIMEOUT (20 s) before it kills a node that does not
# stop (with 8 s of drain and 10 s of timeout an observer was killed once, busy machine)
STOP_DRAIN_S = 5.0


def run(factory: Callable[[], Node] | Sequence[Callable[[], Node]],
        args: list[str] | None = None, warm: Callable[[], None] | None = None) -> int:
    """The Jazzy node ``main()``: init, spin in ``try``, clean shutdown on Ctrl-C/SIGTERM.

    ``factory`` may be several node classes: they are composed in this one process (one
    context, one spin loop; see :func:`spin`). ``warm()`` runs before the node joins the
    domain, while it waits at its start gate (e.g. :func:`maglev_plant.jit.warm`). A start-up error
    (bad parameter, bad file) is logged and gives exit code 2.
    """
    localhost_default()
    if wants_help(sys.argv[1:] if args is None else args):
        return print_help(factory, args)
    die_with_parent()
    # Ctrl-C / SIGTERM end the spin, then what was sent is delivered before the node goes
    # (rclpy's own handler would shut the context down at once, and a lagging reader, the
    # recorder, would lose the samples still in the writers' history)
    stop_request.install()     # (the entry point did already: maglev_msgs_py.node.stop)
    before_joining(warm)
    if (ended := pass_gate()) is not None:
        return ended
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    factories = [factory] if callable(factory) else list(factory)
    nodes: list[Node] = []
    code = 0
    delivered = False
    try:
        for make in factories:
            nodes.append(make())
            report_matching(nodes[-1])
        with _profiled(nodes[0].get_name()):
            spin(nodes, stop=stop_request.asked)
        drain([p for n in nodes for p in n.publishers], total=STOP_DRAIN_S)
        delivered = True
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except StopNode as stop:
        code = stop.code
        delivered = code == 0               # a node ends its run itself after its drain
    except (ValueError, OSError, rclpy.exceptions.ParameterException) as exc:
        print(f'[FATAL] {exc}', file=sys.stderr, flush=True)
        code = NodeExit.START_UP
    finally:
        leave_realtime()
        with teardown.deadline(armed=delivered and code == 0):
            for node in reversed(nodes):
                node.destroy_node()
            rclpy.try_shutdown()
    return code


def pass_gate() -> int | None:
    """Before the node joins the domain: wait at its start gate, if its bring-up set one
    (:mod:`.gate`). None to go on, else the exit code to end with (0: stopped before the
    run began)."""
    try:
        return None if gate.wait(stop_request.asked) else NodeExit.OK
    except gate.GateTimeout as exc:
        print(f'[FATAL] {exc}', file=sys.stderr, flush=True)
        return NodeExit.NO_GRAPH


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
        code = NodeExit.START_UP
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
    """Raised from a callback to end the node with an exit code (e.g. a finished run).
    ``StopNode(0)`` says the node's work is done and what it sent delivered (drained): its
    DDS teardown then has a deadline (:mod:`.teardown`)."""

    def __init__(self, code: int = 0) -> None:
        super().__init__(code)
        self.code = code
