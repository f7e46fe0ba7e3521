"""Nonlinear plant model: equilibrium, forces, Jacobian vs the analytic model, convergence."""
import numpy as np
import pytest
from numpy.testing import assert_allclose

from maglev_plant.linear import PHYS, linear_model, zero_power_offset
from maglev_plant.model import PlantModel, Sensors
from maglev_plant.rig import rig_from_dict


def _reduction(a2: float):
    """Maps between the 14-state model and z_p = [Δi_a, Δi_b, ẏ_a, ẏ_b, y_a, y_b]."""
    P = np.zeros((6, 14))
    P[0, 10], P[0, 11], P[1, 12], P[1, 13] = 1, -1, 1, -1
    P[2, 5], P[2, 9], P[3, 5], P[3, 9] = 1, a2, 1, -a2
    P[4, 0], P[4, 4], P[5, 0], P[5, 4] = 1, a2, 1, -a2
    Q = np.zeros((14, 6))   # a right inverse that keeps common mode and roll at rest
    Q[10, 0], Q[11, 0], Q[12, 1], Q[13, 1] = .5, -.5, .5, -.5
    Q[5, 2], Q[9, 2], Q[5, 3], Q[9, 3] = .5, .5 / a2, .5, -.5 / a2
    Q[0, 4], Q[4, 4], Q[0, 5], Q[4, 5] = .5, .5 / a2, .5, -.5 / a2
    return P, Q


@pytest.fixture(params=['default', 'heavy'])
def flat_rig(request, rig, heavy_rig):
    """Rigs with h = 0: roll then decouples exactly, as the reduced model assumes."""
    d = (rig if request.param == 'default' else heavy_rig).to_dict()
    d['platform']['h'] = 0.0
    return rig_from_dict(d)


def test_equilibrium_is_stationary(rig):
    pm = PlantModel(rig)
    assert_allclose(pm.derivative(pm.equilibrium(), 0, 0, 0, 0), 0.0, atol=1e-12)


def test_coil_force_is_half_gamma_i2_over_g2(rig):
    pm = PlantModel(rig)
    x = pm.equilibrium()
    x[10], x[11] = 4.0, 2.0          # coil 1 pulls +y harder
    acc = pm.derivative(x, 0, 0, 0, 0)
    g, d = rig.gamma, rig.electromagnets.gap
    force = 0.5 * g * (16 - 4) / d ** 2
    # lateral accel of H from a force at the sensor point: M_h^-1 [F, 0, a2*F]
    assert force == pytest.approx(rig.k_i * 2.0)   # F = k_i·Δi exactly at y = 0
    mi = np.array(pm._mh_inv)
    assert acc[5] == pytest.approx(mi[0] @ [force, 0.0, rig.platform.a2 * force], rel=1e-12)


def test_numerical_jacobian_matches_linear_model(flat_rig):
    pm = PlantModel(flat_rig)
    x0 = pm.equilibrium()
    P, Q = _reduction(flat_rig.platform.a2)
    def f(x, u=(0.0, 0.0), w=(0.0, 0.0)):
        return np.array(pm.derivative(x, *u, *w))
    J = np.zeros((6, 6))
    for j in range(6):
        dx = Q[:, j] * 1e-7
        J[:, j] = P @ (f(x0 + dx) - f(x0 - dx)) / 2e-7
    B = np.column_stack([P @ (f(x0, (1e-3, 0)) - f(x0, (-1e-3, 0))) / 2e-3,
                         P @ (f(x0, (0, 1e-3)) - f(x0, (0, -1e-3))) / 2e-3])
    E = np.column_stack([P @ (f(x0, w=(1.0, 0)) - f(x0)), P @ (f(x0, w=(0, 1.0)) - f(x0))])
    lin = linear_model(flat_rig)
    p = list(PHYS)
    scale = np.abs(lin.A[np.ix_(p, p)]).max(axis=1, keepdims=True)
    assert_allclose(J / scale, lin.A[np.ix_(p, p)] / scale, atol=1e-6)
    assert_allclose(B, lin.B[p], rtol=1e-6, atol=1e-9)
    assert_allclose(E, lin.E[p], rtol=1e-6, atol=1e-9)


def test_zero_power_offset_formula(rig):
    ya, yb = zero_power_offset(rig, 100.0, 0.0)
    expected = -100.0 / (4 * abs(rig.permanent_magnets.K_y) + 4 * rig.k_b)
    assert ya == pytest.approx(expected) and yb == pytest.approx(expected)
    assert expected == pytest.approx(-0.429e-3, rel=2e-3)   # model-notes.md


def test_open_loop_unstable_near_30_rad_s(rig):
    unstable = [p.real for p in linear_model(rig).open_loop_poles() if p.real > 0]
    assert len(unstable) == 2
    assert all(25 < p < 35 for p in unstable)


def test_rk4_converges_with_fourth_order(rig):
    pm = PlantModel(rig)
    x0 = pm.equilibrium()
    x0[0], x0[2], x0[10] = 2e-4, 1e-3, 3.3

    def run(n):
        x = x0.copy()
        for _ in range(20):
            x = pm.step(x, 1e-3, 4.0, -2.0, 30.0, 5.0, substeps=n)
        return x
    ref = run(64)
    errs = [np.abs(run(n) - ref).max() for n in (2, 4, 8)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[0] / errs[1] > 10 and errs[1] / errs[2] > 10   # ~16 for RK4


def test_current_never_reverses(rig):
    pm = PlantModel(rig)
    x = pm.equilibrium()
    lowest = np.inf
    for _ in range(100):   # drive coil 2 down as hard as the amplifier can
        x = pm.step(x, 1e-3, 200.0, 0.0)
        lowest = min(lowest, x[10:14].min())
    assert lowest == 0.0          # the clamp was reached ...
    assert x[11] == 0.0           # ... and holds coil 2 at zero, never below


def test_touchdown_stop_holds_the_platform(rig):
    pm = PlantModel(rig)
    x = pm.equilibrium()
    for _ in range(500):   # uncontrolled: the platform falls onto a stop
        x = pm.step(x, 1e-3, 0.0, 0.0, 150.0, 0.0)
    ya, yb = pm.sensor_positions(x)
    assert pm.touching(x)
    assert max(abs(ya), abs(yb)) < rig.stops.lateral + 2e-4


def test_sensors_quantise_and_are_seeded(rig):
    pm = PlantModel(rig)
    x = pm.equilibrium()
    a, b = Sensors(rig, pm, seed=3), Sensors(rig, pm, seed=3)
    ca, cb = a.counts(x), b.counts(x)
    assert ca.dtype.kind == 'i'
    assert np.array_equal(ca, cb)
    si = a.to_si(ca)
    lsb_pos = a.lsb / rig.sensors.position_gain
    assert_allclose(si[:2] / lsb_pos, np.round(si[:2] / lsb_pos), atol=1e-9)
    noise = np.array([a.to_si(a.counts(x))[0] for _ in range(2000)])
    assert noise.std() == pytest.approx(rig.sensors.position_noise, rel=0.15)


def test_a_sensor_converted_with_another_gain_reads_scaled(rig):
    """The counts come from the sensors' true gains, the SI values from the calibration's
    (the rig file the software was given): a position sensor 8 % more sensitive than its
    calibration reads 8 % more; the currents, calibrated, read true."""
    d = rig.to_dict()
    d['sensors']['position_gain'] *= 1.08
    true = rig_from_dict(d, 'true')
    pm = PlantModel(true)
    x = pm.equilibrium()
    x[0] = 1e-3                                       # 1 mm to the side
    exact = {**d['sensors'], 'position_noise': 0.0, 'current_noise': 0.0}
    true = rig_from_dict({**d, 'sensors': exact}, 'true')
    read = Sensors(true, pm, calibration=rig).to_si(Sensors(true, pm).counts(x))
    right = Sensors(true, pm).to_si(Sensors(true, pm).counts(x))
    assert_allclose(read[:2], 1.08 * right[:2], rtol=2e-3)
    assert_allclose(read[2:], right[2:], rtol=0, atol=0)


def _write_map(tmp_path, rig, scale_y=1.0):
    """A tabulated map equal to the analytic law (per unit length), optionally scaled."""
    import yaml
    pm, span = rig.permanent_magnets, rig.platform.a2 - rig.platform.a1
    v = np.linspace(-0.01, 0.01, 21)
    w = np.linspace(-0.004, 0.004, 9)
    fy = [[float(-scale_y * (pm.K_y + pm.K_yz * wj) * vi / span) for wj in w] for vi in v]
    fz = [[float(-(pm.K_z * wj + 0.5 * pm.K_yz * vi * vi) / span) for wj in w] for vi in v]
    (tmp_path / 'map.yaml').write_text(yaml.safe_dump(
        {'v': v.tolist(), 'w': w.tolist(), 'f_y': fy, 'f_z': fz}))
    d = rig.to_dict()
    d['permanent_magnets']['map_file'] = 'map.yaml'
    (tmp_path / 'rig.yaml').write_text(yaml.safe_dump(d))
    return tmp_path / 'rig.yaml'


def test_tabulated_pm_map_reproduces_the_analytic_law(tmp_path, rig):
    from maglev_plant.rig import load_rig
    mapped = load_rig(_write_map(tmp_path, rig))
    assert mapped.pm_map is not None and mapped.digest() != rig.digest()
    x = PlantModel(rig).equilibrium()
    x[0], x[1], x[4], x[2] = 1e-3, 5e-4, 2e-3, 1e-3     # off-centre: coupling active
    a = PlantModel(rig).derivative(x, 0, 0, 0, 0)
    b = PlantModel(mapped).derivative(x, 0, 0, 0, 0)
    assert_allclose([b[5], b[9]], [a[5], a[9]], rtol=2e-3)   # lateral and yaw: linear in v
    assert_allclose(b, a, rtol=3e-2, atol=1e-9)   # heave: bilinear grid vs the v² coupling


def test_tabulated_map_errors_name_the_problem(tmp_path, rig):
    import yaml

    from maglev_plant.rig import RigConfigError, load_rig
    path = _write_map(tmp_path, rig)
    m = yaml.safe_load((tmp_path / 'map.yaml').read_text())
    m['v'] = m['v'][::-1]
    (tmp_path / 'map.yaml').write_text(yaml.safe_dump(m))
    with pytest.raises(RigConfigError, match='strictly ascending'):
        load_rig(path)
    m['v'] = m['v'][::-1]
    m['f_y'] = m['f_y'][:-1]
    (tmp_path / 'map.yaml').write_text(yaml.safe_dump(m))
    with pytest.raises(RigConfigError, match=r'f_y must be a finite 21x9 table'):
        load_rig(path)
    (tmp_path / 'map.yaml').unlink()
    with pytest.raises(RigConfigError, match='cannot read'):
        load_rig(path)


def test_controller_survives_a_stiffer_tabulated_magnet(tmp_path, rig, poles):
    """Design on the rig's K_y; the simulator uses a map 20 % more unstable laterally."""
    from maglev_controller.design import design
    from maglev_controller.gains import gains_of
    from maglev_plant.rig import load_rig
    from maglev_plant.scenario import scenario_from_dict
    from maglev_tools.analysis.offline import simulate
    mapped = load_rig(_write_map(tmp_path, rig, scale_y=1.2))
    gains = gains_of(design(rig, poles))
    gains = type(gains)(**{**gains.__dict__, 'rig_digest': mapped.digest()})
    sc = scenario_from_dict({'duration': 4.0, 'segments': [{'start': 0.5, 'force_y': 100.0}]})
    res = simulate(mapped, gains, sc, seed=2)
    tr = res.truth[-500:]
    assert np.all(np.abs(tr[:, 10] - tr[:, 11]) < 0.1)              # zero power holds
    K_y = 1.2 * rig.permanent_magnets.K_y                           # the map's slope
    expected = -100.0 / (4 * abs(K_y) + 4 * rig.k_b)
    assert tr[:, 0].mean() == pytest.approx(expected, rel=0.03)      # the real stiffness rules


def test_compiled_step_equals_the_python_model(rig):
    """maglev_plant.kernel (numba) against the Python reference, on and off the stops,
    with currents at zero and saturating commands."""
    from maglev_plant import kernel
    if not kernel.available:
        pytest.skip('numba not installed')
    fast, ref = PlantModel(rig), PlantModel(rig, compiled=False)
    assert fast.kernel_params is not None and ref.kernel_params is None
    rng = np.random.default_rng(0)
    scale = np.array([1e-3, 1e-4, 1e-3, 1e-3, 1e-3, 1e-2, 1e-3, 1e-2, 1e-2, 1e-2, 1, 1, 1, 1])
    for i in range(300):
        x = ref.equilibrium() + rng.standard_normal(14) * scale
        if i % 3 == 0:
            x[0] = 4.2e-3                       # pressed into a stop
        if i % 5 == 0:
            x[10] = 0.0                          # a coil at zero current
        args = (1e-3, *rng.uniform(-150, 150, 2), *rng.uniform(-200, 200, 2))
        assert_allclose(fast.step(x, *args), ref.step(x, *args), rtol=1e-12, atol=1e-15)


def test_a_written_rig_file_with_a_pm_map_stands_alone(tmp_path, rig):
    """write_rig_file (a run folder's rig.yaml, a sweep case's rig file) writes the map
    beside the file; read back elsewhere, it is the same rig."""
    from maglev_plant.files import write_rig_file
    from maglev_plant.rig import load_rig
    mapped = load_rig(_write_map(tmp_path, rig))
    out = tmp_path / 'elsewhere'
    out.mkdir()
    path = write_rig_file(mapped, out / 'case.rig.yaml', '# a header\n',
                          overrides={'loop': {'rate': 500.0}})
    back = load_rig(path)
    assert path.read_text().startswith('# a header\n')
    assert back.loop.rate == 500.0 and back.pm_map is not None
    assert back.pm_map.to_dict() == mapped.pm_map.to_dict()
