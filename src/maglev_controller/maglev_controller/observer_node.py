"""`maglev_controller observer`: measurements in, 8-state estimate (and innovation) out."""
from __future__ import annotations

from rclpy.node import Node
from sensor_msgs.msg import JointState

from maglev_msgs_py import contract as c
from maglev_msgs_py.convert import innovation_to_msg, measurement_from_msg, state_to_msg
from maglev_msgs_py.runtime import OK, WARN, Diagnostics, accept, declare, publisher, run, subscribe
from maglev_msgs_py.types import Innovation, StateEstimate
from maglev_plant.rig import load_rig

from .loading import gains_for
from .observer import StateObserver


class ObserverNode(Node):
    def __init__(self) -> None:
        super().__init__('observer', namespace=c.DEFAULT_NAMESPACE)
        rig = load_rig(declare(self, 'rig_file', '', 'rig parameter file (empty: default)') or None)
        gains = gains_for(rig, declare(self, 'gains_file', '', 'gains file from `maglev design`'
                                       ' (empty: design at start-up)'),
                          declare(self, 'poles_file', '', 'pole set for a start-up design'))
        self.core = StateObserver(gains)
        self.period_ns = int(round(gains.period * 1e9))
        self.pub_state = publisher(self, JointState, c.STATE)
        self.pub_innov = publisher(self, JointState, c.INNOVATION)
        subscribe(self, JointState, c.MEASUREMENT, self._on_measurement)
        self.diag = Diagnostics(self)
        self.last_stamp = -1
        self.last_msgs: tuple | None = None
        self.count = self.rejected = self.duplicates = self.gaps = 0
        self.get_logger().info(f'observer: gains for rig {gains.rig_name!r} at '
                               f'{gains.rate_hz:g} Hz')

    def _on_measurement(self, msg: JointState) -> None:
        m = accept(self, measurement_from_msg, msg, 'measurement')
        if m is None:        # keep the last valid estimate; counted
            return
        if m.stamp_ns <= self.last_stamp:
            self.duplicates += 1
            if m.stamp_ns == self.last_stamp and self.last_msgs:   # a resend: answer again
                for pub, out in zip((self.pub_state, self.pub_innov), self.last_msgs):
                    pub.publish(out)
            return
        if self.last_stamp >= 0 and m.stamp_ns - self.last_stamp > 1.5 * self.period_ns:
            self.gaps += 1
        self.last_stamp = m.stamp_ns
        z, innov = self.core.update(m.vector())
        self.last_msgs = (state_to_msg(StateEstimate(m.stamp_ns, z)),
                          innovation_to_msg(Innovation(m.stamp_ns, innov)))
        self.pub_state.publish(self.last_msgs[0])
        self.pub_innov.publish(self.last_msgs[1])
        self.count += 1
        if self.count % 1000 == 0:
            self.diag.publish(WARN if self.rejected or self.gaps else OK, 'running',
                              estimates=self.count, rate_hz=f'{self.diag.rate(self.count):.1f}',
                              rejected_messages=self.rejected, duplicates=self.duplicates,
                              sample_gaps=self.gaps)


def main(args=None) -> int:
    return run(ObserverNode, args)
