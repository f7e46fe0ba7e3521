"""`board_emulator`: a process that speaks the rig I/O protocol as the I/O board would,
driven by the same nonlinear plant model (not a ROS node).

It samples at the loop rate on the wall clock (more than ``--overrun-periods`` behind it,
as when the machine did not run it, it pauses instead of catching up, and flags the next
frame ``OVERRUN``: an emulator overrun, like the simulator's), sends one measurement frame
per sample to the computer, applies the newest accepted command from the next sample on (the
voltages of a tick are chosen as it starts, right after its frame went out: an answer that
comes later in the period is late, as on a board and in plant_sim), applies the
command horizon while commands are missing, corrected by the plant-side feedback once the
driver sent its gain (protocol version 3, maglev_plant.horizon_feedback), and drops to the
safe state by itself when no command arrived for ``hold_periods`` samples and the horizon
is used up. The load is
the physical one: the emulator plays the scenario file on its own sample clock, the
clock the driver publishes as /clock, so the injector's /maglev/load records the same profile.
The platform is held centred (the rig's start-up clamp) until the first enabled command arrives.
Faults on request: dropped, duplicated, reordered and corrupted frames, delay, a stuck
converter channel, an amplifier fault flag, and the simulator's position-sensor faults
(``--sensor-fault KIND:CHANNEL:START:DURATION[:MAGNITUDE]``: stuck, saturated, noisy
burst, missing samples, see :mod:`.sensor_faults`).
"""
from __future__ import annotations

import argparse
import json
import random
import select
import socket
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from maglev_msgs_py.types import Measurement

from .horizon_feedback import FeedbackGainError, HorizonFeedback
from .pacing import Overruns
from .protocol import (
    AMP_FAULT,
    APPLIED_NOT_REPORTED,
    ENABLED,
    FEEDBACK,
    OVERRUN,
    SAFE_STATE,
    T_FEEDBACK,
    CommandFrame,
    MeasurementFrame,
    ProtocolError,
    SequenceCheck,
    decode_command,
    decode_feedback,
    encode_measurement,
    frame_type,
)
from .rig import load_rig
from .simulator import Simulator
from .watchdog import ZERO, CommandHold


@dataclass
class Faults:
    drop: float = 0.0            # probability a measurement frame is not sent
    duplicate: float = 0.0       # ... is sent twice
    reorder: float = 0.0         # ... is held back and sent after the next one
    corrupt: float = 0.0         # ... has one byte flipped (bad CRC)
    delay_ms: float = 0.0        # every frame sent this late
    stuck_channel: int = -1      # converter channel 0..5 frozen at its value at stuck_at
    stuck_at: float = 0.0        # s
    amp_fault_at: float = -1.0   # s: from then on the amplifier-fault flag, no drive
    sensor: tuple[str, ...] = ()  # position-sensor faults, as for plant_sim


class Board:
    """The board's logic without sockets (tested directly)."""

    def __init__(self, rig, seed: int = 0, hold_periods: int = 100, faults: Faults | None = None,
                 scenario=None) -> None:
        self.faults = faults or Faults()
        self.sim = Simulator(rig, seed, sensor_faults=self.faults.sensor)
        self.hold = CommandHold(self.sim.period_ns, hold_periods)
        self.seqcheck = SequenceCheck()
        self.rejected: dict[str, int] = {}
        self.enabled = False
        self.clamped = True
        self.scenario = scenario
        self._stuck: int | None = None
        self.applied: int | None = None     # the code of the newest tick (watchdog.APPLIED_KINDS)
        self.measured: np.ndarray | None = None   # this sample's [Δi_a, Δi_b, y_a, y_b], as sent
        self.overruns = Overruns()          # pauses of the sample clock (:meth:`overran`)
        self._overran = False
        self._dv: np.ndarray | None = None  # the voltages of the tick under way (:meth:`apply`)
        if scenario is not None:
            from .scenario import ScenarioPlayer
            self.player = ScenarioPlayer(scenario, rig)

    @property
    def safe(self) -> bool:
        return self.hold.tripped or self._amp_fault()

    def _amp_fault(self) -> bool:
        f = self.faults
        return f.amp_fault_at >= 0 and self.sim.k * self.sim.period >= f.amp_fault_at

    def sample(self) -> MeasurementFrame | None:
        """The frame of this sample; None when a sensor fault drops it."""
        counts, _ = self.sim.measure()
        self.measured = None
        if counts is None:
            return None
        counts = [int(c) for c in self.sim.rig.io.to_channels(counts)]   # wired as the board
        f = self.faults
        if 0 <= f.stuck_channel < 6 and self.sim.k * self.sim.period >= f.stuck_at:
            if self._stuck is None:
                self._stuck = counts[f.stuck_channel]
            counts[f.stuck_channel] = self._stuck
        if self.hold.feedback is not None:   # what the board measured, in SI (as the driver)
            si = self.sim.sensors.to_si(self.sim.rig.io.to_signals(counts))
            self.measured = Measurement(0, si).vector()
        status = (SAFE_STATE if self.safe else 0) | (ENABLED if self.enabled else 0) | \
            (AMP_FAULT if self._amp_fault() else 0) | \
            (FEEDBACK if self.hold.feedback is not None else 0) | \
            (OVERRUN if self._overran else 0)
        self._overran = False
        applied = APPLIED_NOT_REPORTED if self.applied is None else 1 + self.applied
        return MeasurementFrame(self.sim.k, self.sim.stamp_ns, tuple(counts), status, applied)

    def receive(self, data: bytes) -> None:
        try:
            if frame_type(data) == T_FEEDBACK:
                self._take_feedback(decode_feedback(data))
                return
            cmd: CommandFrame = decode_command(data)
        except ProtocolError as exc:
            self.rejected[exc.kind] = self.rejected.get(exc.kind, 0) + 1
            return
        if not self.seqcheck.accept(cmd.seq):
            return
        self.enabled = cmd.enable
        if cmd.answers != self.hold.newest_k:      # a second frame of one answer: the horizon
            self.hold.offer(cmd.answers * self.sim.period_ns,
                            np.array([cmd.dv_a, cmd.dv_b]) if cmd.enable else np.zeros(2),
                            self.sim.k)
        if cmd.enable and cmd.horizon:
            self.hold.offer_horizon(cmd.horizon_base * self.sim.period_ns,
                                    [p[0] for p in cmd.horizon],
                                    [(p[1], p[2]) for p in cmd.horizon],
                                    cmd.expected or None)
        if cmd.enable and self.clamped:
            self.clamped = False

    def overran(self, lag_ns: int) -> None:
        """The sample clock was ``lag_ns`` behind the wall clock and paused: counted, and
        the next frame says so."""
        self.overruns.add(self.sim.k, lag_ns)
        self._overran = True

    def _take_feedback(self, f) -> None:
        """A feedback frame: the gain the hold corrects the horizon with (all 0: none).
        Frames share the command sequence; a gain this board cannot use is rejected."""
        if not self.seqcheck.accept(f.seq):
            return
        try:
            self.hold.feedback = HorizonFeedback.from_parameter(
                f.gain, self.sim.period, self.sim.rig.dv_limit)
        except FeedbackGainError:
            self.rejected['value'] = self.rejected.get('value', 0) + 1

    def apply(self) -> None:
        """The voltages of tick k, chosen as the tick starts (right after sample k's frame
        went out), from the commands received until now: the answer to sample k - 1 that
        comes later in the period is late, as on a real board and in plant_sim."""
        dv = self.hold.applied(self.sim.k, self.measured) if not self.clamped else np.zeros(2)
        self.applied = self.hold.source if not self.clamped else ZERO
        if self.safe:
            dv = np.zeros(2)
            self.applied = ZERO
        self._dv = dv

    def advance(self) -> None:
        """The end of tick k: the plant moves one period under the voltages :meth:`apply`
        chose (chosen now if it was not called this tick)."""
        if self._dv is None:
            self.apply()
        k, dv, self._dv = self.sim.k, self._dv, None
        if self.clamped:       # held centred: time runs, the platform does not move
            self.sim.k += 1
            return
        load = self.player.load(k) if self.scenario is not None else (0.0, 0.0)
        self.sim.advance(dv, load)


def summary(board: Board) -> dict:
    """The board's final counts, by name: its last log line for people, ``--summary``'s
    JSON file for programs."""
    h = board.hold
    return {'samples': board.sim.k, 'safe_state': board.safe, 'tripped_at': h.tripped_at,
            'newest_answered': h.newest_k, 'hold_periods': h.max_age,
            'rejected': dict(board.rejected), 'on_horizon': h.on_horizon,
            'horizon_longest_run': h.horizon_longest, 'horizon_corrected': h.corrected,
            'feedback': h.feedback is not None, 'overruns': board.overruns.count,
            'overrun_longest_ms': board.overruns.longest_ns / 1e6}


def _receive_queued(sock: socket.socket, board: Board) -> None:
    """Every datagram already queued on the board's socket, to ``board``."""
    while True:
        try:
            data, _ = sock.recvfrom(4096)
        except BlockingIOError:
            return
        board.receive(data)


def _addr(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(':')
    return host or '127.0.0.1', int(port)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog='board_emulator', description=__doc__.splitlines()[0])
    p.add_argument('--rig', default='')
    p.add_argument('--scenario', default='', help='load profile played on the board clock')
    p.add_argument('--bind', default='127.0.0.1:47800', help='board address (host:port)')
    p.add_argument('--computer', default='127.0.0.1:47801', help='where frames go')
    p.add_argument('--hold-periods', type=int, default=100,
                   help='samples a command is held before the safe state (docs/io-protocol.md)')
    p.add_argument('--overrun-periods', type=int, default=5, help='behind the wall clock by '
                   'more than this many periods, pause instead of catching up (an overrun, '
                   'flagged in the next frame)')
    p.add_argument('--duration', type=float, default=0.0, help='s of samples (0: forever)')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--summary', default='', help='write the board\'s final counts here as '
                   'JSON at exit (safe state, trip, hold, horizon, overruns; `maglev run '
                   '--emulator`: the run folder\'s board_emulator.json)')
    for name in ('drop', 'duplicate', 'reorder', 'corrupt', 'delay-ms', 'stuck-at',
                 'amp-fault-at'):
        p.add_argument(f'--{name}', type=float, default=-1.0 if name == 'amp-fault-at' else 0.0)
    p.add_argument('--stuck-channel', type=int, default=-1)
    p.add_argument('--sensor-fault', action='append', default=[], metavar='SPEC',
                   help='position-sensor fault KIND:CHANNEL:START:DURATION[:MAGNITUDE]')
    a = p.parse_args(argv)
    from maglev_msgs_py.node.parent import die_with_parent
    die_with_parent()        # started by `maglev run --emulator`: not outlive it
    rig = load_rig(a.rig or None)
    scenario = None
    if a.scenario:
        from .scenario import load_scenario
        scenario = load_scenario(a.scenario, rig)
    faults = Faults(a.drop, a.duplicate, a.reorder, a.corrupt, a.delay_ms, a.stuck_channel,
                    a.stuck_at, a.amp_fault_at, tuple(a.sensor_fault))
    board = Board(rig, a.seed, a.hold_periods, faults, scenario)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(_addr(a.bind))
    sock.setblocking(False)
    dest = _addr(a.computer)
    rng = random.Random(a.seed)
    held: bytes | None = None
    T = board.sim.period
    n = int(round(a.duration / T)) if a.duration else 0
    t0 = time.perf_counter()
    print(f'board_emulator: {a.bind} -> {a.computer}, {1 / T:g} Hz', flush=True)
    try:
        while not n or board.sim.k < n:
            lag = time.perf_counter() - (t0 + board.sim.k * T)    # this sample is due at ...
            if lag > a.overrun_periods * T:
                board.overran(int(lag * 1e9))
                t0 += lag                     # paused: the samples go on from now
            sample = board.sample()
            frame = encode_measurement(sample) if sample is not None else b''
            if not frame:
                pass
            elif rng.random() < faults.corrupt:
                i = rng.randrange(len(frame))
                frame = frame[:i] + bytes([frame[i] ^ 0xFF]) + frame[i + 1:]
            out = [] if not frame or rng.random() < faults.drop else [frame]
            if out and rng.random() < faults.duplicate:
                out.append(frame)
            if out and held is None and rng.random() < faults.reorder:
                held, out = out[0], out[1:]
            elif held is not None and out:
                out, held = out + [held], None
            if faults.delay_ms > 0:
                time.sleep(faults.delay_ms / 1e3)
            for f in out:
                sock.sendto(f, dest)
            _receive_queued(sock, board)      # what came until the tick starts ...
            board.apply()                     # ... is what it applies (answers to k - 1)
            deadline = t0 + (board.sim.k + 1) * T
            while (left := deadline - time.perf_counter()) > 0:   # the rest of the period
                select.select([sock], [], [], left)   # wakes at a command or the deadline
                _receive_queued(sock, board)
            board.advance()
    except KeyboardInterrupt:
        pass
    finally:
        sock.close()
        counts = summary(board)
        if a.summary:
            Path(a.summary).write_text(json.dumps(counts, indent=1) + '\n')
        print('board_emulator: ' + ', '.join(f'{k} {v}' for k, v in counts.items()),
              flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
