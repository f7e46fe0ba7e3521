"""`maglev_controller controller`: the zero-power state feedback on the estimate."""
from __future__ import annotations

from rclpy.node import Node
from sensor_msgs.msg import JointState

from maglev_msgs_py import contract as c
from maglev_msgs_py.convert import command_to_msg, state_from_msg
from maglev_msgs_py.runtime import OK, WARN, Diagnostics, accept, declare, publisher, run, subscribe
from maglev_msgs_py.types import Command
from maglev_plant.rig import load_rig

from .law import ZeroPowerLaw
from .loading import gains_for


class ControllerNode(Node):
    def __init__(self) -> None:
        super().__init__('controller', namespace=c.DEFAULT_NAMESPACE)
        rig = load_rig(declare(self, 'rig_file', '', 'rig parameter file (empty: default)') or None)
        gains = gains_for(rig, declare(self, 'gains_file', '', 'gains file from `maglev design`'
                                       ' (empty: design at start-up)'),
                          declare(self, 'poles_file', '', 'pole set for a start-up design'))
        self.core = ZeroPowerLaw(gains)
        self.pub = publisher(self, JointState, c.COMMAND)
        subscribe(self, JointState, c.STATE, self._on_state)
        self.diag = Diagnostics(self)
        self.last_stamp = -1
        self.last_msg: JointState | None = None
        self.count = self.rejected = self.duplicates = 0
        self.get_logger().info(f'controller: gains for rig {gains.rig_name!r} at '
                               f'{gains.rate_hz:g} Hz, limit +-{gains.dv_limit:g} V')

    def _on_state(self, msg: JointState) -> None:
        s = accept(self, state_from_msg, msg, 'state')
        if s is None:
            return
        if s.stamp_ns <= self.last_stamp:
            self.duplicates += 1
            if s.stamp_ns == self.last_stamp and self.last_msg is not None:
                self.pub.publish(self.last_msg)
            return
        self.last_stamp = s.stamp_ns
        u = self.core.update(s.z)
        self.last_msg = command_to_msg(Command(s.stamp_ns, u))
        self.pub.publish(self.last_msg)
        self.count += 1
        if self.count % 1000 == 0:
            self.diag.publish(WARN if self.core.saturated or self.rejected else OK,
                              'saturated' if self.core.saturated else 'running',
                              commands=self.count, rate_hz=f'{self.diag.rate(self.count):.1f}',
                              saturated_samples=self.core.saturated_count,
                              rejected_messages=self.rejected, duplicates=self.duplicates)


def main(args=None) -> int:
    return run(ControllerNode, args)
