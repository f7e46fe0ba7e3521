"""Fast DDS discovery timing for the rig's processes (no rclpy).

Measured on this machine (Jazzy, Fast DDS 2.14, localhost-only range): a process that joins
five running ones had matched all of them after 3.2-3.6 s in 7 of 8 tries with Fast DDS's
defaults, because most of its peers learnt of it only from their next periodic announcement
(every 3 s). With :data:`PROFILE` (20 initial announcements 50 ms apart, then one every
0.5 s) it matched in 0.6-1.2 s in 8 of 8 (docs/benchmarks.md, "Eleventh session"). The
profile is a participant default: transports, the discovery range and QoS stay as rmw sets
them. A profile of the user's own (``FASTRTPS_DEFAULT_PROFILES_FILE`` already set) is kept.

Fast DDS computes its UDP ports from the domain id (RTPS: 7400 + 250·domain + a few
offsets + 2·participant id); a socket of ours on one of them receives other processes'
discovery datagrams. :func:`free_udp_port` gives ports clear of every domain's.
"""
from __future__ import annotations

import os
from pathlib import Path

PROFILE = Path(__file__).with_name('fastdds_discovery.xml')
ENV = 'FASTRTPS_DEFAULT_PROFILES_FILE'       # Fast DDS 2.x (3.x reads FASTDDS_…)


def profile_env(base: dict[str, str] | None = None) -> dict[str, str]:
    """``{ENV: PROFILE}`` for a node's environment, or nothing if ``base`` (default: ours)
    has a profile file already or uses another middleware than Fast DDS."""
    base = os.environ if base is None else base
    rmw = base.get('RMW_IMPLEMENTATION', '') or 'rmw_fastrtps_cpp'
    if base.get(ENV) or not rmw.startswith('rmw_fastrtps'):
        return {}
    return {ENV: str(PROFILE)}


DDS_PORT_BASE, DDS_DOMAIN_GAIN = 7400, 250       # RTPS's PB and DG, Fast DDS's defaults
DDS_PORTS_PER_DOMAIN = 60    # offsets 0, 1, 10, 11 + 2·participant id: 24 participants
MAX_DOMAIN_ID = 232


def dds_port(port: int) -> bool:
    """True if Fast DDS may use ``port`` for some domain (0-232) on this host."""
    off = port - DDS_PORT_BASE
    return 0 <= off < DDS_DOMAIN_GAIN * (MAX_DOMAIN_ID + 1) \
        and off % DDS_DOMAIN_GAIN < DDS_PORTS_PER_DOMAIN


def free_udp_port(host: str = '127.0.0.1', avoid=()) -> int:
    """A UDP port on ``host`` free right now (the system's choice), none of any domain's
    DDS ports and not in ``avoid`` (OSError after 200 tries)."""
    import socket
    for _ in range(200):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind((host, 0))
            port = s.getsockname()[1]
        if not dds_port(port) and port not in avoid:
            return port
    raise OSError(f'no free UDP port on {host} clear of the DDS ports after 200 tries')
