"""Closed loop on the nonlinear plant (offline, no ROS): zero power under constant loads."""
import numpy as np
import pytest

from maglev_controller.design import design
from maglev_controller.gains import gains_of
from maglev_plant.linear import to_platform, zero_power_offset
from maglev_plant.scenario import scenario_from_dict
from maglev_tools.analysis.offline import simulate


def _final(res, rig, seconds=0.5):
    n = int(seconds / rig.period)
    tr = res.truth[-n:]
    di = np.array([tr[:, 10] - tr[:, 11], tr[:, 12] - tr[:, 13]]).mean(axis=1)
    ya = tr[:, 0] + rig.platform.a2 * tr[:, 4]
    yb = tr[:, 0] - rig.platform.a2 * tr[:, 4]
    return di, ya.mean(), yb.mean()


@pytest.mark.parametrize('which', ['default', 'heavy'])
@pytest.mark.parametrize('force_y, torque_z', [(100.0, 0.0), (0.0, 20.0), (-60.0, 10.0)])
def test_zero_power_under_constant_load(request, poles, which, force_y, torque_z):
    rig = request.getfixturevalue('rig' if which == 'default' else 'heavy_rig')
    gains = gains_of(design(rig, poles))
    sc = scenario_from_dict({'duration': 5.0, 'segments': [
        {'start': 0.5, 'force_y': force_y, 'torque_z': torque_z}]})
    res = simulate(rig, gains, sc, seed=7)
    di, ya, yb = _final(res, rig)
    i0 = rig.electromagnets.bias_current
    assert np.all(np.abs(di) < 0.01 * i0), di            # the current returned to zero
    pa, pb = zero_power_offset(rig, force_y, torque_z)
    y, psi = to_platform(rig, ya, yb)
    py, ppsi = to_platform(rig, pa, pb)
    if force_y:
        assert y == pytest.approx(py, rel=0.02)            # settled against the load
        assert np.sign(y) == -np.sign(force_y)            # toward the side the load comes from
    if torque_z:
        assert psi == pytest.approx(ppsi, rel=0.02)
    assert not res.saturated.any()
    assert np.max(np.abs(res.truth[:, 0])) < rig.stops.lateral


def test_offline_run_is_deterministic_for_a_seed(rig, default_gains):
    sc = scenario_from_dict({'duration': 0.3, 'segments': [{'start': 0.1, 'force_y': 50}]})
    a, b = simulate(rig, default_gains, sc, seed=1), simulate(rig, default_gains, sc, seed=1)
    c = simulate(rig, default_gains, sc, seed=2)
    assert np.array_equal(a.meas, b.meas) and np.array_equal(a.u, b.u)
    assert not np.array_equal(a.meas, c.meas)


@pytest.mark.parametrize('name', ['step100', 'mixed', 'yaw20'])
def test_compiled_loop_equals_the_python_loop(rig, default_gains, name):
    """The compiled driver runs the same kernels in the same order: identical results."""
    from maglev_plant.scenario import load_scenario
    sc = load_scenario(name, rig)
    a = simulate(rig, default_gains, sc, seed=3, duration=1.5, compiled=False)
    b = simulate(rig, default_gains, sc, seed=3, duration=1.5)
    for field in ('truth', 'meas', 'z_hat', 'u', 'load', 'saturated', 'valid', 'fault'):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field


def test_sensor_noise_drawn_in_one_block_is_the_per_sample_stream(rig):
    """The compiled loop draws all noise at once: the same numbers as sample by sample."""
    from maglev_plant.model import PlantModel, Sensors
    pm = PlantModel(rig)
    x = pm.equilibrium()
    one, block = Sensors(rig, pm, seed=5), Sensors(rig, pm, seed=5)
    z = block.rng.standard_normal((50, 6))
    assert np.array_equal(np.array([one.counts(x) for _ in range(50)]),
                          np.array([block.counts_for(x, zk) for zk in z]))


def test_compiled_loop_converts_with_the_calibration_as_the_python_loop(rig, default_gains):
    """A position sensor 30 % more sensitive than the rig file says: both loops convert the
    counts with the file's gain (the compiled one once used the true gain)."""
    from maglev_plant.rig import perturbed
    from maglev_plant.scenario import load_scenario
    hot = perturbed(rig, {'sensors.position_gain': 1.3 * rig.sensors.position_gain})
    sc = load_scenario('step100', rig)
    a = simulate(hot, default_gains, sc, seed=3, duration=1.5, compiled=False, calibration=rig)
    b = simulate(hot, default_gains, sc, seed=3, duration=1.5, calibration=rig)
    for field in ('truth', 'meas', 'z_hat', 'u'):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    calibrated = simulate(hot, default_gains, sc, seed=3, duration=1.5)
    assert not np.array_equal(b.meas, calibrated.meas)
