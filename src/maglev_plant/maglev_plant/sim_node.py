"""`maglev_plant plant_sim`: steps the nonlinear plant; the interface contract on topics.

lockstep: sample k is published, and the plant advances only when the command answering
it (and, with ``wait_for_load``, the load for it) has arrived; /clock is published here.
realtime: the spin loop itself ticks on the wall clock (one Python thread: no other thread
of the process can hold up a tick) and holds the newest command or the command horizon
(watchdog). A simulator that falls behind the wall clock by more than ``overrun_periods``
pauses instead of catching up, and reports it as a simulator overrun: a real plant does
not stall, so that stretch is not a result about the loop. The rules themselves are in
:mod:`.pacing` (no ROS); this node wires them to topics.

Why one module: it is one node class, whose rules live elsewhere (:mod:`.pacing`,
:mod:`.watchdog`, :mod:`.simulator`, :mod:`.latency`). What is here is its 22 parameters
with their descriptions (~90 lines, the ``--help`` text), the start-up handshake and the
wiring of both modes; split, each part would reach into the others' state.
"""
from __future__ import annotations

import threading
import time
import traceback

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from maglev_msgs_py import contract as c
from maglev_msgs_py.convert import (
    clock_to_wire,
    command_from_wire,
    command_horizon_from_wire,
    load_from_wire,
    measurement_to_wire,
    truth_to_wire,
)
from maglev_msgs_py.exitcodes import NodeExit
from maglev_msgs_py.node import matching
from maglev_msgs_py.node.diagnostics import ERROR, OK, WARN, Diagnostics
from maglev_msgs_py.node.looplog import LoopLog
from maglev_msgs_py.node.params import declare
from maglev_msgs_py.node.progress import ProgressWriter
from maglev_msgs_py.node.runtime import (
    STOP_DRAIN_S,
    StopNode,
    accept,
    publisher,
    refuse,
    run,
    stop_if_crowded,
    subscribe,
)
from maglev_msgs_py.node.spinloop import Ticker, drain, serve_now, set_ticker
from maglev_msgs_py.types import Measurement, Truth

from . import jit
from .appliedlog import AppliedLog
from .feedback_param import declare_feedback_gain
from .horizon_feedback import HorizonFeedback
from .latency import LoopLatency
from .pacing import PlantPacer
from .rig import load_rig
from .simulator import Simulator
from .watchdog import CommandHold, parse_command_faults


class PlantSimNode(Node):
    def __init__(self) -> None:
        super().__init__('plant_sim', namespace=c.DEFAULT_NAMESPACE)
        rig_file = declare(self, 'rig_file', '', 'rig parameter file (empty: shipped default)')
        self.rig = load_rig(rig_file or None)
        self.mode = declare(self, 'mode', 'lockstep', 'timing mode',
                            choices=('lockstep', 'realtime'))
        rate = declare(self, 'rate', 0.0, 'loop rate [Hz] (0: the rig loop rate)',
                       lo=0.0, hi=20000.0)
        seed = declare(self, 'seed', 0, 'seed of the sensor noise', lo=0, hi=2**31 - 1)
        self.duration = declare(self, 'duration', 0.0, 'run length [s] (0: until stopped)',
                                lo=0.0, hi=1e6)
        wd = declare(self, 'watchdog_periods', 100, 'command age [periods] that trips the '
                     'watchdog to zero voltage', lo=1, hi=100000)
        self.wait_for_load = declare(self, 'wait_for_load', False,
                                     'lockstep: also wait for the load of each sample')
        self.wait_for_horizon = declare(self, 'wait_for_horizon', True,
                                        'lockstep: before a tick that runs on the command '
                                        'horizon, wait for the horizon of the newest command '
                                        '(the controller sends one with every command, empty '
                                        'when it is off)')
        drops = declare(self, 'command_faults', [''], 'treat the commands (and horizons) '
                        'answering these samples as missing, as in a stall of the computer '
                        'side: drop:START:DURATION [s] (docs/reliability.md)')
        self.wait_recorder = declare(self, 'wait_recorder', False,
                                     'wait for a recorder on every topic before starting')
        self.start_grace = declare(self, 'start_grace', 1.0, 'seconds between the graph '
                                   'matching and the first sample, for the peers\' side of '
                                   'discovery and for another graph on our topics to show '
                                   '(the check before the clock starts). A bring-up '
                                   '(`maglev run`, the launch file) sets 0: every node '
                                   'reports its side matched there, and its graph check '
                                   'looked before any node joined', lo=0.0, hi=60.0)
        self.peers = matching.RunPeers.from_env()   # a bring-up's reports (None by hand)
        self.clock_divider = declare(self, 'clock_divider', 1, 'publish /clock every n-th '
                                     'tick (lockstep needs 1)', lo=1, hi=1000)
        if self.mode == 'lockstep' and self.clock_divider != 1:
            raise ValueError('clock_divider must be 1 in lockstep: the injector answers '
                             'every tick of /clock')
        self.warmup = declare(self, 'warmup_ticks', 200, 'realtime: first ticks paced by the '
                              'graph (as in lockstep) before the wall clock takes over and '
                              'the watchdog arms', lo=1, hi=100000)
        self.start_timeout = declare(self, 'start_timeout', 60.0, 'seconds to wait for the '
                                     'graph before giving up', lo=0.1, hi=3600.0)
        faults = declare(self, 'sensor_faults', [''], 'position-sensor faults to inject, '
                         'KIND:CHANNEL:START:DURATION[:MAGNITUDE] (docs/reliability.md)')
        self.stop_after_trip = declare(self, 'stop_after_trip', 0.0, 'after a watchdog trip, '
                                       'end the node (exit code 4) this many seconds later '
                                       '(0: stay latched in the safe state)', lo=0.0, hi=3600.0)
        self.overrun_periods = declare(self, 'overrun_periods', 5, 'realtime: the simulator '
                                       'this many periods behind the wall clock pauses '
                                       'instead of catching up (a simulator overrun, '
                                       'reported; not a late command)', lo=1, hi=100000)
        cal_file = declare(self, 'calibration_file', '', 'rig file whose sensor gains '
                           'convert the converter counts to SI, as the hardware driver\'s rig '
                           'file does (empty: this plant\'s own: calibrated sensors)')
        calibration = load_rig(cal_file) if cal_file else None
        scenario = declare(self, 'scenario', '', 'the run\'s scenario: on a track (issue 21) '
                           'the platform runs along it as its motion says (its loads are the '
                           'injector\'s; empty: at rest, no track)')
        track = motion = None
        if scenario:
            from .scenario import load_scenario
            sc = load_scenario(scenario)
            track, motion = sc.track, sc.motion
        self.sim = Simulator(self.rig, seed, rate or None, [f for f in faults if f],
                             calibration, track, motion)
        self.n_ticks = int(round(self.duration / self.sim.period)) if self.duration else 0
        feedback = HorizonFeedback.from_parameter(declare_feedback_gain(self), self.sim.period,
                                                  self.rig.dv_limit)
        self.pacer = PlantPacer(        # the pacing rules (ROS-free, maglev_plant.pacing)
            self.sim.period_ns, self.mode, CommandHold(self.sim.period_ns, wd, feedback),
            self.n_ticks,
            self.warmup, self.overrun_periods,
            parse_command_faults([d for d in drops if d], self.sim.period),
            self.wait_for_load, self.wait_for_horizon)
        self.hold = self.pacer.hold
        set_ticker(self, Ticker(lambda: self.pacer.next_due, self._realtime_tick))
        stall_file = declare(self, 'stall_file', '', 'realtime: write the Python stacks of '
                             'every thread here (JSON lines) when a tick is more than '
                             'stall_threshold late (empty: off; `maglev run` realtime: the '
                             'run folder\'s stalls.jsonl, summarised by the analysis)')
        self.stall_threshold = declare(self, 'stall_threshold', 3.0, 'realtime: a tick this '
                                       'late [ms] is a stall (stall_file)', lo=0.1, hi=10000.0)
        progress_file = declare(self, 'progress_file', '', 'write the newest sample here '
                                'once a second of samples (`maglev run` watches it)')
        self.progress = ProgressWriter(progress_file) if progress_file else None
        applied_file = declare(self, 'applied_file', '', 'write what every tick applied '
                               'here, one byte per tick (on time, horizon, held, zero; empty: '
                               'off; `maglev run`: the run folder\'s applied.bin)')
        self.applied_log = AppliedLog(applied_file) if applied_file else None
        self.stalls = None
        if stall_file and self.mode == 'realtime':
            from maglev_msgs_py.node.stall import StallDetector
            self.stalls = StallDetector(lambda: self.pacer.next_due, stall_file,
                                        self.stall_threshold).start()
        self.latency = LoopLatency()      # measurement published -> its command received
        self.pub_meas = publisher(self, JointState, c.MEASUREMENT)
        self.pub_truth = publisher(self, JointState, c.TRUTH)
        self.pub_clock = publisher(self, Clock, c.CLOCK)
        self.sub_cmd = subscribe(self, JointState, c.COMMAND, self._on_command, raw=True)
        self.sub_load = subscribe(self, WrenchStamped, c.LOAD, self._on_load, raw=True)
        self.sub_horizon = subscribe(self, JointTrajectory, c.COMMAND_HORIZON,
                                     self._on_horizon, raw=True)
        self.diag = Diagnostics(self, 'maglev_rig/sim')
        self.log = LoopLog(self)          # logging from the tick: no caller lookup
        self.loads: dict[int, np.ndarray] = {}
        self.load_now = np.zeros(2)
        self.rejected = 0
        self.published = 0
        self.loads_clamped = 0                # loads beyond the rig maximum, clamped
        self.load_limit = np.array([self.rig.limits.max_force, self.rig.limits.max_torque])
        self.missing_samples = 0
        self.started = False
        self.finished = False
        self.lock = threading.Lock()
        self._t0 = time.monotonic()
        self._last_progress = time.monotonic()
        self._resends = 0
        self._missing_k = -1          # sample whose measurement was not delivered (fault)
        self._last_si: np.ndarray | None = None   # the newest measurement published [SI]
        self._reported_trip = False
        self._reported_touch = False
        self._trip_wall: float | None = None
        self.tick_error = ''            # why the realtime tick thread failed (empty: it did not)
        self._run_started: float | None = None
        self.stepping_wall: float | None = None   # s from sample 0 to the last tick
        self._ready_at: float | None = None    # when the graph had matched
        self._gate = self.create_timer(0.05, self._startup)
        self.get_logger().info(f'plant_sim: rig {self.rig.name!r}, {self.mode}, '
                               f'{1 / self.sim.period:g} Hz, duration {self.duration:g} s')

    # ------------------------------------------------------------------ start-up
    def _ready(self) -> bool:
        """Our own endpoints have matched their peers (local knowledge of each endpoint),
        and the rest of the graph exists (graph-level counts)."""
        rec = 1 if self.wait_recorder else 0
        load = 1 if self.wait_for_load else 0
        own = (self.pub_meas.get_subscription_count() >= 1 + rec
               and self.pub_truth.get_subscription_count() >= rec
               and self.pub_clock.get_subscription_count() >= load + rec
               and self.sub_cmd.get_publisher_count() >= 1
               and self.sub_horizon.get_publisher_count() >= (1 if self.wait_for_horizon else 0)
               and self.sub_load.get_publisher_count() >= load)
        graph = {c.STATE: 1 + rec, c.INNOVATION: rec, c.COMMAND: 1 + rec, c.LOAD: load + rec,
                 c.COMMAND_HORIZON: rec}
        return own and all(self.count_subscribers(self._abs(t)) >= n for t, n in graph.items())

    def _abs(self, topic: c.Topic) -> str:
        return c.resolve(topic, self.get_namespace())

    def _startup(self) -> None:
        if self.started:
            if self.paced and not self.finished:
                self._watch_progress()
            if self.finished:
                self._finish()
            return
        pending = [] if self.peers is None else self.peers.pending()
        if not self._ready() or pending:
            if time.monotonic() - self._t0 > self.start_timeout:
                self.get_logger().error('the graph did not come up within start_timeout: '
                                        + ('; '.join(pending[:6]) if pending else
                                           'no observer/controller connected'))
                raise StopNode(NodeExit.NO_GRAPH)
            return
        if self._ready_at is None:
            self._ready_at = time.monotonic()   # grace for the reverse discovery direction
        if time.monotonic() - self._ready_at < self.start_grace:   # and any other graph
            return                              # (stop_if_crowded; 0.3 s missed one)
        stop_if_crowded(self)       # another graph on our topics: do not start the clock
        if self.peers is not None:
            self.peers.start()
        self.started = True
        self._run_started = self._last_progress = time.monotonic()
        self.get_logger().info('graph connected: starting')
        with self.lock:        # lockstep, and the warm-up of realtime
            if not self._publish_sample():
                self._try_advance()

    # ------------------------------------------------------------------ inputs
    def _on_command(self, raw: bytes) -> None:
        now = time.perf_counter_ns()
        cmd = accept(self, command_from_wire, raw, 'command')
        if cmd is None:
            return
        k = int(round(cmd.stamp_ns / self.sim.period_ns))
        if not 0 <= k <= self.sim.k:      # no answer to a sample not measured yet
            refuse(self, 'command', f'it answers sample {k}, the newest is {self.sim.k}')
            return
        with self.lock:
            self.latency.answered(k, now)
            self.pacer.command(cmd.stamp_ns, cmd.dv, None if self.paced else self.sim.k)
            if self.paced:
                self._try_advance()

    def _on_horizon(self, raw: bytes) -> None:
        h = accept(self, command_horizon_from_wire, raw, 'command_horizon')
        if h is None:
            return
        k = int(round(h.stamp_ns / self.sim.period_ns))
        if not 0 <= k <= self.sim.k:
            refuse(self, 'command_horizon', f'predicted at sample {k}, the newest is {self.sim.k}')
            return
        with self.lock:
            self.pacer.horizon(h.stamp_ns, h.offsets(self.sim.period_ns), h.dv, h.expected)
            if self.paced:
                self._try_advance()

    @property
    def paced(self) -> bool:
        """True while the plant advances on the graph's answers (not the wall clock)."""
        return self.pacer.paced(self.sim.k)

    def _on_load(self, raw: bytes) -> None:
        w = accept(self, load_from_wire, raw, 'load')
        if w is None:
            return
        k = int(round(w.stamp_ns / self.sim.period_ns))
        # at most 1 s ahead (the injector's /clock lags by clock_divider)
        if k < 0 or k * self.sim.period > self.sim.k * self.sim.period + 1.0:
            refuse(self, 'load', f'it applies from sample {k}, the newest is {self.sim.k}')
            return
        load = np.clip([w.force_y, w.torque_z], -self.load_limit, self.load_limit)
        if np.any(load != (w.force_y, w.torque_z)):      # the rig cannot apply more
            self.loads_clamped += 1
            if self.loads_clamped == 1 or self.loads_clamped % 1000 == 0:
                LoopLog(self).warn(f'load ({w.force_y:g} N, {w.torque_z:g} N*m) beyond the '
                                   f'rig maximum (limits.max_force/max_torque): applied '
                                   f'({load[0]:g}, {load[1]:g}); {self.loads_clamped} clamped')
        with self.lock:
            self.load_now = load
            if self.mode == 'lockstep':
                self.loads[k] = self.load_now
            if self.paced:
                self._try_advance()

    # ------------------------------------------------------------------ lockstep
    def _try_advance(self) -> None:
        while True:   # loops only over samples that were not delivered (sensor fault)
            k = self.sim.k
            if not self.started or self.finished:
                return
            if not self.pacer.may_advance(k, self._missing_k == k, k in self.loads):
                return
            load = self.loads.pop(k, self.load_now)
            self.sim.advance(self._applied(k), load)
            self._last_progress = time.monotonic()
            step = self.pacer.after_paced_tick(self.sim.k, time.perf_counter_ns())
            if step == 'finished':
                self.finished = True
                return
            if step == 'wall_clock':       # warm-up done: the wall clock drives from here
                return
            if self._publish_sample():
                return                     # wait for the answer

    def _applied(self, k: int):
        """Voltages of tick k from the hold; reports a trip or touchdown as it happens."""
        si = None if self._missing_k == k or self.hold.feedback is None else self._last_si
        dv = self.pacer.applied(k, None if si is None else Measurement(0, si).vector())
        if self.applied_log is not None:
            self.applied_log.add(self.hold.source)
        if self.hold.tripped and not self._reported_trip:
            self._reported_trip = True
            self._trip_wall = time.monotonic()
            self.log.error(f'watchdog tripped at tick {k}: newest command answers '
                                    f'sample {self.hold.newest_k}; zero voltage (latched)')
            self._publish_diag()
        if self.sim.touching != self._reported_touch:
            self._reported_touch = self.sim.touching
            if self.sim.touching:
                self.log.warn(f'touchdown on the stops at tick {k}')
            self._publish_diag()
        return dv

    def _watch_progress(self) -> None:
        if time.monotonic() - self._last_progress > 2.0:   # lost message: send sample again
            self._resends += 1
            self._last_progress = time.monotonic()
            self.get_logger().warn(f'no answer to sample {self.sim.k} for 2 s: resending')
            with self.lock:
                self._publish_sample(resend=True)

    # ------------------------------------------------------------------ realtime
    def _realtime_tick(self) -> None:
        """One wall-clock tick when it is due (called by the spin loop). Behind by a few
        periods, it catches up tick by tick (the loop drains messages in between); behind
        by more than ``overrun_periods``, the simulator pauses. An exception ends the run
        loudly: ERROR on /diagnostics and exit code 6, instead of a node that stops
        ticking unseen."""
        if self.finished:
            return
        got = self.pacer.due(time.perf_counter_ns(), self.sim.k)
        if got is None:
            return
        due, overrun = got
        if overrun:
            self._overrun(overrun)
        try:
            with self.lock:
                k = self.sim.k
                self._publish_sample()
            serve_now(self.sub_cmd)    # a command that arrived while publishing is on time
            with self.lock:
                self.sim.advance(self._applied(k), self.load_now)
                if self.pacer.done(self.sim.k):
                    self.finished = True
        except Exception as exc:         # any failure of the tick is fatal
            self.tick_error = f'{type(exc).__name__}: {exc}'
            self.get_logger().error(f'realtime tick failed at tick {self.sim.k}: '
                                    f'{self.tick_error}\n{traceback.format_exc()}')
            self.finished = True
        if self.finished:
            self.pacer.stop()
        else:
            self.pacer.ticked(due, self.sim.k)

    def _overrun(self, lag_ns: int) -> None:
        """The simulator fell ``lag_ns`` behind the wall clock: it pauses (simulated time
        does not advance for the stall), so no command is late or old because of it (the
        pacer counted it)."""
        self.log.warn(f'simulator overrun at tick {self.sim.k}: {lag_ns / 1e6:.1f} ms '
                               f'behind the wall clock; paused (not a result about the loop)')
        self._publish_diag()

    # ------------------------------------------------------------------ outputs
    def _publish_sample(self, resend: bool = False) -> bool:
        """Publish sample k; False if its measurement is missing (an injected fault)."""
        stamp = self.sim.stamp_ns
        _, si = self.sim.measure() if not resend else (None, self._last_si)
        k = self.sim.k
        # critical path first: the measurement (observer, controller: the longest answer),
        # then /clock (the injector's load), then the truth (only the recorder reads it);
        # each reliable publish costs ~0.1-0.3 ms here (docs/benchmarks.md)
        if si is None:
            self._missing_k = k
            self.missing_samples += 1
        else:
            self._last_si = si
            msg = measurement_to_wire(Measurement(stamp, si))
            if not resend:
                self.latency.sent(k, time.perf_counter_ns())
                self.published += 1
            self.pub_meas.publish(msg)
        if k % self.clock_divider == 0:
            self.pub_clock.publish(clock_to_wire(stamp))
        self.pub_truth.publish(truth_to_wire(Truth(stamp, self.sim.truth())))
        if k % max(1, int(round(1.0 / self.sim.period))) == 0:
            self._publish_diag()
            self.log.info(f'progress {k}/{self.n_ticks or "-"}')
            if self.progress is not None:
                self.progress.write(k)
        if (self._trip_wall is not None and self.stop_after_trip
                and time.monotonic() - self._trip_wall > self.stop_after_trip):
            self.finished = True
        return si is not None

    def _publish_diag(self, final: bool = False) -> None:
        h, ov = self.hold, self.pacer.overruns
        level = ERROR if h.tripped or self.tick_error else (
            WARN if h.late or h.missing or self.sim.touching else OK)
        msg = (f'realtime tick failed: {self.tick_error}' if self.tick_error else
               'watchdog tripped: zero voltage' if h.tripped else
               'touchdown on the stops' if self.sim.touching else
               'finished' if final else 'running')
        self.diag.publish(level, msg, mode=self.mode, tick=self.sim.k,
                          samples_published=self.published,
                          rate_hz=f'{self.diag.rate(self.sim.k):.1f}',
                          commands_on_time=h.on_time, commands_late=h.late,
                          commands_missing=h.missing, commands_stale=h.stale,
                          commands_on_horizon=h.on_horizon,
                          horizon_longest_run=h.horizon_longest,
                          horizon_corrected=h.corrected,
                          watchdog=f'tripped at tick {h.tripped_at}' if h.tripped else 'ok',
                          newest_command_sample=h.newest_k if h.newest_k is not None else -1,
                          rejected_messages=self.rejected, loads_clamped=self.loads_clamped,
                          touchdowns=self.sim.touchdowns,
                          touching=self.sim.touching, measurements_missing=self.missing_samples,
                          **({} if self.sim.along is None else
                             {'end_stop_hits': self.sim.end_stop_hits}),
                          resends=self._resends, simulator_overruns=ov.count,
                          simulator_overrun_longest_ms=f'{ov.longest_ns / 1e6:.1f}',
                          simulator_overrun_at=' '.join(ov.first),
                          **self.latency.diag_values(),
                          # wall time [s] from sample 0 to the last tick (the final report)
                          **({'stepping_wall_s': f'{self.stepping_wall:.3f}'}
                             if final and self.stepping_wall is not None else {}),
                          final=final)

    def _finish(self) -> None:
        if self._run_started is not None:
            self.stepping_wall = time.monotonic() - self._run_started
            self.get_logger().info(f'stepped {self.sim.k} ticks in {self.stepping_wall:.3f} s '
                                   'wall: '
                                   f'{self.sim.k * self.sim.period / self.stepping_wall:.3f} '
                                   'sim s per wall s')
        with self.lock:
            self._publish_diag(final=True)
        if self.applied_log is not None:
            self.applied_log.flush()
        # the recorder may lag seconds behind on a busy machine: it gets what is in flight
        # (2 s per publisher once lost the last 0.15 s of measurements there)
        drain((self.pub_meas, self.pub_truth, self.pub_clock, self.diag.pub),
              total=STOP_DRAIN_S)
        self.get_logger().info(f'finished after {self.sim.k} ticks; late {self.hold.late}, '
                               f'missing {self.hold.missing}')
        if self.tick_error:
            raise StopNode(NodeExit.TICK_FAILED)
        if self.hold.tripped and self.stop_after_trip:
            self.get_logger().error('ended after a watchdog trip (stop_after_trip)')
            raise StopNode(NodeExit.WATCHDOG)
        raise StopNode(NodeExit.OK)

    def destroy_node(self) -> None:
        if self.applied_log is not None:      # also after Ctrl-C: the last block
            self.applied_log.flush()
        if self.progress is not None:
            self.progress.close()
        super().destroy_node()


def main(args=None) -> int:
    return run(PlantSimNode, args, warm=jit.warm)     # its kernels run in its constructor
