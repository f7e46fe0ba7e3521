"""The hardware driver's UDP link to the I/O board (no ROS): addresses and the handshake
of ``configure`` (docs/io-protocol.md, "Rules")."""
from __future__ import annotations

import select
import socket
import time
from collections.abc import Callable

from .protocol import ProtocolError, decode_measurement


def parse_address(text: str, what: str) -> tuple[str, int]:
    """``HOST:PORT`` -> (IPv4 address, port); ValueError naming ``what`` and the fix."""
    host, _, port = text.rpartition(':')
    try:
        return socket.gethostbyname(host or '127.0.0.1'), int(port)
    except (OSError, ValueError):
        raise ValueError(f'{what} = {text!r}: write HOST:PORT, e.g. 127.0.0.1:47800') from None


def handshake(sock: socket.socket, board: tuple[str, int], timeout: float,
              reject: Callable[[str], None]) -> bool:
    """True once a valid measurement frame from ``board`` is queued on ``sock`` (left
    there: it is the first sample) within ``timeout`` [s]; other datagrams meanwhile are
    dropped and passed to ``reject`` by kind (``foreign_sender`` or the protocol's)."""
    deadline = time.monotonic() + timeout
    while (left := deadline - time.monotonic()) > 0:
        if not select.select([sock], [], [], left)[0]:
            continue
        data, src = sock.recvfrom(4096, socket.MSG_PEEK)
        if src == board:
            try:
                decode_measurement(data)
                return True
            except ProtocolError as exc:
                reject(exc.kind)
        else:
            reject('foreign_sender')
        sock.recvfrom(4096)                 # drop what is not the board's frame
    return False
