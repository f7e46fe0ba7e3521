"""`maglev_tools recorder`: records every rig topic into a rosbag2 MCAP bag (raw CDR).

It handles SIGINT/SIGTERM itself: on a stop request it keeps taking messages until the
graph is quiet (so nothing already sent is lost; :class:`Drained`), then closes the bag
(metadata written).
A failed write (disk full, I/O error) or free space below ``min_free_mb`` stops it with
exit code 5 and a message naming the cause; the bring-up then stops the run.
"""
from __future__ import annotations

import shutil
import sys
import time

import rclpy
import yaml
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from maglev_msgs_py import contract as c
from maglev_msgs_py.exitcodes import NodeExit
from maglev_msgs_py.node import stop as stop_request
from maglev_msgs_py.node import teardown
from maglev_msgs_py.node.diagnostics import OK, WARN, Diagnostics
from maglev_msgs_py.node.params import declare, wants_help
from maglev_msgs_py.node.parent import die_with_parent
from maglev_msgs_py.node.pinning import UNVERIFIED, Pins
from maglev_msgs_py.node.runtime import (
    before_joining,
    localhost_default,
    msg_class,
    pass_gate,
    print_help,
    report_matching,
    subscribe,
)
from maglev_msgs_py.node.spinloop import leave_realtime, spin
from maglev_tools.bag.write import FOREIGN_SUFFIX, BagWriter


class RecorderNode(Node):
    def __init__(self, declare_only: bool = False) -> None:
        """``declare_only``: declare the parameters and stop (``--help``: no bag)."""
        super().__init__('recorder', namespace=c.DEFAULT_NAMESPACE)
        out = declare(self, 'output', '', 'bag folder to create (must not exist)')
        ctx_file = declare(self, 'context_file', '', 'YAML of run context for the metadata')
        flush = declare(self, 'flush_interval', 0.5, 'seconds between flushes to disk '
                        '(the most a crash can lose)', lo=0.01, hi=60.0)
        self.min_free = declare(self, 'min_free_mb', 32.0, 'stop recording (and close the bag '
                                'cleanly) when the disk has less free space [MiB]',
                                lo=0.0, hi=1e6) * 2 ** 20
        pin = declare(self, 'pin_publishers', True, 'keep messages of publishers that do not '
                      'own a rig topic (contract.OWNERS) apart, on TOPIC/foreign; false: '
                      'record every publisher\'s messages on the topic itself')
        if declare_only:
            return
        if not out:
            raise ValueError('parameter output is required: the bag folder to create')
        self.failure = ''     # why recording stopped early (empty: it did not)
        context = yaml.safe_load(open(ctx_file)) if ctx_file else {}
        context = {str(k): str(v) for k, v in (context or {}).items()}
        ns = self.get_namespace()
        topics = [(c.resolve(t, ns), t.msgtype, t.qos) for t in c.ALL_TOPICS]
        self.bag = BagWriter(out, topics, context, flush).open()
        # who owns each rig topic: their messages are the record, the rest is kept apart
        self.pins = Pins(lambda t: [(e.node_namespace, e.node_name, bytes(e.endpoint_gid))
                                    for e in self.get_publishers_info_by_topic(t)])
        if pin:
            for t, (topic, _, _) in zip(c.ALL_TOPICS, topics):
                if t.name in c.OWNERS:
                    self.pins.pin(topic, ns, c.OWNERS[t.name])
        self.subs = {}
        for t, (topic, msgtype, _) in zip(c.ALL_TOPICS, topics):
            self.subs[t.name] = subscribe(self, msg_class(msgtype), t,
                                          self._cb(topic, t in c.RIG_TOPICS + (c.CLOCK,)),
                                          raw=True, name=topic, info=True,
                                          full_history=True)
        self.diag = Diagnostics(self)
        self.last_rx = time.monotonic()
        self.create_timer(1.0, self._report)
        self.get_logger().info(f'recording {len(topics)} topics to {out}')

    def _cb(self, topic: str, counted: bool):
        """``counted``: a topic with one writer in the graph, whose sequence numbers tell
        what the recorder never got (the rig's topics and /clock)."""
        pinned = topic in self.pins.owners

        def cb(data: bytes, info: dict) -> None:
            self.last_rx = time.monotonic()
            if self.failure:
                return
            send = int(info.get('source_timestamp') or 0) or None
            try:
                gid = info['publisher_gid']
                if pinned and not self.pins.accept(topic, gid):
                    node = self.pins.foreign[topic].get(gid, UNVERIFIED)   # named later
                    self.bag.write_foreign(topic, node, time.time_ns(), data, send)
                    return
                self.bag.write(topic, time.time_ns(), data, send,
                               (int(info.get('publication_sequence_number') or 0) or None)
                               if counted else None)
            except OSError as exc:
                self.fail(f'cannot write the bag ({exc.strerror or exc}); recording stopped')
        return cb

    def fail(self, reason: str) -> None:
        """Recording failed for ``reason``: logged and printed; the node stops
        taking samples and its process exits 5 (NodeExit.RECORDING_FAILED)."""
        self.failure = reason
        self.get_logger().error(reason)
        print(f'[FATAL] recorder: {reason}', flush=True)

    def _check_disk(self) -> None:
        try:
            free = shutil.disk_usage(self.bag.path).free
        except OSError:
            return
        if free < self.min_free and not self.failure:
            self.fail(f'disk nearly full: {free / 2**20:.1f} MiB free < min_free_mb '
                       f'{self.min_free / 2**20:g} at {self.bag.path}; the bag is closed with '
                       f'everything recorded so far; free space and run again')

    def _name_unverified(self) -> None:
        """Put the foreign messages counted as ``unverified`` (their publisher not yet
        named by discovery when they came) on the node discovery names now."""
        for topic, _, name, n in self.pins.settle():
            self.bag.rename_foreign(topic, UNVERIFIED, name, n)

    def close(self) -> None:
        """Name what can be named, then finalize the bag."""
        if self.pins.pending:
            self._name_unverified()
        self.bag.close()

    def rig_publishers(self) -> int:
        """How many publishers of the rig's per-sample topics (and /clock) are matched."""
        return sum(self.subs[t.name].get_publisher_count() for t in c.RIG_TOPICS + (c.CLOCK,))

    def _report(self) -> None:
        self._check_disk()
        if self.pins.pending:
            self._name_unverified()
        lost = sum(v or 0 for v in self.bag.sequence.lost.values())
        foreign = sum(n for by in self.bag.foreign.values() for n in by.values())
        self.diag.publish(WARN if lost or foreign else OK,
                          f'{sum(self.bag.counts.values())} messages',
                          lost=lost, foreign_messages=foreign,
                          **{_short(k): v for k, v in self.bag.counts.items()})


def _short(topic: str) -> str:
    """'/maglev/state' -> 'state', '/maglev/state/foreign' -> 'state/foreign'."""
    parts = topic.rsplit('/', 2)
    return '/'.join(parts[-2:]) if topic.endswith(FOREIGN_SUFFIX) else parts[-1]


class Drained:
    """After a stop request: True once what was sent has been taken. That is quiet for
    ``quiet_s`` with no rig publisher left (a Ctrl-C that reached every node at once: the
    others are still delivering their last messages), or quiet for ``long_quiet_s`` (a
    publisher that cannot leave: a killed node's endpoint lingers), or ``limit_s`` in all."""

    def __init__(self, node: RecorderNode, quiet_s: float = 0.3, long_quiet_s: float = 1.5,
                 limit_s: float = 5.0) -> None:
        self.node, self.quiet_s, self.long_quiet_s = node, quiet_s, long_quiet_s
        self.deadline = time.monotonic() + limit_s

    def __call__(self) -> bool:
        now = time.monotonic()
        quiet = now - self.node.last_rx
        return (bool(self.node.failure) or now > self.deadline or quiet > self.long_quiet_s
                or (quiet > self.quiet_s and self.node.rig_publishers() == 0))


def main(args=None) -> int:
    localhost_default()
    if wants_help(sys.argv[1:] if args is None else args):
        return print_help(lambda: RecorderNode(declare_only=True), args)
    die_with_parent()
    stop_request.install()
    before_joining()
    if (ended := pass_gate()) is not None:
        return ended
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    try:
        node = RecorderNode()
        report_matching(node)        # in a bring-up: the plant side waits for our side
        spin(node, stop=lambda: stop_request.asked() or bool(node.failure))
        if not node.failure:
            spin(node, stop=Drained(node))
    except ExternalShutdownException:
        pass
    except (ValueError, OSError, rclpy.exceptions.ParameterException) as exc:
        print(f'[FATAL] {exc}', flush=True)
        code = NodeExit.START_UP
    finally:
        leave_realtime()          # closing the bag and DDS teardown at normal priority
        if node is not None:
            try:
                node.close()
                node.get_logger().info(f'bag closed: {node.bag.counts}')
            except OSError as exc:
                node.fail(f'the bag could not be finalized ({exc.strerror or exc}); recover '
                           f'what was flushed with `maglev bag reindex {node.bag.path}`')
            if node.failure:
                code = NodeExit.RECORDING_FAILED
        with teardown.deadline(armed=node is not None and code == 0):   # the bag is closed
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    return code
