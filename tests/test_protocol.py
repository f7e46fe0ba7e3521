"""Rig I/O protocol and the board's logic (no ROS, no sockets)."""
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from maglev_plant.emulator import Board, Faults
from maglev_plant.protocol import (
    CMD_SIZE,
    FB_SIZE,
    FEEDBACK,
    MEAS_SIZE,
    SAFE_STATE,
    VERSION,
    CommandFrame,
    FeedbackFrame,
    MeasurementFrame,
    ProtocolError,
    SequenceCheck,
    decode_command,
    decode_feedback,
    decode_measurement,
    encode_command,
    encode_feedback,
    encode_measurement,
)
from maglev_plant.watchdog import HELD, ON_TIME


@given(seq=st.integers(0, 2**32 - 1), t=st.integers(0, 2**64 - 1),
       counts=st.lists(st.integers(-32768, 32767), min_size=6, max_size=6),
       status=st.integers(0, 63), applied=st.integers(0, 4))
def test_measurement_round_trip(seq, t, counts, status, applied):
    f = MeasurementFrame(seq, t, tuple(counts), status, applied)
    data = encode_measurement(f)
    assert len(data) == MEAS_SIZE == 36
    assert decode_measurement(data) == f


@given(seq=st.integers(0, 2**32 - 1), ans=st.integers(0, 2**32 - 1),
       dv=st.tuples(st.floats(-200, 200, width=32), st.floats(-200, 200, width=32)),
       enable=st.booleans())
def test_command_round_trip(seq, ans, dv, enable):
    f = CommandFrame(seq, ans, dv[0], dv[1], enable)
    data = encode_command(f)
    assert len(data) == CMD_SIZE == 36
    assert decode_command(data) == f


@given(n=st.integers(0, 100), base=st.integers(0, 2**32 - 1),
       dv=st.floats(-200, 200, width=32), y=st.floats(-1 / 128, 1 / 128, width=32),
       expected=st.booleans())
def test_command_with_horizon_round_trip(n, base, dv, y, expected):
    pts = tuple((j + 1 + j * (j > 10), dv, -dv) for j in range(n))
    exp = tuple((dv, -dv, y, -y) for _ in range(n)) if expected else ()
    f = CommandFrame(7, base, dv, -dv, True, base, pts, exp)
    data = encode_command(f)
    assert len(data) == CMD_SIZE + 28 * n
    assert decode_command(data) == f


@given(seq=st.integers(0, 2**32 - 1),
       gain=st.lists(st.floats(-1e6, 1e6, width=32), min_size=12, max_size=12))
def test_feedback_round_trip(seq, gain):
    f = FeedbackFrame(seq, tuple(gain))
    data = encode_feedback(f)
    assert len(data) == FB_SIZE == 60
    assert decode_feedback(data) == f


def test_a_non_finite_feedback_gain_and_mixed_point_flags_are_refused():
    import zlib
    body = struct.pack('<HBBI12f', 0x4C4D, VERSION, 3, 1, *([0.0] * 11 + [float('nan')]))
    with pytest.raises(ProtocolError, match='value'):
        decode_feedback(body + struct.pack('<I', zlib.crc32(body)))
    good = encode_command(CommandFrame(1, 1, 0.0, 0.0, True, 1, ((1, 0.0, 0.0), (2, 0.0, 0.0)),
                                       ((0.0,) * 4, (0.0,) * 4)))
    body = bytearray(good[:-4])
    body[32 + 2] = 0                          # point 0 without the flag, point 1 with it
    with pytest.raises(ProtocolError, match='flags'):
        decode_command(bytes(body) + struct.pack('<I', zlib.crc32(bytes(body))))


@pytest.mark.parametrize('pts', [((0, 1.0, 1.0),), ((2, 1.0, 1.0), (2, 1.0, 1.0)),
                                 ((1, float('inf'), 0.0),)])
def test_bad_horizon_points_are_refused(pts):
    with pytest.raises(ProtocolError, match='value'):
        decode_command(encode_command(CommandFrame(1, 1, 0.0, 0.0, True, 1, pts)))


@settings(max_examples=3000)
@given(st.binary(min_size=0, max_size=80))
def test_no_exception_but_protocol_error_escapes_the_decoders(data):
    for decode in (decode_measurement, decode_command, decode_feedback):
        try:
            decode(data)
        except ProtocolError as exc:
            assert exc.kind in ('length', 'magic', 'version', 'type', 'crc', 'value')


@pytest.mark.parametrize('mutate, kind', [
    (lambda b: b[:-1], 'length'),
    (lambda b: b'\x00\x00' + b[2:], 'magic'),
    (lambda b: b[:2] + b'\x07' + b[3:], 'version'),
    (lambda b: b[:3] + b'\x02' + b[4:], 'type'),
    (lambda b: b[:20] + bytes([b[20] ^ 1]) + b[21:], 'crc'),
])
def test_each_bad_frame_is_named(mutate, kind):
    good = encode_measurement(MeasurementFrame(1, 2, (1, 2, 3, 4, 5, 6)))
    with pytest.raises(ProtocolError) as exc:
        decode_measurement(mutate(good))
    assert exc.value.kind == kind


def test_an_applied_code_beyond_the_kinds_is_refused():
    with pytest.raises(ProtocolError, match='value: applied = 5'):
        decode_measurement(encode_measurement(MeasurementFrame(1, 2, (0,) * 6, 0, 5)))


def test_nan_voltage_is_refused():
    import zlib
    body = struct.pack('<HBBIIffB3xIHH', 0x4C4D, VERSION, 2, 1, 1, float('nan'), 0.0, 1, 0, 0,
                       0)
    data = body + struct.pack('<I', zlib.crc32(body))
    with pytest.raises(ProtocolError, match='value'):
        decode_command(data)


def test_sequence_check_counts_lost_duplicate_and_reordered():
    s = SequenceCheck()
    assert [s.accept(n) for n in (1, 2, 2, 5, 4, 6)] == [True, True, False, True, False, True]
    assert (s.lost, s.duplicate, s.out_of_order) == (2, 1, 1)


def _enabled(board, k, dv=(1.0, -1.0)):
    board.receive(encode_command(CommandFrame(k + 1, k, dv[0], dv[1], True)))


def test_board_holds_the_platform_until_enabled(rig):
    b = Board(rig)
    for _ in range(50):
        b.sample(); b.advance()
    assert b.clamped and np.allclose(b.sim.x, b.sim.model.equilibrium())


def test_board_drops_to_safe_state_when_the_computer_dies(rig):
    b = Board(rig, hold_periods=20)
    for k in range(100):          # a live computer answers every sample
        b.sample()
        _enabled(b, k)
        b.advance()
    assert not b.safe
    dead_at = b.sim.k
    while not b.safe and b.sim.k < dead_at + 100:   # then it goes silent
        b.sample(); b.advance()
    assert b.safe
    assert b.sim.k - dead_at <= 21              # within the configured hold periods
    assert b.sample().status & SAFE_STATE
    assert np.allclose(b.hold.applied(b.sim.k), 0.0)


def test_board_applies_the_horizon_when_the_computer_goes_silent(rig):
    """A second frame of the same answer carries the horizon; when frames stop, the board
    applies its points (not the held command) and drops to the safe state only after
    both the hold and the horizon are used up."""
    b = Board(rig, hold_periods=20)
    for k in range(50):
        b.sample()
        _enabled(b, k, (0.0, 0.0))
        b.advance()
    last = b.sim.k - 1
    pts = tuple((o, 0.5 * o, -0.5 * o) for o in range(1, 41))
    b.receive(encode_command(CommandFrame(51, last, 0.0, 0.0, True, last, pts)))   # next frame
    assert b.hold.newest_k == last and b.hold.stale == 0      # the second frame: no new answer
    while not b.safe and b.sim.k < last + 100:               # the computer goes silent
        b.sample()
        b.advance()
    assert b.safe and b.hold.tripped_at == last + 42           # horizon (40) used up, then trip
    assert b.hold.on_horizon == b.hold.horizon_longest == 40   # answers last+1 .. last+40


def test_board_takes_the_feedback_gain_and_corrects_the_horizon_with_it(rig):
    """A feedback frame sets the board's gain (its status says FEEDBACK from then on); on
    the horizon the board applies the point's command minus the gain times the deviation
    of what it measured from the point's expected measurement, and counts it; a zero gain
    turns it off again."""
    b = Board(rig, hold_periods=200)
    assert not b.sample().status & FEEDBACK
    b.advance()
    gain = [0.0] * 12
    gain[4] = 1000.0                              # dv_a per metre of y_a deviation
    b.receive(encode_feedback(FeedbackFrame(1, tuple(gain))))
    assert b.sample().status & FEEDBACK and b.hold.feedback is not None
    b.advance()
    for k in range(2, 50):
        b.sample()
        _enabled(b, k, (0.0, 0.0))
        b.advance()
    last = b.sim.k - 1
    pts = tuple((o, 1.0, 1.0) for o in range(1, 41))
    far = tuple((0.0, 0.0, 0.004, 0.0) for _ in pts)          # y_a expected 4 mm off
    b.receive(encode_command(CommandFrame(51, last, 0.0, 0.0, True, last, pts, far)))
    b.sample()
    b.advance()                                   # on time: the command itself
    b.sample()
    dv = b.hold.applied(b.sim.k, b.measured)      # the next tick runs on the horizon
    y_a = b.measured[2]
    assert b.hold.corrected == 1
    assert dv[0] == pytest.approx(1.0 - 1000.0 * (y_a - 0.004), abs=1e-6) and dv[1] == 1.0
    b.receive(encode_feedback(FeedbackFrame(52, (0.0,) * 12)))
    assert b.hold.feedback is None and not b.sample().status & FEEDBACK


def test_the_driver_sends_the_gain_until_the_board_reports_it(rig, default_gains):
    from maglev_plant.board_feedback import RESEND_SAMPLES, BoardFeedback
    from maglev_plant.horizon_feedback import plant_side_gain
    gain = plant_side_gain(default_gains.K).ravel().tolist()
    fb = BoardFeedback(gain, rig.period, rig.dv_limit)
    assert decode_feedback(fb.frame(9)) == FeedbackFrame(9, tuple(
        np.float32(g).item() for g in gain)) and fb.sent == 1
    assert fb.state(0) == 'not yet taken' and fb.state(FEEDBACK) == 'on'
    assert fb.resend_due(0, RESEND_SAMPLES) and not fb.resend_due(0, RESEND_SAMPLES + 1)
    assert not fb.resend_due(FEEDBACK, RESEND_SAMPLES)
    off = BoardFeedback([0.0] * 12, rig.period, rig.dv_limit)
    assert off.frame(1) is None and off.state(0) == 'off' and not off.resend_due(0, 0)


def test_a_pause_of_the_board_clock_is_counted_and_flagged_in_the_next_frame_only(rig):
    from maglev_plant.protocol import OVERRUN
    b = Board(rig)
    assert not b.sample().status & OVERRUN
    b.advance()
    b.overran(40_000_000)
    assert b.sample().status & OVERRUN
    b.advance()
    assert not b.sample().status & OVERRUN
    assert b.overruns.count == 1 and b.overruns.longest_ns == 40_000_000
    assert b.overruns.first == ['1@40.0ms']                  # before sample 1


def test_board_rejects_and_counts_bad_command_frames(rig):
    b = Board(rig)
    b.receive(b'\x00' * 5)
    good = encode_command(CommandFrame(1, 0, 1.0, 1.0, True))
    b.receive(good[:-1] + bytes([good[-1] ^ 0xFF]))
    b.receive(good)
    b.receive(good)   # duplicate
    assert b.rejected == {'length': 1, 'crc': 1}
    assert b.seqcheck.duplicate == 1


def test_stuck_sensor_fault_freezes_one_channel(rig):
    b = Board(rig, faults=Faults(stuck_channel=0, stuck_at=0.0))
    for k in range(30):
        b.sample()
        _enabled(b, k, (50.0, 50.0))
        b.advance()
    assert len({b.sample().counts[0] for _ in range(3)}) == 1


def test_io_wiring_and_offsets_from_the_rig_file(rig_dict, rig):
    """The emulator wired as the rig file says, the driver's mapping undoes it exactly."""
    from maglev_plant.emulator import Board
    from maglev_plant.model import Sensors
    from maglev_plant.rig import RigConfigError, rig_from_dict
    wired = dict(rig_dict, io={'channels': ['i_3', 'y_b', 'i_1', 'y_a', 'i_4', 'i_2'],
                               'offsets': [12, -40, 0, 7, 3, -2]})
    r = rig_from_dict(wired)
    assert r.digest() == rig.digest()                       # wiring is not physics
    plain, board = Board(rig, seed=3), Board(r, seed=3)
    raw = board.sample().counts
    expect = plain.sample().counts
    assert list(r.io.to_signals(raw)) == list(expect)
    assert raw[3] == expect[0] + 7 and raw[1] == expect[1] - 40
    si = Sensors(r, board.sim.model).to_si(r.io.to_signals(raw))
    assert abs(si[0]) < 1e-4 and abs(si[2] - rig.electromagnets.bias_current) < 0.05
    for bad, msg in (({'channels': ['y_a'] * 6}, 'list each'),
                     ({'offsets': [0.5] * 6}, 'six integers'), ({'gain': 1}, 'unknown')):
        with pytest.raises(RigConfigError, match=msg):
            rig_from_dict(dict(rig_dict, io=bad))


def test_sequence_numbers_wrap_around():
    s = SequenceCheck()
    top = SequenceCheck.MOD - 2
    assert [s.accept(n % SequenceCheck.MOD) for n in range(top, top + 5)] == [True] * 5
    assert s.k == top + 4 and s.last == 2 and s.lost == 0       # unwrapped: keeps increasing
    assert s.accept(1) is False and s.out_of_order == 1         # older, across the wrap


@pytest.mark.parametrize('forged', [2 ** 32 - 1, 2 ** 31, 10 ** 6, 700])
def test_one_forged_frame_far_ahead_does_not_stop_the_stream(forged):
    s = SequenceCheck()
    for n in range(1, 601):
        assert s.accept(n)
    assert not s.accept(forged)                          # taken, it would make 601.. "old"
    assert all(s.accept(n) for n in range(601, 1001))
    assert (s.k, s.lost, s.jumps, s.resyncs) == (1000, 0, 1, 0)


def test_a_run_of_frames_elsewhere_resyncs_forward_and_counts_the_gap():
    s = SequenceCheck(window=50, resync=3)
    assert all(s.accept(n) for n in range(1, 101))
    assert [s.accept(n) for n in (2000, 2001, 2002, 2003)] == [False, False, True, True]
    assert (s.k, s.lost, s.jumps, s.resyncs) == (2003, 1901, 0, 1)


def test_a_restarted_sender_is_followed_without_going_back():
    s = SequenceCheck(window=50, resync=3)
    assert all(s.accept(n) for n in range(1, 501))
    assert [s.accept(n) for n in (1, 2, 3, 4)] == [False, False, True, True]
    assert s.k == 502 and s.resyncs == 1 and s.out_of_order == 0 and s.jumps == 0


def test_a_forged_frame_a_little_ahead_costs_at_most_the_resync():
    s = SequenceCheck(window=50, resync=3)
    assert all(s.accept(n) for n in range(1, 101))
    assert s.accept(140)                                  # inside the window: taken
    got = [s.accept(n) for n in range(101, 111)]          # the real stream, now "older"
    assert got[:2] == [False, False] and all(got[2:])    # back on it after 3 in a row
    assert s.k == 140 + 1 + 7 and s.resyncs == 1          # on by one, then 104..110


def test_every_frame_says_what_the_board_applied_at_the_sample_before(rig):
    """The board's frame k + 1 reports tick k (1 + watchdog code): zero while it holds the
    platform centred, on time while answered, the horizon, then zero in the safe state."""
    from maglev_plant.watchdog import HORIZON, ON_TIME, ZERO
    b = Board(rig, hold_periods=5)
    got = [b.sample().applied]                  # frame 0: no tick before it
    b.advance()
    for k in range(1, 20):
        got.append(b.sample().applied)
        _enabled(b, k, (0.0, 0.0))
        b.advance()
    last = b.sim.k - 1
    b.receive(encode_command(CommandFrame(last + 2, last, 0.0, 0.0, True, last,
                                          ((1, 0.0, 0.0), (2, 0.0, 0.0)))))
    for _ in range(12):                         # silent: the horizon, held, then safe
        got.append(b.sample().applied)
        b.advance()
    got.append(b.sample().applied)
    codes = [g - 1 for g in got[1:]]             # codes[k]: tick k
    assert got[0] == 0                           # frame 0: no tick before it
    assert codes[0:2] == [ZERO] * 2              # clamped; then no answer to sample 0 sent
    assert codes[2:21] == [ON_TIME] * 19         # the answers to samples 1..19
    assert codes[21:23] == [HORIZON] * 2         # the two horizon points
    assert codes[-1] == ZERO and b.safe          # held 5 ticks, then the safe state


def test_an_answer_that_comes_after_the_boards_tick_started_is_late(rig):
    """The board chooses tick k's voltages as the tick starts (its frame sent): the answer
    to sample k - 1 arriving later in that period is not applied on time, as in plant_sim."""
    on_time = Board(rig, hold_periods=50)
    late = Board(rig, hold_periods=50)
    for k in range(30):
        for b in (on_time, late):
            b.sample()
        if k:
            _enabled(on_time, k - 1)       # before the tick: applied on time
        for b in (on_time, late):
            b.apply()
        if k:
            _enabled(late, k - 1)          # the same answer, just after the tick started
        for b in (on_time, late):
            b.advance()
    assert on_time.hold.late == 0 and on_time.hold.on_time == 29
    assert late.hold.on_time == 0 and late.hold.late == 28   # tick 1: clamped, no command yet
    assert on_time.applied == ON_TIME and late.applied == HELD


def test_the_emulator_writes_its_final_counts_by_name(rig):
    """For programs and tests, instead of its last log line: the board's counts as JSON."""
    import json

    from maglev_plant.emulator import summary
    b = Board(rig, hold_periods=20)
    for k in range(60):                  # answered for 30 samples, then silent
        b.sample()
        if k < 30:
            _enabled(b, k)
        b.advance()
    got = json.loads(json.dumps(summary(b)))       # as the emulator writes it at exit
    assert got['samples'] == 60 and got['safe_state'] and got['hold_periods'] == 20
    assert got['newest_answered'] == 29 and 29 < got['tripped_at'] <= 29 + 21
    assert got['overruns'] == 0 and not got['feedback']
