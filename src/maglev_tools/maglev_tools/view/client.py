"""A small client of the Foxglove WebSocket protocol (subprotocol ``foxglove.sdk.v1``, as
the foxglove-sdk server speaks it), for the viewer's tests and `make bench`'s row with a
client connected (imports no ROS): it reads the server's
``serverInfo`` and ``advertise``, subscribes to channels and decodes the binary
``messageData`` frames (opcode 1, subscription id u32, log time u64, payload), JSON
payloads as dicts and CDR ones with rosbags."""
from __future__ import annotations

import json
import struct
import time
from dataclasses import dataclass, field
from typing import Any

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOL = 'foxglove.sdk.v1'
MESSAGE_DATA = 0x01


@dataclass
class Message:
    topic: str
    log_ns: int
    data: Any           # dict (json) or a rosbags message (cdr)


@dataclass
class FoxgloveClient:
    url: str
    timeout: float = 10.0
    channels: dict[int, dict] = field(default_factory=dict)    # channel id -> advertisement
    server_info: dict = field(default_factory=dict)

    def __enter__(self) -> FoxgloveClient:
        self._conn = connect(self.url, subprotocols=[SUBPROTOCOL], open_timeout=self.timeout)
        self.ws = self._conn.__enter__()
        self._subs: dict[int, dict] = {}
        deadline = time.monotonic() + self.timeout
        while not (self.server_info and self.channels) and time.monotonic() < deadline:
            self._handle(self.ws.recv(timeout=max(0.01, deadline - time.monotonic())))
        return self

    def __exit__(self, *exc) -> None:
        self._conn.__exit__(*exc)

    def abort(self) -> None:
        """Drop the connection without a closing handshake (a client that vanishes)."""
        self.ws.socket.close()

    def by_topic(self) -> dict[str, dict]:
        return {c['topic']: c for c in self.channels.values()}

    def subscribe(self, topics: list[str]) -> None:
        chans = self.by_topic()
        subs = [{'id': i, 'channelId': chans[t]['id']} for i, t in enumerate(topics,
                                                                              len(self._subs))]
        self._subs.update({s['id']: chans[t] for s, t in zip(subs, topics)})
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))

    def messages(self, until, timeout: float) -> list[Message]:
        """Messages received until ``until(messages)`` is true, the server closes, or
        ``timeout`` [s] passes."""
        out: list[Message] = []
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not until(out):
            try:
                frame = self.ws.recv(timeout=max(0.01, deadline - time.monotonic()))
            except TimeoutError:
                break
            except ConnectionClosed:
                break
            m = self._handle(frame)
            if m is not None:
                out.append(m)
        return out

    def _handle(self, frame) -> Message | None:
        if isinstance(frame, str):
            doc = json.loads(frame)
            if doc.get('op') == 'serverInfo':
                self.server_info = doc
            elif doc.get('op') == 'advertise':
                self.channels.update({c['id']: c for c in doc['channels']})
            return None
        if frame[0] != MESSAGE_DATA:
            return None
        sub, log_ns = struct.unpack_from('<IQ', frame, 1)
        chan = self._subs[sub]
        payload = bytes(frame[13:])
        return Message(chan['topic'], log_ns, decode(chan, payload))


def decode(chan: dict, payload: bytes) -> Any:
    if chan['encoding'] == 'json':
        return json.loads(payload)
    assert chan['encoding'] == 'cdr' and chan['schemaEncoding'] == 'ros2msg', chan
    from maglev_tools.bag.columns import STORE
    return STORE.deserialize_cdr(payload, chan['schemaName'])
