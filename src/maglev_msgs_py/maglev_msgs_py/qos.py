"""rclpy QoS profiles built from the contract's QoS specs."""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .contract import QosSpec, Topic


def profile(spec: QosSpec | Topic, reader: bool = False) -> QoSProfile:
    """The profile of a writer, or with ``reader`` of a loop node's reader (its
    ``reader_depth`` where the spec has one)."""
    spec = spec.qos if isinstance(spec, Topic) else spec
    depth = spec.reader_depth if reader and spec.reader_depth else spec.depth
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if spec.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if spec.transient_local
                    else DurabilityPolicy.VOLATILE))
