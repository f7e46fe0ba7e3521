"""`maglev_controller controller`: the zero-power state feedback on the estimate."""
from __future__ import annotations

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from maglev_msgs_py import contract as c
from maglev_msgs_py.convert import (
    command_horizon_to_wire,
    command_to_wire,
    probe_to_wire,
    sensor_status_from_msg,
    state_from_wire,
)
from maglev_msgs_py.node.diagnostics import ERROR, OK, WARN, Diagnostics
from maglev_msgs_py.node.params import Tunable, declare, tunable
from maglev_msgs_py.node.runtime import accept, publisher, refuse, run, subscribe
from maglev_msgs_py.stamps import AheadLimit
from maglev_msgs_py.types import Command, CommandHorizon
from maglev_plant import jit
from maglev_plant.rig import load_rig

from .horizon import DEFAULT_SAMPLES, CommandPredictor
from .law import ZeroPowerLaw
from .loading import gains_for
from .probe import AXES_CHOICES, FREQUENCIES, PERIOD_S, Probe


class ControllerNode(Node):
    def __init__(self) -> None:
        super().__init__('controller', namespace=c.DEFAULT_NAMESPACE)
        rig = load_rig(declare(self, 'rig_file', '', 'rig parameter file (empty: default)',
                               why='every node of the run uses the same rig') or None)
        self.rig = rig
        gains = gains_for(rig, declare(self, 'gains_file', '', 'gains file from `maglev design`'
                                       ' (empty: design at start-up); live: another file of '
                                       'this rig and rate takes over without a bump',
                                       read_only=False),
                          declare(self, 'poles_file', '', 'pole set for a start-up design'))
        alarm = declare(self, 'saturation_alarm', 0.1, 'saturation lasting this long [s] is '
                        'reported as an error (live)', lo=1e-3, hi=3600.0, read_only=False)
        self.horizon = declare(self, 'horizon_samples', DEFAULT_SAMPLES, 'length of the '
                               'command horizon sent with each command [samples] (0: off); '
                               'the plant side applies it while fresh commands are missing '
                               '(docs/design.md, "Command horizon")', lo=0, hi=5000,
                               why='the plant side\'s watchdog is sized with it')
        self.core = ZeroPowerLaw(gains, int(round(alarm * gains.rate_hz)))
        self.probe = _declare_probe(self, gains)
        self.predictor = CommandPredictor(rig, gains, self.horizon)
        self.last_z = None                # the newest estimate answered (a gains switch)
        self._next_gains = None
        tunable(self, {'gains_file': Tunable(self._check_gains, self._switch_gains),
                       'saturation_alarm': Tunable(lambda v: None, self._set_alarm)})
        self.period_ns = int(round(gains.period * 1e9))
        self._horizon_ns = self.predictor.offsets * self.period_ns
        self._horizon_ns.flags.writeable = False     # one array: its wire layout by identity
        self._expected = np.empty((len(self._horizon_ns), 4))   # the horizon's, reused
        self.pub = publisher(self, JointState, c.COMMAND)
        self.pub_horizon = publisher(self, JointTrajectory, c.COMMAND_HORIZON)
        self.pub_probe = publisher(self, JointState, c.PROBE)
        self.last_probe: bytes | None = None
        subscribe(self, JointState, c.STATE, self._on_states, raw=True, batch=True)
        subscribe(self, JointState, c.SENSOR_STATUS, self._on_status)
        self.fault_reason = ''
        self.diag = Diagnostics(self)
        self.last_stamp = -1
        self.ahead = AheadLimit(int(round(gains.period * 1e9)), int(c.MAX_AHEAD_S * 1e9))
        self.last_msg: bytes | None = None
        self.last_horizon: bytes | None = None
        self.count = self.rejected = self.duplicates = self.skipped_stale = 0
        self.get_logger().info(f'controller: gains for rig {gains.rig_name!r} at '
                               f'{gains.rate_hz:g} Hz, limit +-{gains.dv_limit:g} V')
        if self.probe is not None:
            self.get_logger().info(self.probe.describe(gains.period))

    def _check_gains(self, path) -> str | None:
        """Load the new gains (kept for :meth:`_switch_gains`), or say why not."""
        if not path:
            return 'give a gains file (a start-up design cannot be switched to)'
        try:
            g = gains_for(self.rig, str(path))
        except (ValueError, OSError) as exc:
            return str(exc)
        if g.rate_hz != self.core.g.rate_hz:
            return f'designed for {g.rate_hz:g} Hz; the loop runs at {self.core.g.rate_hz:g} Hz'
        self._next_gains = g
        return None

    def _switch_gains(self, path) -> None:
        g = self._next_gains
        self.core.switch(g, self.last_z if self.last_z is not None else np.zeros(8))
        self.predictor = CommandPredictor(self.rig, g, self.horizon)
        self._diag()

    def _set_alarm(self, seconds) -> None:
        self.core.alarm_samples = max(1, int(round(float(seconds) * self.core.g.rate_hz)))

    def _on_states(self, raws: list[bytes]) -> None:
        """Every queued state is checked; after a stall only the newest valid one is
        answered (``skipped_stale``): answers to older samples would be stale."""
        valid = [s for s in (accept(self, state_from_wire, raw, 'state') for raw in raws)
                 if s is not None and self._in_window(s)]
        if valid:
            self.skipped_stale += len(valid) - 1
            self._on_state(valid[-1])

    def _in_window(self, s) -> bool:
        """False (refused, counted) for a stamp far ahead of the newest, or negative."""
        if self.ahead.ok(self.last_stamp, s.stamp_ns):
            return True
        refuse(self, 'state', f'stamp {s.stamp_ns} ns is more than {c.MAX_AHEAD_S:g} s ahead '
               f'of the last ({self.last_stamp} ns), or negative')
        return False

    def _on_state(self, s) -> None:
        if s.stamp_ns <= self.last_stamp:
            self.duplicates += 1
            if s.stamp_ns == self.last_stamp and self.last_msg is not None:
                self.pub.publish(self.last_msg)
                self.pub_horizon.publish(self.last_horizon)
                if self.last_probe is not None:
                    self.pub_probe.publish(self.last_probe)
            return
        self.last_stamp = s.stamp_ns
        alarms = self.core.alarms
        applied = self.core.d
        u = own = self.core.update(s.z)
        if self.probe is not None:
            k = (s.stamp_ns + self.period_ns // 2) // self.period_ns
            if k >= self.probe.start:
                u = self.core.add_probe(self.probe.at(k))
        self.last_z = s.z
        if self.core.alarms != alarms:
            self.get_logger().error(f'actuator saturated for {self.core.alarm_samples} samples '
                                    f'(saturation_alarm) at stamp {s.stamp_ns} ns')
            self._diag()
        self.last_msg = command_to_wire(Command(s.stamp_ns, u))
        self.pub.publish(self.last_msg)          # the command first: the plant waits for it
        if u is not own:                         # what the probe added, within the limit
            self.last_probe = probe_to_wire(Command(s.stamp_ns, u - own))
            self.pub_probe.publish(self.last_probe)
        self.predictor.observe(s.z)
        expected = self._expected                 # what the plant side compares (encoded now)
        dv = self.predictor.predict(s.z, applied, self.core, expected)
        self.last_horizon = command_horizon_to_wire(CommandHorizon(
            s.stamp_ns, self._horizon_ns, dv,
            expected if np.isfinite(expected).all() else None))   # NaN: the safe state
        self.pub_horizon.publish(self.last_horizon)
        self.count += 1
        if self.count % 1000 == 0:
            self._diag()

    def _on_status(self, msg: JointState) -> None:
        st = accept(self, sensor_status_from_msg, msg, 'sensor_status')
        if st is None or not st.fault or self.core.safe:
            return
        self.core.enter_safe_state()     # latched: zero voltage from now on
        self.fault_reason = f'observer declared a sensor fault at stamp {st.stamp_ns} ns'
        self.get_logger().error(f'{self.fault_reason}: safe state, zero voltage (latched)')
        self._diag()

    def _diag(self) -> None:
        core = self.core
        level = ERROR if core.safe or core.alarm else WARN if (
            core.saturated or self.rejected) else OK
        message = ('safe state: ' + self.fault_reason if core.safe else
                   'saturation alarm' if core.alarm else
                   'saturated' if core.saturated else 'running')
        self.diag.publish(level, message, commands=self.count,
                          rate_hz=f'{self.diag.rate(self.count):.1f}',
                          saturated_samples=core.saturated_count, saturation_alarms=core.alarms,
                          safe_state=core.safe, rejected_messages=self.rejected,
                          horizon_samples=self.predictor.samples,
                          load_estimate=f'{self.predictor.load[0]:.1f} N, '
                                        f'{self.predictor.load[1]:.1f} N*m',
                          duplicates=self.duplicates, skipped_stale=self.skipped_stale)


def _declare_probe(node: Node, gains) -> Probe | None:
    """The probe parameters (issue 18: excitation for the loop's frequency response and
    for identification); None when ``probe_axes`` is empty (the default)."""
    why = 'the analysis reads the probe from its record; one probe per run'
    axes = declare(node, 'probe_axes', '', 'add a multisine probe to the output of these axes '
                   '(a, b or ab; empty: none), recorded on the probe topic',
                   choices=('',) + AXES_CHOICES, why=why)
    amplitude = declare(node, 'probe_amplitude', 5.0, 'probe peak per axis [V] (at most half '
                        'the actuator limit)', lo=1e-3, hi=1e4, why=why)
    start = declare(node, 'probe_start', 1.0, 'sample time the probe starts at [s]', lo=0.0,
                    hi=1e6, why=why)
    period = declare(node, 'probe_period', PERIOD_S, 'probe period [s]: the excited '
                     'frequencies are multiples of its inverse', lo=0.01, hi=600.0, why=why)
    count = declare(node, 'probe_frequencies', FREQUENCIES, 'excited frequencies per axis, '
                    'log-spaced', lo=1, hi=1000, why=why)
    band = declare(node, 'probe_band', [0.0, 0.0], 'lowest and highest excited frequency '
                   '[Hz] ([0, 0]: from 1/probe_period to 0.45 of the rate)', why=why)
    seed = declare(node, 'probe_seed', 0, 'seed of the multisines\' phases', lo=0, hi=2**31 - 1,
                   why=why)
    if not axes:
        return None
    band = [float(f) for f in band]
    if len(band) != 2:
        raise ValueError(f'parameter probe_band = {band}: two frequencies [Hz], lowest first')
    return Probe.make(axes, amplitude, gains.period, period,
                      None if band == [0.0, 0.0] else (band[0], band[1]), count,
                      int(round(start * gains.rate_hz)), seed, gains.dv_limit)


def main(args=None) -> int:
    return run(ControllerNode, args, warm=jit.warm)     # its kernels run in its constructor
