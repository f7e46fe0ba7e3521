"""The node's own status on /diagnostics (rclpy): one DiagnosticStatus per report, with its
process's CPU use (:mod:`.cpu`) and the endpoint pinning's counts when it rejected anything."""
from __future__ import annotations

import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from .. import contract
from .cpu import CpuUse
from .runtime import publisher
from .spinloop import hot_group_of

OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
                          DiagnosticStatus.STALE)


class Diagnostics:
    """Publishes one DiagnosticStatus for this node on /diagnostics."""

    def __init__(self, node: Node, hardware_id: str = 'maglev_rig') -> None:
        self.node = node
        self.name = node.get_fully_qualified_name().lstrip('/')
        self.hardware_id = hardware_id
        self.pub = publisher(node, DiagnosticArray, contract.DIAGNOSTICS)
        self._t_last = time.monotonic()
        self._n_last = 0
        self._cpu = CpuUse()

    def rate(self, count: int) -> float:
        """Wall-clock rate [Hz] of ``count`` since the previous call."""
        now = time.monotonic()
        r = (count - self._n_last) / max(now - self._t_last, 1e-9)
        self._t_last, self._n_last = now, count
        return r

    def publish(self, level: bytes, message: str, **values: Any) -> None:
        group = hot_group_of(self.node)
        pins = group.pins if group is not None else None
        if pins is not None and pins.unverified:
            pins.settle()
        if pins is not None and (pins.rejected or pins.unverified):   # endpoint pinning
            values['foreign_messages'] = sum(pins.rejected.values())
            values['foreign_from'] = pins.report()
            values['unverified_messages'] = pins.unverified
            if pins.rejected and level == OK:
                level = WARN
        st = DiagnosticStatus(level=level, name=self.name, message=message,
                              hardware_id=self.hardware_id,
                              values=[KeyValue(key=k, value=str(v)) for k, v in
                                      {**values, **self._cpu.report()}.items()])
        arr = DiagnosticArray()
        arr.header.stamp = self.node.get_clock().now().to_msg()
        arr.status = [st]
        self.pub.publish(arr)
