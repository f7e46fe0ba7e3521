"""The nonlinear zero-power rest (maglev_plant.statics) against the closed loop on the
nonlinear plant, and beside the linear prediction in the design report and the analysis."""
import numpy as np
import pytest
from numpy.testing import assert_allclose

from maglev_controller.design import design
from maglev_controller.gains import gains_of
from maglev_controller.report import format_report
from maglev_plant.linear import to_platform, zero_power_offset
from maglev_plant.model import PlantModel
from maglev_plant.scenario import scenario_from_dict
from maglev_plant.statics import NoEquilibrium, RestPredictor, zero_power_rest
from maglev_tools.analysis.metrics import OFFSET_TOLERANCE, format_summary, summarize
from maglev_tools.analysis.offline import simulate
from maglev_tools.analysis.offline_cli import series_of


@pytest.fixture(params=['default', 'heavy'])
def any_rig(request):
    return request.getfixturevalue('rig' if request.param == 'default' else 'heavy_rig')


def _settled(rig, res, seconds=1.0):
    """Platform (y, ψ) from the true sensor positions over the last ``seconds``."""
    n = int(seconds / rig.period)
    ya, yb = PlantModel(rig).sensor_positions(res.truth[-n:].T)
    return to_platform(rig, ya.mean(), yb.mean())


@pytest.mark.parametrize('force_y, torque_z', [(150.0, 0.0), (0.0, 20.0), (-60.0, 10.0)])
def test_the_simulated_rest_is_the_nonlinear_one_within_0_1_percent(any_rig, poles, force_y,
                                                                    torque_z):
    rig = any_rig
    sc = scenario_from_dict({'duration': 8.0, 'segments': [
        {'start': 0.5, 'force_y': force_y, 'torque_z': torque_z}]})
    res = simulate(rig, gains_of(design(rig, poles)), sc, seed=7)
    y, psi = _settled(rig, res)
    rest = zero_power_rest(rig, force_y, torque_z)
    lin_y, lin_psi = to_platform(rig, *zero_power_offset(rig, force_y, torque_z))
    if force_y:
        assert_allclose(y, rest.y, rtol=1e-3)
        assert abs(lin_y / rest.y - 1) > 2e-3         # the linear one is measurably off
    if torque_z:
        assert_allclose(psi, rest.psi, rtol=1e-3)
        assert abs(lin_psi / rest.psi - 1) > 2e-3


def test_the_rest_is_a_static_equilibrium_at_the_bias_current(rig):
    rest = zero_power_rest(rig, 120.0, -15.0)
    pm = PlantModel(rig, compiled=False)
    x = pm.equilibrium()
    x[0:5] = rest.pose
    dx = np.asarray(pm.derivative(x, 0.0, 0.0, 120.0, -15.0))
    assert_allclose(dx, 0.0, atol=1e-9)               # no motion, no current change
    assert rest.iterations <= 6


def test_no_load_rests_at_the_centre_and_the_rest_is_odd_in_the_lateral_load(rig):
    assert_allclose(zero_power_rest(rig).pose, 0.0, atol=1e-15)
    a, b = zero_power_rest(rig, 80.0), zero_power_rest(rig, -80.0)
    assert_allclose(a.y, -b.y, rtol=1e-9)


def test_a_load_beyond_the_stops_has_no_rest_and_the_predictor_says_so(rig):
    with pytest.raises(NoEquilibrium, match=r'F_y = 2000 N.*stops'):
        zero_power_rest(rig, 2000.0)
    p = RestPredictor(rig)(2000.0, 0.0)
    assert p.model == 'linear' and 'stops' in p.note


def test_the_design_report_puts_both_side_by_side(rig, poles):
    text = format_report(design(rig, poles))
    line = next(t for t in text.splitlines() if t.strip().startswith('F_y =  200.0 N'))
    rest = zero_power_rest(rig, 200.0)
    assert f'nonlinear {rest.y * 1e3:+.4f} mm' in line and 'linear -0.8580 mm' in line


def test_the_analysis_judges_the_offset_by_the_nonlinear_rest(rig, default_gains):
    """At 200 N the linear prediction is > 2 % off: the verdict holds by the nonlinear
    rest, and both are in the summary."""
    sc = scenario_from_dict({'duration': 6.0, 'segments': [{'start': 0.5, 'force_y': 200.0}]})
    m = summarize(series_of(simulate(rig, default_gains, sc, seed=3), rig), rig)
    seg = m['segments'][-1]
    assert seg['prediction'] == 'nonlinear'
    assert seg['linear_offset_error'] > OFFSET_TOLERANCE > 10 * seg['offset_error']
    assert m['verdict']['offset_ok']
    text = format_summary(m)
    assert 'predicted: the nonlinear rest; the linear model: y -0.8580 mm (' in text


def test_the_rest_predictor_keeps_its_newest_loads_only(rig):
    """Each load is solved once, and only the ``keep`` newest are held: memory stays flat
    however many loads a long live view sees."""
    pred = RestPredictor(rig, keep=3)
    first = pred(10.0, 0.0)
    assert pred(10.0, 0.0) is first                      # solved once
    for f in (20.0, 30.0, 40.0):
        pred(f, 0.0)
    again = pred(10.0, 0.0)                               # evicted: solved anew, the same
    assert again is not first and again.y == pytest.approx(first.y, rel=1e-12)
    assert pred(40.0, 0.0) is pred(40.0, 0.0)
