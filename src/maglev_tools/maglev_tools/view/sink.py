"""Where the viewer's records go, with the official foxglove-sdk: a Foxglove WebSocket
server (live) or an MCAP file (a replayed bag). One set of channels per namespace in a
context of its own, so a test or a replay never mixes with another viewer in the process."""
from __future__ import annotations

import json
from pathlib import Path

import foxglove

from maglev_msgs_py import contract as c
from maglev_tools.view.address import DEFAULT_HOST, DEFAULT_PORT, ViewAddressError
from maglev_tools.view.channels import PASS_THROUGH, VIEW_CHANNELS, PassThrough, ros2_schema
from maglev_tools.view.model import Record


class ViewChannels:
    """The viewer's Foxglove channels of one namespace, in their own context: the rig
    topics ``passed`` (default: every pass-through topic) and the viewer's own."""

    def __init__(self, namespace: str = c.DEFAULT_NAMESPACE,
                 passed: tuple[PassThrough, ...] = PASS_THROUGH) -> None:
        self.context = foxglove.Context()
        self.channels: dict[str, foxglove.Channel] = {}
        for p in passed:
            schema = foxglove.Schema(name=p.topic.msgtype, encoding='ros2msg',
                                     data=ros2_schema(p.topic.msgtype).encode())
            self._add(p.name(namespace), schema, 'cdr', p.topic.description)
        for ch in VIEW_CHANNELS:
            schema = foxglove.Schema(name=ch.schema_name, encoding='jsonschema',
                                     data=json.dumps(ch.json_schema()).encode())
            self._add(ch.resolved(namespace), schema, 'json', ch.description)

    def _add(self, topic: str, schema, encoding: str, description: str) -> None:
        self.channels[topic] = foxglove.Channel(topic, schema=schema, message_encoding=encoding,
                                                context=self.context,
                                                metadata={'description': description})

    def log(self, records: list[Record]) -> None:
        for r in records:
            data = r.data if isinstance(r.data, bytes) else json.dumps(r.data).encode()
            self.channels[r.channel].log(data, log_time=r.log_ns)

    def serve(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
              name: str = 'maglev rig') -> foxglove.WebSocketServer:
        """A Foxglove WebSocket server of these channels on ``host:port`` (0: a free port;
        the server's ``port`` says which). ViewAddressError if it cannot listen there."""
        try:
            return foxglove.start_server(name=name, host=host, port=port,
                                         context=self.context)
        except Exception as exc:      # the SDK raises its own error type for a busy port
            raise ViewAddressError(f'cannot serve the viewer on {host}:{port} ({exc}); '
                                   f'choose another port, e.g. {host}:0 for any free one') \
                from None

    def record(self, path: str | Path, overwrite: bool = False):
        """An MCAP file writer of these channels (close it to finish the file)."""
        return foxglove.open_mcap(str(path), allow_overwrite=overwrite, context=self.context)
