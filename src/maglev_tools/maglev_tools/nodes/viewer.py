"""`maglev_tools viewer`: serves the rig live to Foxglove over its WebSocket protocol.

It watches the rig's topics with best-effort readers (``contract.WATCHER_QOS``: a viewer
that lags or stops never makes a writer re-send), at normal priority in its own process,
and passes them on decimated to ``rate_hz`` with the viewer's own channels beside them
(maglev_tools.view). It binds to 127.0.0.1 unless ``host`` says otherwise.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import yaml
from rclpy.node import Node

from maglev_msgs_py import contract as c
from maglev_msgs_py.node.diagnostics import OK, WARN, Diagnostics
from maglev_msgs_py.node.params import declare, wants_help
from maglev_msgs_py.node.runtime import msg_class, print_help, run, subscribe
from maglev_plant.rig import load_rig
from maglev_tools.view.address import DEFAULT_HOST, DEFAULT_PORT, is_loopback
from maglev_tools.view.channels import pass_through
from maglev_tools.view.model import ViewModel
from maglev_tools.view.sink import ViewChannels


class ViewerNode(Node):
    def __init__(self, declare_only: bool = False) -> None:
        """``declare_only``: declare the parameters and stop (``--help``: no server)."""
        super().__init__('viewer', namespace=c.DEFAULT_NAMESPACE)
        rig = load_rig(declare(self, 'rig_file', '', 'rig parameter file (empty: default)')
                       or None)
        gains_file = declare(self, 'gains_file', '', 'gains file: its command limit '
                             '(empty: the rig\'s)')
        ctx_file = declare(self, 'context_file', '', 'YAML of the run context to show')
        host = declare(self, 'host', DEFAULT_HOST, 'address to listen on (127.0.0.1: this '
                       'machine only; README: what another address exposes)')
        port = declare(self, 'port', DEFAULT_PORT, 'WebSocket port (0: any free one)',
                       lo=0, hi=65535)
        rate = declare(self, 'rate_hz', 50.0, 'per-sample topics are served at this rate '
                       'of sample time [Hz]', lo=1.0, hi=1000.0)
        self.server = None
        self.address_file = declare(self, 'address_file', '', 'file to write the server\'s '
                                    'ws:// address to once it listens')
        if declare_only:
            return
        dv_limit = None
        if gains_file:
            from maglev_controller.gains import load_gains
            dv_limit = load_gains(gains_file, rig).dv_limit
        context = yaml.safe_load(open(ctx_file)) if ctx_file else {}
        context = {str(k): str(v) for k, v in (context or {}).items()
                   if k not in ('rig', 'scenario', 'gains')}     # names, not whole files
        passed = pass_through(context.get('plant'))     # no truth from the hardware
        self.model = ViewModel(rig, rate, self.get_namespace(), dv_limit, context, passed)
        self.channels = ViewChannels(self.get_namespace(), passed)
        self.server = self.channels.serve(host, port)
        self.url = f'ws://{host}:{self.server.port}'
        if self.address_file:
            Path(self.address_file).write_text(self.url + '\n')
        for p in passed:
            subscribe(self, msg_class(p.topic.msgtype), p.topic, self._cb(p.topic.name),
                      raw=True, qos=c.WATCHER_QOS)
        self.diag = Diagnostics(self)
        self.create_timer(1.0, self._report)
        exposed = '' if is_loopback(host) else ' (not loopback: reachable from the network)'
        self.get_logger().info(f'serving the rig to Foxglove at {self.url}{exposed}')

    def _cb(self, key: str):
        def cb(raw: bytes) -> None:
            self.channels.log(self.model.take(key, raw, time.time_ns()))
        return cb

    def _report(self) -> None:
        self.channels.log([self.model.context(time.time_ns())])
        m = self.model
        self.diag.publish(WARN if m.undecodable else OK, f'serving {self.url}',
                          messages_taken=m.taken, records_sent=m.sent,
                          undecodable=m.undecodable, rate_hz=f'{m.rate_hz:g}')

    def destroy_node(self) -> None:
        if self.server is not None:
            self.server.stop()
        super().destroy_node()


def main(args=None) -> int:
    if wants_help(sys.argv[1:] if args is None else args):
        return print_help(lambda: ViewerNode(declare_only=True), args)
    return run(ViewerNode, args)
