"""`maglev_controller observer`: measurements in, 8-state estimate (and innovation) out."""
from __future__ import annotations

from rclpy.node import Node
from sensor_msgs.msg import JointState

from maglev_msgs_py import contract as c
from maglev_msgs_py.convert import (
    innovation_to_wire,
    measurement_from_wire,
    sensor_status_to_msg,
    state_to_wire,
)
from maglev_msgs_py.node.diagnostics import ERROR, OK, WARN, Diagnostics
from maglev_msgs_py.node.params import Tunable, declare, tunable
from maglev_msgs_py.node.runtime import accept, publisher, refuse, run, subscribe
from maglev_msgs_py.stamps import AheadLimit
from maglev_msgs_py.types import Innovation, SensorStatus, StateEstimate
from maglev_plant import jit
from maglev_plant.rig import load_rig

from .loading import gains_for
from .observer import StateObserver
from .sensor_check import SensorLimits, SensorMonitor


class ObserverNode(Node):
    def __init__(self) -> None:
        super().__init__('observer', namespace=c.DEFAULT_NAMESPACE)
        rig = load_rig(declare(self, 'rig_file', '', 'rig parameter file (empty: default)') or None)
        gains = gains_for(rig, declare(self, 'gains_file', '', 'gains file from `maglev design`'
                                       ' (empty: design at start-up)'),
                          declare(self, 'poles_file', '', 'pole set for a start-up design'))
        d = SensorLimits.for_rig(rig)
        live = {'read_only': False}          # the sensor gates can be tuned while running
        limits = SensorLimits(
            declare(self, 'max_abs_position', d.max_abs_position, 'a position reading beyond '
                    'this [m] is implausible (default 1.5 x the stops)', lo=1e-6, hi=1.0,
                    **live),
            declare(self, 'innovation_gate', d.innovation_gate, 'a reading further than this '
                    'from the prediction [m] is an outlier', lo=1e-7, hi=1.0, **live),
            declare(self, 'frozen_samples', d.frozen_samples, 'identical readings in a row that '
                    'mean a stuck sensor (0: off)', lo=0, hi=100000, **live),
            declare(self, 'coast_limit', d.coast_limit, 'invalid samples (of the last 2x) '
                    'after which the sensor fault is declared', lo=1, hi=100000,
                    why='it sizes the validity window'),
            declare(self, 'contact_position', d.contact_position, 'beyond this [m] the '
                    'platform is at a stop: no outlier gate (default 0.9 x the stops)',
                    lo=0.0, hi=1.0, **live),
            declare(self, 'missing_limit', d.missing_limit, 'measurement samples missing in a '
                    'row that declare the sensor fault (default: longer than the command '
                    'horizon, so a stall the loop rides through is no sensor fault)',
                    lo=1, hi=100000, **live))
        self.core = StateObserver(gains, limits)
        tunable(self, {n: Tunable(lambda v: None,
                                  lambda v, n=n: self.core.monitor.set_limit(n, v))
                       for n in SensorMonitor.LIVE})
        self.period_ns = int(round(gains.period * 1e9))
        self.pub_state = publisher(self, JointState, c.STATE)
        self.pub_innov = publisher(self, JointState, c.INNOVATION)
        self.pub_status = publisher(self, JointState, c.SENSOR_STATUS)
        self._status_set = False
        subscribe(self, JointState, c.MEASUREMENT, self._on_measurements, raw=True,
                  batch=True)
        self.diag = Diagnostics(self)
        self.last_stamp = -1
        self.ahead = AheadLimit(self.period_ns, int(c.MAX_AHEAD_S * 1e9))
        self.last_msgs: tuple | None = None
        self.count = self.rejected = self.duplicates = self.gaps = self.skipped_stale = 0
        self.get_logger().info(f'observer: gains for rig {gains.rig_name!r} at '
                               f'{gains.rate_hz:g} Hz')

    def _on_measurements(self, raws: list[bytes]) -> None:
        """Every queued measurement is checked and used, in order; after a stall (a
        backlog) only the estimate of the newest is published (the older ones:
        ``skipped_stale``), so the controller answers the newest sample only."""
        valid = [m for m in (accept(self, measurement_from_wire, raw, 'measurement')
                             for raw in raws) if m is not None]
        for i, m in enumerate(valid):    # none valid: keep the last valid estimate; counted
            self._on_measurement(m, publish=i == len(valid) - 1)
        self.skipped_stale += max(0, len(valid) - 1)

    def _on_measurement(self, m, publish: bool = True) -> None:
        if not self.ahead.ok(self.last_stamp, m.stamp_ns):
            refuse(self, 'measurement', f'stamp {m.stamp_ns} ns is more than {c.MAX_AHEAD_S:g} s '
                   f'ahead of the last ({self.last_stamp} ns), or negative')
            return
        if m.stamp_ns <= self.last_stamp:
            self.duplicates += 1
            if m.stamp_ns == self.last_stamp and self.last_msgs:   # a resend: answer again
                for pub, out in zip((self.pub_state, self.pub_innov), self.last_msgs):
                    pub.publish(out)
            return
        if self.last_stamp >= 0 and m.stamp_ns - self.last_stamp > 1.5 * self.period_ns:
            self.gaps += 1      # samples that never came: predicted through
            self.core.coast(int(round((m.stamp_ns - self.last_stamp) / self.period_ns)) - 1)
        self.last_stamp = m.stamp_ns
        was_fault = self.core.monitor.fault
        z, innov = self.core.update(m.vector())
        self._status(m.stamp_ns, was_fault)
        self.last_msgs = (state_to_wire(StateEstimate(m.stamp_ns, z)),
                          innovation_to_wire(Innovation(m.stamp_ns, innov)))
        if publish:
            self.pub_state.publish(self.last_msgs[0])
            self.pub_innov.publish(self.last_msgs[1])
        self.count += 1
        if self.count % 1000 == 0:
            self._diag()

    def _status(self, stamp_ns: int, was_fault: bool) -> None:
        """sensor_status while anything is wrong, once when all is clear again."""
        mon = self.core.monitor
        bad = bool(mon.fault or not self.core.valid.all())
        if bad or self._status_set:
            self.pub_status.publish(sensor_status_to_msg(
                SensorStatus(stamp_ns, ~self.core.valid, mon.fault)))
        self._status_set = bad
        if mon.fault and not was_fault:
            self.get_logger().error(f'sensor fault declared: {mon.reason}')
            self._diag()

    def _diag(self) -> None:
        mon = self.core.monitor
        level = ERROR if mon.fault else WARN if (self.rejected or self.gaps or
                                                 mon.invalid_total.any()) else OK
        self.diag.publish(level, f'sensor fault: {mon.reason}' if mon.fault else 'running',
                          estimates=self.count, rate_hz=f'{self.diag.rate(self.count):.1f}',
                          rejected_messages=self.rejected, duplicates=self.duplicates,
                          sample_gaps=self.gaps, skipped_stale=self.skipped_stale,
                          reacquired=self.core.reacquired, invalid_y_a=int(mon.invalid_total[0]),
                          invalid_y_b=int(mon.invalid_total[1]),
                          missing_samples=mon.missing_total, sensor_fault=mon.fault)


def main(args=None) -> int:
    return run(ObserverNode, args, warm=jit.warm)     # its kernels run in its constructor
