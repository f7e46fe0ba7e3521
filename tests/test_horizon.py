"""The predictive command horizon: the controller's prediction, the plant side's hold
that applies it, its wire form, and the ride-through it buys (offline, deterministic)."""
from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from maglev_controller.design import discretize
from maglev_controller.horizon import DEFAULT_SAMPLES, CommandPredictor, horizon_offsets
from maglev_controller.law import ZeroPowerLaw
from maglev_plant.linear import linear_model
from maglev_plant.scenario import load_scenario
from maglev_plant.watchdog import HORIZON_LAG, CommandHold, parse_command_faults
from maglev_tools.analysis.offline import simulate

NS = 1_000_000      # 1 ms period


@pytest.mark.parametrize('samples, expected', [
    (0, []), (3, [1, 2, 3]), (12, list(range(1, 11)) + [12]),
    (25, list(range(1, 11)) + [20, 25]), (300, list(range(1, 11)) + list(range(20, 301, 10)))])
def test_horizon_offsets(samples, expected):
    assert horizon_offsets(samples).tolist() == expected
    assert horizon_offsets(20, step=5).tolist() == list(range(1, 11)) + [15, 20]


def _hold_with_horizon():
    h = CommandHold(NS, max_age=5)
    h.offer(10 * NS, [1.0, -1.0])
    offs = np.array([1, 2, 4, 8])
    h.offer_horizon(10 * NS, offs, np.array([[2, 0], [3, 0], [5, 0], [9, 0]], float))
    return h


def test_hold_applies_the_horizon_interpolated_while_commands_are_missing():
    h = _hold_with_horizon()
    assert_allclose(h.applied(11), [1.0, -1.0])        # on time: the answer to 10
    got = [h.applied(k)[0] for k in range(12, 20)]     # answers to 11..18 never came
    assert_allclose(got, [2, 3, 4, 5, 6, 7, 8, 9])     # interpolated between the points
    assert h.on_horizon == 8 and h.horizon_longest == 8 and h.late == 8
    assert not h.tripped                               # older than max_age, but covered
    h.applied(20)                                      # answer to 19: beyond the horizon
    assert h.tripped and h.tripped_at == 20


def test_a_fresh_command_ends_the_horizon_run():
    h = _hold_with_horizon()
    h.applied(11), h.applied(12), h.applied(13)
    h.offer(13 * NS, [7.0, 7.0])
    assert_allclose(h.applied(14), [7.0, 7.0])
    assert h.horizon_run == 0 and h.horizon_longest == 2 and h.on_time == 2


def test_a_command_sent_without_its_horizon_rides_on_the_one_before():
    # the controller sends the command first: stopped before its horizon went out, the
    # newest command has none, and the previous horizon (one sample older) carries on
    h = _hold_with_horizon()
    h.offer(11 * NS, [4.0, 4.0])
    assert_allclose(h.applied(12), [4.0, 4.0])          # on time: the answer to 11
    assert_allclose(h.applied(13), [3.0, 0.0])          # answer to 12: horizon 10, offset 2
    assert h.on_horizon == 1


def test_a_horizon_much_older_than_the_newest_command_is_not_used():
    h = _hold_with_horizon()
    h.offer((10 + HORIZON_LAG + 1) * NS, [4.0, 4.0])    # newer command, no horizon of its own
    assert_allclose(h.applied(15), [4.0, 4.0])          # hold it, not the older prediction
    assert h.on_horizon == 0
    assert not h.offer_horizon(9 * NS, [1], [[0.0, 0.0]])   # older than the newest: refused


def test_without_a_horizon_the_watchdog_trips_as_before():
    h = CommandHold(NS, max_age=5)
    h.offer(10 * NS, [1.0, 1.0])
    h.offer_horizon(10 * NS, np.zeros(0, int), np.zeros((0, 2)))   # horizon off: no points
    for k in range(11, 16):
        h.applied(k)
    assert not h.tripped
    h.applied(16)
    assert h.tripped and h.tripped_at == 16


@pytest.mark.parametrize('spec', ['drop:1', 'stall:1:1', 'drop:-1:1', 'drop:1:0', 'drop:a:1'])
def test_bad_command_fault_specs_are_refused_with_the_fix(spec):
    with pytest.raises(ValueError, match='drop:START:DURATION'):
        parse_command_faults([spec], 1e-3)


def test_the_prediction_starts_with_the_laws_next_answers(rig, default_gains):
    """With no noise and no load, the prediction is the law run on the design model: its
    first point (the answer to k+1) equals the law's answer to the model's next state."""
    p = CommandPredictor(rig, default_gains, 20)
    law = ZeroPowerLaw(default_gains)
    z = np.array([0.01, -0.02, 1e-3, 2e-3, 0.0, 0.0, 1e-5, -2e-5])
    d = law.d
    u0 = law.update(z)
    h = p.predict(z, d, law)
    dm = discretize(linear_model(rig), default_gains.period)
    xi1 = dm.Phi @ np.concatenate([z, d]) + dm.Gam @ u0   # the design model, one sample on
    u1 = np.clip(-default_gains.K @ xi1, -default_gains.dv_limit, default_gains.dv_limit)
    assert_allclose(h[0], u1, rtol=1e-9, atol=1e-12)
    assert h.shape == (len(p.offsets), 2)


def test_the_prediction_expects_the_measurements_of_the_states_it_answers(rig,
                                                                         default_gains):
    """The measurements the prediction expects at its first point are those of the design
    model's next state ([Δi_a, Δi_b, y_a, y_b]), from which its first command is computed."""
    p = CommandPredictor(rig, default_gains, 20)
    law = ZeroPowerLaw(default_gains)
    z = np.array([0.01, -0.02, 1e-3, 2e-3, 0.0, 0.0, 1e-5, -2e-5])
    d = law.d
    u0 = law.update(z)
    meas = np.empty((len(p.offsets), 4))
    p.predict(z, d, law, meas)
    dm = discretize(linear_model(rig), default_gains.period)
    xi1 = dm.Phi @ np.concatenate([z, d]) + dm.Gam @ u0
    assert_allclose(meas[0], xi1[[0, 1, 6, 7]], rtol=1e-9, atol=1e-15)
    assert np.isfinite(meas).all()


def test_the_safe_state_predicts_zero(rig, default_gains):
    p = CommandPredictor(rig, default_gains)
    law = ZeroPowerLaw(default_gains)
    law.enter_safe_state()
    meas = np.empty((len(p.offsets), 4))
    assert not p.predict(np.full(8, 1e-3), np.ones(2), law, meas).any()
    assert np.isnan(meas).all()                  # nothing to follow on the plant side


def test_the_plant_side_feedback_is_the_laws_gains_on_the_deviation(default_gains):
    """No deviation: the horizon's command as it is. A position deviation: minus the law's
    position gains times it (the velocity estimate starts at zero), then the low-passed
    difference adds the velocity gains' share; clipped to the limit; a safe-state
    horizon (NaN) is applied unchanged."""
    from maglev_plant.horizon_feedback import HorizonFeedback, plant_side_gain
    K = default_gains.K
    fb = HorizonFeedback(plant_side_gain(K), 1e-3, limit=100.0, time_constant=0.0)
    offs = np.array([1, 2, 3])
    pred = np.zeros((3, 4))
    dv = np.array([1.0, -2.0])
    assert_allclose(fb.corrected(dv, np.zeros(4), offs, pred, 1), dv)
    fb.reset()
    e = np.array([0.0, 0.0, 1e-5, -2e-5])
    assert_allclose(fb.corrected(dv, e, offs, pred, 2), dv - K[:, 6:8] @ e[2:])
    got = fb.corrected(dv, 2 * e, offs, pred, 3)     # moved by e in one period: v = e / T
    assert_allclose(got, dv - K[:, 6:8] @ (2 * e[2:]) - K[:, 2:4] @ (e[2:] / 1e-3))
    fb.reset()
    assert_allclose(np.abs(fb.corrected(dv, 1e3 * e, offs, pred, 3)), 100.0)
    assert_allclose(fb.corrected(dv, e, offs, np.full((3, 4), np.nan), 2), dv)


def test_the_feedback_gain_parameter_is_twelve_values_and_all_zero_is_off(default_gains):
    from maglev_plant.horizon_feedback import (
        FeedbackGainError,
        HorizonFeedback,
        plant_side_gain,
    )
    assert HorizonFeedback.from_parameter([0.0] * 12, 1e-3, 100.0) is None
    g = plant_side_gain(default_gains.K)
    fb = HorizonFeedback.from_parameter(g.ravel().tolist(), 1e-3, 100.0)
    assert_allclose(fb.gain, g)
    for bad in ([1.0] * 11, [1.0] * 11 + [float('nan')]):
        with pytest.raises(FeedbackGainError, match='give 12 finite ones'):
            HorizonFeedback.from_parameter(bad, 1e-3, 100.0)


def test_the_hold_corrects_only_ticks_on_a_horizon_with_an_expectation():
    """CommandHold with a feedback: on time, the command as sent; on a horizon that
    carries expected measurements, the horizon's command minus the gain times the
    deviation (counted ``corrected``); on a horizon without one, the command as sent."""
    from maglev_plant.horizon_feedback import HorizonFeedback
    g = np.zeros((2, 6))
    g[0, 4] = g[1, 5] = 1000.0                    # V/m on y_a, y_b
    h = CommandHold(NS, 100, HorizonFeedback(g, 1e-3, 100.0, time_constant=0.0))
    h.offer(0, [1.0, 1.0])
    h.offer_horizon(0, [1, 2, 3], [[2, 2], [3, 3], [4, 4]], np.zeros((3, 4)))
    y = np.array([0.0, 0.0, 1e-3, -2e-3])
    assert_allclose(h.applied(1, y), [1, 1]) and h.corrected == 0      # on time
    assert_allclose(h.applied(2, y), [2 - 1, 2 + 2])                   # on the horizon
    assert h.corrected == 1
    h2 = CommandHold(NS, 100, HorizonFeedback(g, 1e-3, 100.0, time_constant=0.0))
    h2.offer(0, [1.0, 1.0])
    h2.offer_horizon(0, [1, 2, 3], [[2, 2], [3, 3], [4, 4]])          # no expectation
    assert_allclose(h2.applied(2, y), [2, 2]) and h2.corrected == 0


def _touchdowns(r) -> int:
    return int(np.sum(np.diff(r.touching.astype(int)) == 1))


@pytest.fixture(scope='module')
def step100():
    return load_scenario('step100')


@pytest.mark.parametrize('start, seed', [(0.3, 1), (1.7, 2), (2.5, 3), (4.1, 4)])
def test_a_100_ms_command_blackout_rides_through_on_the_horizon(rig, default_gains, step100,
                                                                 start, seed):
    """The issue's deterministic stall: the controller's answers (and horizons) never reach
    the plant for 100 ms, unloaded (0.3 s) or under 100 N. With the horizon: no touchdown,
    no trip, zero power returns. With plain hold (horizon 0) the same stall trips the
    watchdog and touches down. (150 ms rides through about half the time: docs/design.md.)"""
    kw = dict(seed=seed, duration=start + 1.8, command_drops=((start, 0.1),),
              watchdog_periods=100)
    r = simulate(rig, default_gains, step100, horizon=DEFAULT_SAMPLES, **kw)
    assert _touchdowns(r) == 0 and r.tripped_at is None
    assert r.on_horizon.sum() == 100
    i0 = rig.electromagnets.bias_current
    di = r.meas[-300:, 2] - r.meas[-300:, 3]             # zero power again at the end
    assert abs(di.mean()) < 0.01 * i0
    plain = simulate(rig, default_gains, step100, horizon=0, **kw)
    assert _touchdowns(plain) > 0 and plain.tripped_at is not None


@pytest.mark.parametrize('start, seed, lost, samples', [
    (0.51, 0, 0.15, 150), (0.6, 0, 0.15, 150), (1.8, 0, 0.15, 150), (2.1, 1, 0.15, 150),
    (3.0, 1, 0.3, 300)])
def test_plant_side_feedback_rides_through_what_the_horizon_alone_does_not(
        rig, default_gains, step100, start, seed, lost, samples):
    """Answers lost for 150 ms (and 300 ms on a 300-sample horizon) under the 100 N
    load, one of them 10 ms after the load's step: on the horizon alone the platform
    touches down in these cases; with the plant side's feedback on the deviation from the
    prediction (maglev_plant.horizon_feedback), no touchdown, no trip, and zero power
    returns."""
    kw = dict(seed=seed, duration=start + 2.5, command_drops=((start, lost),),
              horizon=samples, watchdog_periods=100)
    alone = simulate(rig, default_gains, step100, **kw)
    assert _touchdowns(alone) > 0
    r = simulate(rig, default_gains, step100, horizon_feedback=True, **kw)
    assert _touchdowns(r) == 0 and r.tripped_at is None
    assert r.on_horizon.sum() == round(lost * 1e3)
    i0 = rig.electromagnets.bias_current
    di = r.meas[-300:, 2] - r.meas[-300:, 3]
    assert abs(di.mean()) < 0.01 * i0


def test_the_prediction_at_zero_power_under_load_is_the_laws_own_answer(rig, default_gains,
                                                                       step100):
    """Settled at zero power under 100 N, the law answers ~0 V; the horizon's points must
    too (the load bias correction shifts the integrals, it gives no kick)."""
    from maglev_controller.observer import StateObserver
    from maglev_controller.sensor_check import SensorLimits
    from maglev_msgs_py.types import Measurement
    r = simulate(rig, default_gains, step100, seed=0, duration=3.0)
    obs, law = StateObserver(default_gains, SensorLimits.for_rig(rig)), ZeroPowerLaw(default_gains)
    p = CommandPredictor(rig, default_gains)
    for k in range(len(r.t)):                            # replay the run's measurements
        z, _ = obs.update(Measurement(0, r.meas[k]).vector())
        d = law.d
        law.update(z)
        p.observe(z)
    assert p.load[0] == pytest.approx(100.0, rel=0.05)
    h = p.predict(z, d, law)
    assert np.abs(h[:10]).max() < 2.0                    # V; the law itself: |u| < 1 V here
    assert np.abs(law.d).max() < 1.0


# ------------------------------------------------------------------ wire form
def _horizon(n=40, expected=False):
    from maglev_msgs_py.types import CommandHorizon
    rng = np.random.default_rng(3)
    offs = horizon_offsets(DEFAULT_SAMPLES)[:n]
    return CommandHorizon(12_345_678_901, offs * NS, rng.normal(size=(len(offs), 2)),
                          rng.normal(size=(len(offs), 4)) * 1e-3 if expected else None)


@pytest.mark.parametrize('expected', [False, True, False], ids=['dv', 'dv+expected', 'dv again'])
def test_horizon_wire_bytes_are_the_message_rclpy_reads(expected):
    """With and without the expected measurements, one after the other (the safe state
    sends none): each layout's bytes are the message rclpy reads, both ways."""
    from rclpy.serialization import deserialize_message, serialize_message
    from trajectory_msgs.msg import JointTrajectory

    from maglev_msgs_py.convert import (
        command_horizon_from_msg,
        command_horizon_from_wire,
        command_horizon_to_msg,
        command_horizon_to_wire,
    )
    h = _horizon(expected=expected)
    raw = command_horizon_to_wire(h)
    msg = deserialize_message(raw, JointTrajectory)
    assert msg == command_horizon_to_msg(h)
    assert len(msg.joint_names) == (6 if expected else 2)
    for back in (command_horizon_from_wire(raw),                       # our template
                 command_horizon_from_wire(serialize_message(msg)),     # rclpy's bytes
                 command_horizon_from_msg(msg)):
        assert back.stamp_ns == h.stamp_ns
        assert_allclose(back.offsets_ns, h.offsets_ns, rtol=0, atol=0)
        assert_allclose(back.dv, h.dv, rtol=0, atol=0)
        if expected:
            assert_allclose(back.expected, h.expected, rtol=0, atol=0)
        else:
            assert back.expected is None
    assert command_horizon_from_wire(command_horizon_to_wire(_horizon(0))).dv.shape == (0, 2)


def test_the_sample_offsets_of_one_layout_are_computed_once_and_shared():
    """Every horizon decoded from one layout shares its times, so the plant and the driver
    get one read-only offsets array per period; a horizon of writable times gets its own."""
    from maglev_msgs_py.convert import command_horizon_from_wire, command_horizon_to_wire
    from maglev_msgs_py.types import CommandHorizon
    raw = command_horizon_to_wire(_horizon())
    a, b = command_horizon_from_wire(raw), command_horizon_from_wire(raw)
    oa, ob = a.offsets(NS), b.offsets(NS)
    assert oa is ob and not oa.flags.writeable
    assert np.array_equal(oa, horizon_offsets(DEFAULT_SAMPLES)[:len(oa)])
    assert np.array_equal(a.offsets(2 * NS), np.rint(a.offsets_ns / (2 * NS)))
    own = CommandHorizon(0, np.array(a.offsets_ns), a.dv)       # writable: not cached
    got = own.offsets(NS)
    assert got is not oa and np.array_equal(got, oa)


@pytest.mark.parametrize('spoil, match', [
    (lambda m: setattr(m, 'joint_names', ['dv_b', 'dv_a']), 'joint_names'),
    (lambda m: setattr(m.points[3], 'positions', [1.0]), 'positions'),
    (lambda m: setattr(m.points[3], 'positions', [float('nan'), 0.0]), 'non-finite'),
    (lambda m: setattr(m.points[2].time_from_start, 'nanosec', 0), 'increase'),
])
def test_off_contract_horizons_are_refused_on_both_paths(spoil, match):
    from rclpy.serialization import serialize_message

    from maglev_msgs_py.convert import (
        InterfaceError,
        command_horizon_from_msg,
        command_horizon_from_wire,
        command_horizon_to_msg,
    )
    msg = command_horizon_to_msg(_horizon())
    spoil(msg)
    for decode, data in ((command_horizon_from_msg, msg),
                         (command_horizon_from_wire, serialize_message(msg))):
        with pytest.raises(InterfaceError, match=match):
            decode(data)


def test_every_fixed_byte_of_the_horizon_template_is_checked():
    """The template path reads only messages of its exact layout: a change of any byte
    outside the stamp and the positions is refused (None: the generic path reads it)."""
    from maglev_msgs_py import contract as c
    from maglev_msgs_py.wire import TrajectoryWire
    h = _horizon()
    w = TrajectoryWire(c.COMMAND_CHANNELS, c.FRAME_ID, h.offsets_ns)
    raw = w.encode(h.stamp_ns, h.dv)
    variable = set(range(4, 12))
    for off in w.offsets:
        variable.update(range(off, off + 16))
    for i in range(len(raw)):
        spoilt = bytearray(raw)
        spoilt[i] ^= 0x40
        got = w.decode(bytes(spoilt))
        if i in variable:
            assert got is not None, i
            assert got[0] != h.stamp_ns or not np.array_equal(got[1], h.dv), i
        else:
            assert got is None, i
    assert w.decode(raw[:-1]) is None and w.decode(raw + b'\0') is None


def test_a_horizon_layout_with_times_out_of_order_is_refused_on_the_template_path():
    from maglev_msgs_py.convert import (
        InterfaceError,
        command_horizon_from_wire,
        command_horizon_to_wire,
    )
    from maglev_msgs_py.types import CommandHorizon
    bad = CommandHorizon(NS, np.array([2, 1]) * NS, np.zeros((2, 2)))
    raw = command_horizon_to_wire(bad)        # the sender's layout becomes the template
    with pytest.raises(InterfaceError, match='increase'):
        command_horizon_from_wire(raw)
    good = _horizon()
    assert_allclose(command_horizon_from_wire(command_horizon_to_wire(good)).dv, good.dv)
