"""Sensor faults: the observer coasts through short ones, declares long ones, and the
controller then drives zero voltage (offline closed loop, no ROS; one lockstep graph run)."""
from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from maglev_controller.sensor_check import SensorLimits, SensorMonitor
from maglev_plant.scenario import load_scenario, resolve_scenario_path
from maglev_plant.sensor_faults import FaultSpecError, SensorFaults, parse_fault
from maglev_tools.analysis.offline import simulate


@pytest.fixture(scope='module')
def step100(rig):
    return load_scenario(resolve_scenario_path('step100'), rig)


@pytest.mark.parametrize('spec, fragment', [
    ('stuck:y_a:2', 'write KIND:CHANNEL:START:DURATION'),
    ('frozen:y_a:2:0', "kind 'frozen'"),
    ('stuck:i_1:2:0', "channel 'i_1'"),
    ('missing:y_a:2:0', "channel 'y_a'"),
    ('stuck:y_a:soon:0', 'are numbers'),
    ('stuck:y_a:-1:0', 'must be >= 0'),
    ('noise:y_a:1:0.1', 'needs a MAGNITUDE'),
])
def test_bad_fault_specs_name_the_problem(spec, fragment):
    with pytest.raises(FaultSpecError, match=fragment):
        parse_fault(spec)


def test_faults_act_on_the_counts_only_while_active():
    f = SensorFaults([parse_fault('stuck:y_a:1:0.5'), parse_fault('saturated:y_b:2:0'),
                      parse_fault('missing:all:3:0.1')], 1e6, 32767)
    c0 = np.array([10, 20, 1, 2, 3, 4])
    assert list(f.apply(0.5, c0)) == list(c0)
    assert f.apply(1.0, c0)[0] == 10
    assert f.apply(1.2, c0 + 5)[0] == 10            # frozen at the value it had at 1 s
    assert f.apply(1.6, c0 + 5)[0] == 15            # over
    assert f.apply(2.5, c0)[1] == 32767             # on the rail
    assert f.apply(3.05, c0) is None                # not delivered
    assert f.apply(3.2, c0) is not None


@pytest.mark.parametrize('scenario', ['step100', 'yaw20', 'mixed'])
def test_no_false_alarm_on_healthy_runs(rig, default_gains, scenario):
    sc = load_scenario(resolve_scenario_path(scenario), rig)
    r = simulate(rig, default_gains, sc)
    assert r.valid.all() and not r.fault.any()


@pytest.mark.parametrize('spec, within_s', [
    ('stuck:y_a:2.0:0', 0.040),         # 10 identical readings, then 20 invalid
    ('saturated:y_b:2.0:0', 0.030),
    ('noise:y_a:2.0:0:0.002', 0.040),
    ('missing:all:2.0:0.3', 0.200),    # missing_limit: 200 in a row
])
def test_long_faults_are_declared_and_the_controller_goes_safe(rig, default_gains, step100,
                                                              spec, within_s):
    r = simulate(rig, default_gains, step100, sensor_faults=(spec,))
    k = int(np.flatnonzero(r.fault)[0])
    assert 2.0 < r.t[k] <= 2.0 + within_s
    assert r.valid[:1999].all()                       # nothing flagged before the fault
    delivered = np.isfinite(r.meas[:, 0]) & (np.arange(len(r.t)) > k)
    assert_allclose(r.u[delivered], 0.0)          # zero voltage from the next sample on
    assert np.isfinite(r.truth).all()                 # the platform rests on the stops
    assert np.abs(r.truth[-1, 0]) < 1.2 * rig.stops.lateral


@pytest.mark.parametrize('spec', ['missing:all:2.0:0.012', 'noise:y_a:2.0:0.005:0.002',
                                  'saturated:y_a:2.0:0.008'])
def test_short_faults_are_coasted_through(rig, default_gains, step100, spec):
    r = simulate(rig, default_gains, step100, sensor_faults=(spec,))
    assert not r.fault.any()
    assert (~r.valid[2000:2020]).any() or 'missing' in spec   # it did coast
    assert np.abs(r.truth[:, 0]).max() < 1e-3                 # still levitating
    assert abs(r.meas[-1, 2] - r.meas[-1, 3]) < 0.03          # and back at zero power


def test_monitor_declares_a_run_of_missing_samples():
    m = SensorMonitor(SensorLimits(missing_limit=5))
    m.missing(4)
    m.check(np.zeros(2) + 1e-5, np.zeros(2))       # a sample arrived: the run restarts
    m.missing(4)
    assert not m.fault
    m.missing(1)
    assert m.fault and '5 measurement samples missing' in m.reason


def test_touchdown_is_not_a_sensor_fault():
    """Reading and prediction both at the stop: the model (no stops) does not hold there."""
    m = SensorMonitor(SensorLimits(contact_position=3.6e-3))
    rng = np.random.default_rng(0)
    for _ in range(100):
        y = np.array([4.0e-3, 1e-4]) + 2e-6 * rng.standard_normal(2)
        valid = m.check(y, np.array([-1e-3, 0.0]))       # predicted 5 mm: beyond the stop
        assert valid.all()
    assert not m.fault


def test_the_board_emulator_injects_the_same_sensor_faults(rig):
    from maglev_plant.emulator import Board, Faults
    b = Board(rig, faults=Faults(sensor=('saturated:y_b:0.002:0.002', 'missing:all:0.005:0.002')))
    frames = []
    for _ in range(8):
        frames.append(b.sample())
        b.advance()
    cmax = 2 ** (rig.sensors.adc_bits - 1) - 1
    assert [f.counts[1] == cmax if f else None for f in frames] == [
        False, False, True, True, False, None, None, False]
