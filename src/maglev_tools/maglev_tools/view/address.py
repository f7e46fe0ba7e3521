"""The live viewer's address (HOST:PORT), read and checked (no ROS, nothing heavy: the
run options check it before anything starts)."""
from __future__ import annotations

import ipaddress

DEFAULT_HOST = '127.0.0.1'
DEFAULT_PORT = 8765            # Foxglove's usual WebSocket port


class ViewAddressError(ValueError):
    """A viewer address that cannot be served (names the value and the fix)."""


def parse_address(text: str) -> tuple[str, int]:
    """``'HOST:PORT'`` (or ``':PORT'``, ``'PORT'``) -> (host, port); port 0: any free one."""
    host, _, port = text.rpartition(':') if ':' in text else ('', '', text)
    host = host.strip('[]') or DEFAULT_HOST
    try:
        ipaddress.ip_address(host)
        number = int(port)
    except ValueError:
        raise ViewAddressError(f'view address {text!r}: write HOST:PORT with an IP address, '
                               f'e.g. {DEFAULT_HOST}:{DEFAULT_PORT}') from None
    if not 0 <= number <= 65535:
        raise ViewAddressError(f'view address {text!r}: port {number} is not 0-65535')
    return host, number


def is_loopback(host: str) -> bool:
    return ipaddress.ip_address(host).is_loopback
