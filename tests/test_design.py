"""Controller/observer design: exact pole placement, separation, margins, checks, gains."""
import dataclasses

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from maglev_controller.design import (
    DesignError,
    PoleSetError,
    design,
    load_poles,
    pole_set_from_dict,
)
from maglev_controller.gains import GainsError, load_gains, write_gains
from maglev_controller.verify import closed_loop
from maglev_plant.linear import linear_model
from maglev_plant.rig import rig_from_dict


def _sorted(z):
    z = np.asarray(z)
    return z[np.lexsort((np.round(z.imag, 9), np.round(z.real, 9)))]


def test_state_feedback_places_exactly_the_requested_poles(default_design):
    d = default_design
    zc, zo = d.requested_z()
    achieved = np.linalg.eigvals(d.model.Phi - d.model.Gam @ d.K)
    assert_allclose(_sorted(achieved), _sorted(zc), atol=1e-9)
    obs = np.linalg.eigvals(d.model.Phi_m - d.L @ d.model.C_m @ d.model.Phi_m)
    assert_allclose(_sorted(obs), _sorted(zo), atol=1e-9)


def test_requested_poles_are_the_exp_of_the_s_plane_set(default_design, poles):
    zc, _ = default_design.requested_z()
    s = np.array(poles.controller + poles.delay)
    assert_allclose(np.log(zc) * 1000.0, s, atol=1e-9)


def test_closed_loop_with_observer_separates(default_design):
    """Plant + observer + integrators + delay: eigenvalues are the union of both designs,
    up to the first-order-hold approximation of the current inside a sample."""
    zc, zo = default_design.requested_z()
    eig = np.linalg.eigvals(closed_loop(default_design))
    assert eig.shape == (14,)
    assert np.max(np.abs(eig)) < 1.0
    assert default_design.report['separation_error'] < 1e-3
    for z in np.concatenate([zc, zo]):
        assert np.min(np.abs(eig - z)) < 1e-3


def test_design_on_second_rig(heavy_rig, poles):
    d = design(heavy_rig, poles)
    assert d.report['controller_error'] < 1e-9
    assert d.report['closed_loop_spectral_radius'] < 1.0


@pytest.mark.parametrize('channel', [0, 1])
def test_margins_are_positive_and_consistent(default_design, channel):
    m = default_design.report['margins'][channel]
    assert m['stable']
    assert 0.0 < m['gain_margin_lower'] < 1.0 < m['gain_margin_upper']
    assert 20.0 < m['phase_margin_deg'] < 90.0
    assert m['delay_margin_s'] > 1e-3    # survives more than one extra sample of delay
    A, b, c = closed_loop(default_design, channel)
    for k, stable in ((m['gain_margin_lower'] * 1.05, True), (m['gain_margin_lower'] * 0.95, False),
                      (m['gain_margin_upper'] * 0.95, True),
                      (m['gain_margin_upper'] * 1.05, False)):
        assert (np.max(np.abs(np.linalg.eigvals(A + k * np.outer(b, c)))) < 1.0) == stable


def test_zero_power_offset_is_reported(default_design, rig):
    per_n = default_design.report['offset_per_newton_m']
    assert per_n == pytest.approx(-1.0 / (4 * abs(rig.permanent_magnets.K_y) + 4 * rig.k_b))


def _poles(**over):
    base = {'controller': ['-45+35j', '-45-35j', '-45+35j', '-45-35j', -250, -250, -5, -5],
            'delay': [-1500, -1500], 'observer': ['-250+150j', '-250-150j'] * 2}
    base.update(over)
    return base


@pytest.mark.parametrize('over, fragment', [
    ({'controller': [-5] * 3 + [-6] * 5}, 'repeats -5 3 times'),
    ({'controller': [-5, -5, -5, -6, -7, -8, -9, -10]}, 'at most 2 times'),
    ({'controller': [5, -6, -7, -8, -9, -10, -11, -12]}, 'is not stable'),
    ({'controller': [0, -6, -7, -8, -9, -10, -11, -12]}, 'is not stable'),
    ({'controller': ['-45+35j', -6, -7, -8, -9, -10, -11, -12]}, 'has no conjugate'),
    ({'controller': [-5, -6]}, 'controller needs a list of 8 poles'),
    ({'observer': ['fast', -1, -2, -3]}, "cannot read 'fast' as a pole"),
    ({'delay': [-1, float('nan')]}, 'is not finite'),
])
def test_invalid_pole_sets_are_rejected(over, fragment):
    with pytest.raises(PoleSetError, match=fragment.replace('+', r'\+').replace('(', r'\(')):
        pole_set_from_dict(_poles(**over), 'poles.yaml')


def test_poles_that_cannot_be_placed_accurately_raise(rig):
    ps = pole_set_from_dict(_poles(controller=['-100+60j', '-100-60j'] * 2 + [-120, -120, -3, -3]))
    with pytest.raises(PoleSetError, match='poles not achieved'):
        design(rig, ps)


def test_uncontrollable_and_unobservable_models_raise(rig, poles):
    lin = linear_model(rig)
    with pytest.raises(DesignError, match='not controllable'):
        design(rig, poles, model=dataclasses.replace(lin, B=np.zeros_like(lin.B)))
    A = lin.A.copy()
    A[6:8, 2:4] = 0.0   # positions no longer follow the velocities
    with pytest.raises(DesignError, match='not (controllable|observable)'):
        design(rig, poles, model=dataclasses.replace(lin, A=A))


def test_bad_rate_raises(rig, poles):
    with pytest.raises(DesignError, match='rate'):
        design(rig, poles, rate=-5)


def test_gains_file_round_trip_and_rig_check(tmp_path, default_design, rig, heavy_rig):
    p = tmp_path / 'gains.yaml'
    write_gains(default_design, p)
    g = load_gains(p, rig)
    assert_allclose(g.K, default_design.K)
    assert_allclose(g.L, default_design.L)
    with pytest.raises(GainsError, match="designed for rig 'default-200kg'"):
        load_gains(p, heavy_rig)
    d = rig.to_dict(); d['loop']['rate'] = 500.0
    with pytest.raises(GainsError, match='designed at 1000 Hz'):
        load_gains(p, rig_from_dict(d))
    data = yaml.safe_load(p.read_text()); data['K'] = [[1, 2]]
    p.write_text(yaml.safe_dump(data))
    with pytest.raises(GainsError, match='K must be a finite 2x10 matrix'):
        load_gains(p)
    p.write_text('format: something-else\n')
    with pytest.raises(GainsError, match='not a gains file'):
        load_gains(p)


def test_shipped_poles_file_loads():
    ps = load_poles()
    assert len(ps.controller) == 8 and len(ps.delay) == 2 and len(ps.observer) == 4
