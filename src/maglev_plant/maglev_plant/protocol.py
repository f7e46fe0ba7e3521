"""Rig I/O protocol (no ROS): UDP frames between the computer and the real-time I/O board.

See docs/io-protocol.md. Little endian, fixed size, CRC-32 (zlib) over everything before
it. ``decode_*`` never raises anything but :class:`ProtocolError`, whose ``kind`` names
the rejection (counted by the driver).
"""
from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

MAGIC = 0x4C4D           # 'ML'
VERSION = 3              # 2: the command frame carries the command horizon; 3: its points
#                          the expected measurements, and the feedback frame
T_MEASUREMENT, T_COMMAND, T_FEEDBACK = 1, 2, 3
N_CHANNELS = 6           # y_a, y_b, i1, i2, i3, i4 (converter counts)

# status flags of a measurement frame
AMP_FAULT, STOP_SWITCH, OVERCURRENT, SAFE_STATE, ENABLED = 1, 2, 4, 8, 16
FEEDBACK = 32            # the board holds a feedback gain (a feedback frame was taken)
OVERRUN = 64             # the board's sample clock paused before this sample (it fell behind:
#                          an emulator's overrun, not a result about the loop)

_MEAS = struct.Struct('<HBBIQ6hHH')      # + uint32 crc
_CMD = struct.Struct('<HBBIIffB3xIHH')   # + points + uint32 crc
# offset [samples], flags (POINT_EXPECTED), dv_a, dv_b [V], the expected measurement
# di_a, di_b [A], y_a, y_b [m] (0 without the flag)
_POINT = struct.Struct('<HHff4f')
POINT_EXPECTED = 1
_FB = struct.Struct('<HBBI12f')          # + uint32 crc: the plant-side feedback gain
MAX_POINTS = 100
MEAS_SIZE = _MEAS.size + 4
CMD_SIZE = _CMD.size + 4                 # without horizon points; + 28 bytes per point
FB_SIZE = _FB.size + 4


class ProtocolError(ValueError):
    """A datagram is not a valid frame; ``kind`` is one of the rejection counters."""

    def __init__(self, kind: str, detail: str) -> None:
        super().__init__(f'{kind}: {detail}')
        self.kind = kind


# what the board applied during the sample before a frame's (its ``applied`` field): 0 not
# reported (a board that does not say: the field was reserved, 0), else 1 + the code of
# maglev_plant.watchdog.APPLIED_KINDS (1 on time, 2 horizon, 3 held, 4 zero)
APPLIED_NOT_REPORTED, APPLIED_MAX = 0, 4


@dataclass(frozen=True)
class MeasurementFrame:
    seq: int                       # board sample number
    board_time_ns: int             # board clock at the sample
    counts: tuple[int, ...]        # 6 signed converter counts
    status: int = 0
    applied: int = APPLIED_NOT_REPORTED   # what sample seq - 1 applied: 1 + its code


@dataclass(frozen=True)
class CommandFrame:
    seq: int                       # computer's own frame counter
    answers: int                   # the measurement seq this command answers
    dv_a: float                    # V
    dv_b: float                    # V
    enable: bool = False
    horizon_base: int = 0          # the measurement seq the horizon was predicted at
    horizon: tuple[tuple[int, float, float], ...] = ()   # (offset ≥ 1, dv_a, dv_b) [V]
    # per point, the measurement the prediction expects (di_a, di_b [A], y_a, y_b [m]);
    # empty: none sent
    expected: tuple[tuple[float, float, float, float], ...] = ()


@dataclass(frozen=True)
class FeedbackFrame:
    """The plant side's feedback gain (maglev_plant.horizon_feedback): rows dv_a, dv_b over
    [di_a, di_b, vy_a, vy_b, y_a, y_b], row-major; all 0: none."""

    seq: int                       # computer's frame counter (shared with the commands)
    gain: tuple[float, ...]        # 12 values [V/A, V*s/m, V/m]


def horizon_frame(last: CommandFrame, seq: int, offsets, dv, expected=None) -> CommandFrame:
    """The second frame of the answer ``last``: its command again with the horizon's first
    ``MAX_POINTS`` points (sample ``offsets``, ``dv`` (n, 2) [V]) and, if given, the
    measurements they expect (``expected`` (n, 4))."""
    pts = tuple((int(o), float(a), float(b)) for o, (a, b) in zip(offsets[:MAX_POINTS], dv))
    exp = () if expected is None else tuple(tuple(float(x) for x in e)
                                            for e in expected[:len(pts)])
    return CommandFrame(seq, last.answers, last.dv_a, last.dv_b, True, last.answers, pts, exp)


def _crc(body: bytes) -> bytes:
    return struct.pack('<I', zlib.crc32(body) & 0xFFFFFFFF)


def encode_measurement(f: MeasurementFrame) -> bytes:
    body = _MEAS.pack(MAGIC, VERSION, T_MEASUREMENT, f.seq & 0xFFFFFFFF, f.board_time_ns,
                      *f.counts, f.status, f.applied)
    return body + _crc(body)


def encode_command(f: CommandFrame) -> bytes:
    if len(f.horizon) > MAX_POINTS:
        raise ValueError(f'{len(f.horizon)} horizon points; at most {MAX_POINTS}')
    body = _CMD.pack(MAGIC, VERSION, T_COMMAND, f.seq & 0xFFFFFFFF, f.answers & 0xFFFFFFFF,
                     f.dv_a, f.dv_b, 1 if f.enable else 0, f.horizon_base & 0xFFFFFFFF,
                     len(f.horizon), 0)
    if f.expected and len(f.expected) != len(f.horizon):
        raise ValueError(f'{len(f.expected)} expected measurements for {len(f.horizon)} points')
    exp = f.expected or ((0.0,) * 4,) * len(f.horizon)
    flag = POINT_EXPECTED if f.expected else 0
    body += b''.join(_POINT.pack(int(o), flag, a, b, *e) for (o, a, b), e in zip(f.horizon, exp))
    return body + _crc(body)


def encode_feedback(f: FeedbackFrame) -> bytes:
    if len(f.gain) != 12:
        raise ValueError(f'{len(f.gain)} feedback gains; 12 expected')
    body = _FB.pack(MAGIC, VERSION, T_FEEDBACK, f.seq & 0xFFFFFFFF, *f.gain)
    return body + _crc(body)


def frame_type(data: bytes) -> int | None:
    """The type byte of a datagram (None if too short to have one); not a check."""
    return data[3] if isinstance(data, (bytes, bytearray)) and len(data) >= 4 else None


def _check(data: bytes, size: int, ftype: int, step: int = 0) -> None:
    """Length (``size``, or ``size + n·step`` with n ≤ MAX_POINTS), magic, version, type,
    CRC."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise ProtocolError('length', f'not bytes: {type(data).__name__}')
    extra = len(data) - size
    if extra != 0 and not (step and 0 < extra <= MAX_POINTS * step and extra % step == 0):
        raise ProtocolError('length', f'{len(data)} bytes, expected {size}'
                            + (f' + {step}·n' if step else ''))
    magic, version, t = struct.unpack_from('<HBB', data)
    if magic != MAGIC:
        raise ProtocolError('magic', f'0x{magic:04x}')
    if version != VERSION:
        raise ProtocolError('version', f'{version}, expected {VERSION}')
    if t != ftype:
        raise ProtocolError('type', f'{t}, expected {ftype}')
    if _crc(bytes(data[:-4])) != bytes(data[-4:]):
        raise ProtocolError('crc', 'checksum mismatch')


def decode_measurement(data: bytes) -> MeasurementFrame:
    _check(data, MEAS_SIZE, T_MEASUREMENT)
    v = _MEAS.unpack_from(data)
    if v[12] > APPLIED_MAX:
        raise ProtocolError('value', f'applied = {v[12]}, at most {APPLIED_MAX}')
    return MeasurementFrame(v[3], v[4], tuple(v[5:11]), v[11], v[12])


def decode_command(data: bytes) -> CommandFrame:
    _check(data, CMD_SIZE, T_COMMAND, _POINT.size)
    v = _CMD.unpack_from(data)
    if not all(abs(x) < 1e6 for x in v[5:7]):    # also refuses NaN/Inf
        raise ProtocolError('value', f'voltages {v[5:7]} out of range')
    n = v[9]
    if _CMD.size + n * _POINT.size + 4 != len(data):
        raise ProtocolError('length', f'{n} horizon points in a frame of {len(data)} bytes')
    raw = [_POINT.unpack_from(data, _CMD.size + j * _POINT.size) for j in range(n)]
    pts = tuple((p[0], p[2], p[3]) for p in raw)
    flags = {p[1] for p in raw}
    offs = [p[0] for p in pts]
    if not all(abs(x) < 1e6 for p in raw for x in p[2:]) or \
            any(o < 1 for o in offs) or any(b <= a for a, b in zip(offs, offs[1:])):
        raise ProtocolError('value', 'horizon points: offsets must increase from 1 and '
                            'values be finite')
    if len(flags) > 1 or not flags <= {0, POINT_EXPECTED}:
        raise ProtocolError('value', f'horizon point flags {sorted(flags)}: all 0 or all '
                            f'{POINT_EXPECTED}')
    expected = tuple(tuple(p[4:8]) for p in raw) if flags == {POINT_EXPECTED} else ()
    return CommandFrame(v[3], v[4], v[5], v[6], bool(v[7]), v[8], pts, expected)


def decode_feedback(data: bytes) -> FeedbackFrame:
    _check(data, FB_SIZE, T_FEEDBACK)
    v = _FB.unpack_from(data)
    if not all(abs(x) < 1e9 for x in v[4:16]):    # also refuses NaN/Inf
        raise ProtocolError('value', 'feedback gains must be finite')
    return FeedbackFrame(v[3], tuple(v[4:16]))


class SequenceCheck:
    """Sequence numbers of one sender's frames (32 bits on the wire, wrapping around).

    A frame is taken if its number is 1 to ``window`` ahead of the last one taken (the
    numbers skipped are counted ``lost``); the same number again is a ``duplicate``, an
    older one ``out_of_order``. A number further ahead, or far behind, is a ``jump``: one
    forged or corrupt frame with an extreme number must not make every later frame look
    old. Only ``resync`` frames in a row, each one after the other, move the sequence to
    a new place (a board restarted, or a link down for longer than ``window``); the
    frames of that run before the last are lost. ``k`` is the unwrapped number of the last
    frame taken (it never goes back; after a resync backwards it goes on by one), so a
    run longer than 2**32 frames keeps increasing stamps.
    """

    MOD = 2 ** 32

    def __init__(self, window: int = 50, resync: int = 3) -> None:
        if window < 1 or resync < 2:
            raise ValueError(f'SequenceCheck: window = {window} must be >= 1 and resync = '
                             f'{resync} >= 2')
        self.window, self.resync_after = window, resync
        self.last: int | None = None          # wire number of the last frame taken
        self.k: int | None = None             # its unwrapped number
        self.lost = self.duplicate = self.out_of_order = self.jumps = self.resyncs = 0
        self.offset = 0                       # wire number - unwrapped number (mod 2**32)
        self._run: list[tuple[int, bool]] = []   # consecutive numbers outside the window

    def wire(self, k: int) -> int:
        """The wire number of the frame whose unwrapped number is ``k``."""
        return (k + self.offset) % self.MOD

    def accept(self, seq: int) -> bool:
        """True if the frame numbered ``seq`` is taken (``k`` then says which it is)."""
        seq %= self.MOD
        if self.last is None:
            self.last, self.k, self.offset = seq, seq, 0
            return True
        ahead = (seq - self.last) % self.MOD
        if ahead == 0:
            self.duplicate += 1
            return False
        if ahead <= self.window:
            self._run.clear()
            self.lost += ahead - 1
            self.last, self.k = seq, self.k + ahead
            return True
        if self._run and seq != (self._run[-1][0] + 1) % self.MOD:
            self._run.clear()
        older = ahead >= self.MOD - self.window        # a little older: reordered, replayed
        self._run.append((seq, older))
        if len(self._run) < self.resync_after:
            if older:
                self.out_of_order += 1
            else:
                self.jumps += 1
            return False
        run, self._run = self._run[:-1], []
        for _, was_older in run:              # those frames were real after all: lost
            if was_older:
                self.out_of_order -= 1
            else:
                self.jumps -= 1
        self.resyncs += 1
        forward = ahead < self.MOD // 2
        step = ahead if forward else 1        # a restart (backwards): go on by one
        self.lost += (ahead - 1) if forward else len(run)
        self.last, self.k = seq, self.k + step
        self.offset = (seq - self.k) % self.MOD
        return True
