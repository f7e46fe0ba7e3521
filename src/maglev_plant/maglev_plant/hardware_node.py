"""`maglev_plant hardware_driver`: the I/O board behind the interface contract.

Publishes measurement (calibrated from the board's counts), /clock (board sample time) and
diagnostics; sends the controller's commands back to the board. Observer, controller,
injector, recorder and analysis cannot tell it from the simulator (there is no /truth).
Frames are accepted only from ``board_address`` and only if valid and in sequence; every
rejection is counted. One thread serves the board's socket and DDS (``spinloop.add_reader``):
no second Python thread of the process can hold the GIL while a frame or a command waits.

A managed (lifecycle) node, as ros2_control's hardware components are; every transition
is asked for (`ros2 lifecycle set`, or `maglev run` / the launch file), none is implicit:

* unconfigured: parameters read, topics advertised, no socket;
* configure: bind ``local_address``, then the handshake: a valid measurement frame from
  ``board_address`` within ``handshake_timeout`` (else the transition fails and says why);
  then the plant-side feedback gain (``horizon_feedback_gain``, protocol version 3, sent
  again until the board says it holds it: maglev_plant.board_feedback);
* inactive: every frame is published (measurement, /clock) and every command is forwarded
  with the amplifiers off, so the board holds its safe state while the loop runs dry;
* activate: the amplifiers are driven, once ``warmup_samples`` commands were answered;
* deactivate: the amplifiers off at once (a safe frame is sent now, not at the next answer);
* cleanup: the socket closed; shutdown and the node's end: a safe frame, then closed.
"""
from __future__ import annotations

import socket
import time

from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from maglev_msgs_py import contract as c
from maglev_msgs_py.convert import (
    clock_to_wire,
    command_from_wire,
    command_horizon_from_wire,
    measurement_to_wire,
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
from maglev_msgs_py.node.spinloop import add_reader, drain, remove_reader
from maglev_msgs_py.types import Measurement

from .appliedlog import AppliedLog
from .board_feedback import BoardFeedback
from .board_link import handshake, parse_address
from .feedback_param import declare_feedback_gain
from .latency import LoopLatency
from .model import PlantModel, Sensors
from .pacing import Overruns
from .protocol import (
    AMP_FAULT,
    OVERRUN,
    SAFE_STATE,
    CommandFrame,
    ProtocolError,
    SequenceCheck,
    decode_measurement,
    encode_command,
    horizon_frame,
)
from .rig import load_rig
from .watchdog import NOT_REPORTED

SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE


class HardwareDriverNode(LifecycleNode):
    def __init__(self) -> None:
        super().__init__('hardware_driver', namespace=c.DEFAULT_NAMESPACE)
        rig = load_rig(declare(self, 'rig_file', '', 'rig parameter file (calibration)') or None)
        self.local = parse_address(declare(self, 'local_address', '127.0.0.1:47801',
                                           'address to bind (HOST:PORT)'), 'local_address')
        self.board = parse_address(declare(self, 'board_address', '127.0.0.1:47800',
                                           'the only accepted sender (HOST:PORT)'), 'board_address')
        self.handshake_timeout = declare(self, 'handshake_timeout', 5.0, 'configure: wait '
                                         'this long [s] for a valid frame from the board',
                                         lo=0.01, hi=600.0)
        self.warmup = declare(self, 'warmup_samples', 300, 'samples answered before the '
                              'amplifiers of an active driver are driven', lo=0, hi=100000)
        self.clock_divider = declare(self, 'clock_divider', 10, 'publish /clock every n-th '
                                     'sample', lo=1, hi=1000)
        duration = declare(self, 'duration', 0.0, 'stop after this many seconds of samples '
                           '(0: run until stopped)', lo=0.0, hi=1e6)
        self.ready_file = declare(self, 'ready_file', '', 'file to create once the observer, '
                                  'the injector (/clock) and a command publisher are matched, '
                                  'and in a bring-up every node has reported its side matched '
                                  '(maglev_msgs_py.node.matching; the bring-up then starts '
                                  'the board emulator and configures)')
        self.wait_recorder = declare(self, 'wait_recorder', False, 'ready_file only once a '
                                     'recorder also reads the measurement and /clock (so the '
                                     'bag has the first sample)')
        self.peers = matching.RunPeers.from_env()   # a bring-up's reports (None by hand)
        progress_file = declare(self, 'progress_file', '', 'write the newest sample here '
                                'once a second of samples (`maglev run` watches it)')
        self.progress = ProgressWriter(progress_file) if progress_file else None
        applied_file = declare(self, 'applied_file', '', 'write what the board reports it '
                               'applied at every tick here (maglev_plant.appliedlog; empty: '
                               'off; `maglev run`: the run folder\'s applied.bin)')
        self.applied_log = AppliedLog(applied_file) if applied_file else None
        self.period_ns = int(round(rig.period * 1e9))
        self.feedback = BoardFeedback(declare_feedback_gain(self), rig.period, rig.dv_limit)
        self.n_samples = int(round(duration / rig.period)) if duration else 0
        self.sensors = Sensors(rig, PlantModel(rig, compiled=False))   # calibration only
        self.io = rig.io
        self.pub_meas = publisher(self, JointState, c.MEASUREMENT)
        self.pub_clock = publisher(self, Clock, c.CLOCK)
        self.sub_cmd = subscribe(self, JointState, c.COMMAND, self._on_command, raw=True)
        self.sub_horizon = subscribe(self, JointTrajectory, c.COMMAND_HORIZON,
                                     self._on_horizon, raw=True)
        self._last_frame: CommandFrame | None = None   # the newest command sent
        self._last_k = -1                               # the sample it answers (unwrapped)
        self.horizons_sent = 0
        self.diag = Diagnostics(self, 'maglev_rig/io_board')
        self.log = LoopLog(self)          # logging from the frame path: no caller lookup
        self.seq = SequenceCheck()
        self.rejects: dict[str, int] = {}     # frames refused, by kind
        self.rejected = 0                     # ROS messages off the contract
        self.cmd_seq = 0
        self.answered = 0
        self.last_answered = -1               # the newest measurement seq answered
        self.on_time = self.late = 0          # answer to k sent before frame k+1 came in
        self.status = 0
        self.samples = 0
        self.latency = LoopLatency()      # measurement published -> its command received
        # frames the board flagged OVERRUN (its clock paused: an emulator's, not the loop's),
        # with the gap before each as the driver received it
        self.overruns, self._last_rx = Overruns(), 0
        self.sock: socket.socket | None = None     # open from configure to cleanup
        self.active = False                        # lifecycle state active: amplifiers on
        self._done = False
        self.create_timer(0.1, self._check_done)
        self.get_logger().info(f'hardware_driver: {self.local} <- board {self.board}; '
                               f'unconfigured (configure: socket and board handshake; '
                               f'activate: amplifiers)')

    # ------------------------------------------------------------------ lifecycle
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind(self.local)
        except OSError as exc:
            sock.close()
            self.get_logger().error(f'configure failed: local_address {self.local}: cannot '
                                    f'bind ({exc.strerror}); free the port or choose another')
            return FAILURE
        sock.setblocking(False)
        if not handshake(sock, self.board, self.handshake_timeout, self._reject):
            sock.close()
            self.get_logger().error(
                f'configure failed: no valid measurement frame from the board at '
                f'{self.board} within handshake_timeout ({self.handshake_timeout:g} s); is '
                f'it powered and connected, and are board_address and local_address right? '
                f'(rejected meanwhile: {dict(sorted(self.rejects.items()))})')
            return FAILURE
        self.sock = sock
        self._send_feedback()
        add_reader(self, sock.fileno(), self._on_frames)   # the spin loop's thread
        self.get_logger().info(f'configured: the board at {self.board} answers; inactive '
                               f'(amplifiers off until activate)')
        return SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = True
        left = max(0, self.warmup + 1 - self.answered)
        self.get_logger().warn('active: amplifiers ENABLED'
                               + (f' after {left} more answered samples (warm-up)' if left else ''))
        return SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = False
        self._send_safe()
        self.get_logger().warn('inactive: amplifiers disabled (safe frame sent)')
        return SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._close()
        self.get_logger().info('unconfigured: socket closed')
        return SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = False
        self._close()
        return SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = False
        self._close()
        return SUCCESS

    def _send_safe(self) -> None:
        """A command frame with the amplifiers off, answering the newest sample."""
        if self.sock is None or self.seq.k is None:
            return
        self.cmd_seq += 1
        frame = CommandFrame(self.cmd_seq, self.seq.wire(max(self._last_k, 0)), 0.0, 0.0,
                             False)
        try:
            self.sock.sendto(encode_command(frame), self.board)
        except OSError:
            pass                    # the board's own hold is the fail-safe then
        self._last_frame = frame

    def _send_feedback(self) -> None:
        """The plant-side feedback gain to the board (nothing if it is all 0)."""
        frame = self.feedback.frame(self.cmd_seq + 1) if self.sock is not None else None
        if frame is not None:
            self.cmd_seq += 1
            try:
                self.sock.sendto(frame, self.board)
            except OSError:
                pass                # sent again until the board reports it holds it

    def _close(self) -> None:
        """The amplifiers off, then the socket closed (idempotent)."""
        if self.sock is None:
            return
        self._send_safe()
        remove_reader(self, self.sock.fileno())
        self.sock.close()
        self.sock = None

    def _reject(self, kind: str) -> None:
        self.rejects[kind] = self.rejects.get(kind, 0) + 1

    def _on_frames(self) -> None:
        """Every datagram queued on the board's socket, in order (from the spin loop: one
        thread serves the board and DDS)."""
        while not self._done:
            try:
                data, src = self.sock.recvfrom(4096)
            except (BlockingIOError, InterruptedError):
                return
            if src != self.board:
                self._reject('foreign_sender')
                continue
            try:
                f = decode_measurement(data)
            except ProtocolError as exc:
                self._reject(exc.kind)
                continue
            if not self.seq.accept(f.seq):        # wrap-around, forged jumps: protocol.py
                continue
            k = self.seq.k                          # the sample, unwrapped
            if self.applied_log is not None and k >= 1:   # what the board did at tick k - 1
                self.applied_log.put(k - 1, f.applied - 1 if f.applied else NOT_REPORTED)
            if self.answered > self.warmup:   # after the warm-up; the board applies from k+1
                if self.last_answered >= k - 1:
                    self.on_time += 1
                else:
                    self.late += 1
            si = self.sensors.to_si(self.io.to_signals(f.counts))   # wiring, offsets, K_s/R_s
            stamp = k * self.period_ns
            msg = measurement_to_wire(Measurement(stamp, si))
            self.status = f.status
            self.samples += 1
            rx = time.perf_counter_ns()
            if f.status & OVERRUN:
                self.overruns.add(k, max(0, rx - self._last_rx - self.period_ns))
            self._last_rx = rx
            if self.feedback.resend_due(f.status, self.samples):
                self._send_feedback()
            self.latency.sent(k, time.perf_counter_ns())
            self.pub_meas.publish(msg)                    # the measurement first
            if k % self.clock_divider == 0:
                self.pub_clock.publish(clock_to_wire(stamp))
            if k % 1000 == 0:
                self._publish_diag()
                if self.progress is not None:
                    self.progress.write(k)
                self.log.info(f'progress {k}/{self.n_samples or "-"}, lost '
                                       f'{self.seq.lost}, duplicate {self.seq.duplicate}, '
                                       f'out_of_order {self.seq.out_of_order}, jumps '
                                       f'{self.seq.jumps}, resyncs {self.seq.resyncs}, rejected '
                                       f'{dict(sorted(self.rejects.items()))}, rejected '
                                       f'messages {self.rejected}')
            if self.n_samples and self.samples >= self.n_samples:
                self._done = True

    def _on_command(self, raw: bytes) -> None:
        now = time.perf_counter_ns()
        cmd = accept(self, command_from_wire, raw, 'command')
        if cmd is None:
            return
        k = int(round(cmd.stamp_ns / self.period_ns))
        newest = self.seq.k if self.seq.k is not None else -1
        if not 0 <= k <= newest:
            refuse(self, 'command', f'it answers a sample not measured yet (stamp '
                   f'{cmd.stamp_ns} ns; the newest sample is {newest})')
            return
        if self.sock is None:
            return                       # unconfigured: no board to send to
        self.latency.answered(k, now)
        self.answered += 1
        enable = self.active and self.answered > self.warmup
        self.cmd_seq += 1
        frame = CommandFrame(self.cmd_seq, self.seq.wire(k), float(cmd.dv[0]), float(cmd.dv[1]),
                             enable)
        self.sock.sendto(encode_command(frame), self.board)
        self._last_frame, self._last_k = frame, k
        self.last_answered = max(self.last_answered, k)

    def _on_horizon(self, raw: bytes) -> None:
        """The horizon of the command just sent: a second frame of the same answer with the
        horizon's points and the measurements they expect (protocol version 3); the board
        applies them while commands are missing. Horizons of other samples are not
        forwarded."""
        h = accept(self, command_horizon_from_wire, raw, 'command_horizon')
        last = self._last_frame
        if h is None or last is None or not last.enable or not len(h.dv) or self.sock is None:
            return
        k = int(round(h.stamp_ns / self.period_ns))
        if k != self._last_k:        # also any stamp not measured yet: _last_k was checked
            return
        self.cmd_seq += 1
        frame = horizon_frame(last, self.cmd_seq, h.offsets(self.period_ns), h.dv, h.expected)
        self.sock.sendto(encode_command(frame), self.board)
        self.horizons_sent += 1

    def _publish_diag(self) -> None:
        st, n = self.status, self.samples
        level = ERROR if st & (SAFE_STATE | AMP_FAULT) else (
            WARN if self.rejects or self.seq.lost or self.seq.jumps else OK)
        self.diag.publish(level, 'board in safe state' if st & SAFE_STATE else 'running',
                          samples=n, lost=self.seq.lost, duplicate=self.seq.duplicate,
                          out_of_order=self.seq.out_of_order, jumps=self.seq.jumps,
                          resyncs=self.seq.resyncs, status=st,
                          enabled=self.active, configured=self.sock is not None,
                          commands_sent=self.cmd_seq - self.horizons_sent - self.feedback.sent,
                          horizons_sent=self.horizons_sent,
                          board_feedback=self.feedback.state(st),
                          feedback_frames_sent=self.feedback.sent,
                          commands_on_time=self.on_time, commands_late=self.late,
                          rejected_messages=self.rejected, **self.latency.diag_values(),
                          board_overruns=self.overruns.count,
                          board_overrun_longest_ms=f'{self.overruns.longest_ns / 1e6:.1f}',
                          board_overrun_at=' '.join(self.overruns.first),
                          **{f'rejected_{k}': v for k, v in self.rejects.items()})

    def _check_done(self) -> None:
        rec = 1 if self.wait_recorder else 0
        if self.ready_file and self.pub_meas.get_subscription_count() >= 1 + rec \
                and self.pub_clock.get_subscription_count() >= 1 + rec \
                and self.sub_cmd.get_publisher_count() >= 1 \
                and (self.peers is None or not self.peers.pending()):
            stop_if_crowded(self)   # another graph on our topics: the board is not started
            if self.peers is not None:
                self.peers.start()
            with open(self.ready_file, 'w') as fh:
                fh.write('ready\n')
            self.ready_file = ''
        if self._done:
            self._publish_diag()
            drain((self.pub_meas, self.pub_clock, self.diag.pub),    # nothing in flight lost
                  total=STOP_DRAIN_S)
            raise StopNode(NodeExit.OK)

    def destroy_node(self) -> None:
        self.active = False
        self._close()
        if self.applied_log is not None:      # also after Ctrl-C: the last block
            self.applied_log.flush()
        if self.progress is not None:
            self.progress.close()
        super().destroy_node()


def main(args=None) -> int:
    return run(HardwareDriverNode, args)
