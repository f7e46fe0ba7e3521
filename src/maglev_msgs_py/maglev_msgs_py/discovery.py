"""Fast DDS discovery timing for the rig's processes (no rclpy).

Measured on this machine (Jazzy, Fast DDS 2.14, localhost-only range): a process that joins
five running ones had matched all of them after 3.2-3.6 s in 7 of 8 tries with Fast DDS's
defaults, because most of its peers learnt of it only from their next periodic announcement
(every 3 s). With :data:`PROFILE` (20 initial announcements 50 ms apart, then one every
0.5 s) it matched in 0.6-1.2 s in 8 of 8 (docs/benchmarks.md, "Eleventh session"). The
profile is a participant default: transports, the discovery range and QoS stay as rmw sets
them. A profile of the user's own (``FASTRTPS_DEFAULT_PROFILES_FILE`` already set) is kept.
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
