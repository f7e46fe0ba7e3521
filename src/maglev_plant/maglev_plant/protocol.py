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
VERSION = 2              # 2: the command frame carries the command horizon
T_MEASUREMENT, T_COMMAND = 1, 2
N_CHANNELS = 6           # y_a, y_b, i1, i2, i3, i4 (converter counts)

# status flags of a measurement frame
AMP_FAULT, STOP_SWITCH, OVERCURRENT, SAFE_STATE, ENABLED = 1, 2, 4, 8, 16

_MEAS = struct.Struct('<HBBIQ6hHH')      # + uint32 crc
_CMD = struct.Struct('<HBBIIffB3xIHH')   # + points + uint32 crc
_POINT = struct.Struct('<HHff')          # offset [samples], reserved, dv_a, dv_b [V]
MAX_POINTS = 100
MEAS_SIZE = _MEAS.size + 4
CMD_SIZE = _CMD.size + 4                 # without horizon points; + 12 bytes per point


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
    body += b''.join(_POINT.pack(int(o), 0, a, b) for o, a, b in f.horizon)
    return body + _crc(body)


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
    pts = tuple((o, a, b) for o, _, a, b in
                (_POINT.unpack_from(data, _CMD.size + j * _POINT.size) for j in range(n)))
    offs = [p[0] for p in pts]
    if not all(abs(x) < 1e6 for p in pts for x in p[1:]) or \
            any(o < 1 for o in offs) or any(b <= a for a, b in zip(offs, offs[1:])):
        raise ProtocolError('value', 'horizon points: offsets must increase from 1 and '
                            'voltages be finite')
    return CommandFrame(v[3], v[4], v[5], v[6], bool(v[7]), v[8], pts)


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
