"""Identification from periodic records (offline, no ROS): the sampled linearised plant
against the simulator, the recovery of a rig whose values differ from the input's, and the
records it refuses."""
import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from maglev_controller.probe import Probe
from maglev_plant.linear import linear_model
from maglev_plant.paths import share_path
from maglev_plant.scenario import scenario_from_dict
from maglev_tools.analysis.offline import simulate
from maglev_tools.analysis.response import excitation
from maglev_tools.identify.fit import fit
from maglev_tools.identify.model import NAMES, linearised, rig_with, values_of
from maglev_tools.identify.record import Signals, spectra
from maglev_tools.identify.spectra import IdentifyError, averaged

T = 1e-3
# up to ±20 %, several at once (mass, J_z, K_y, C_y, Γ, gap, R, the position sensors' gain)
CHANGE = np.array([1.15, 0.85, 1.2, 0.8, 1.1, 0.9, 1.2, 1.08])


def _signals(true, gains, scenario, probe, seed=3, calibration=None) -> Signals:
    """An offline run of ``true`` with the gains of another rig, as a bag would give it
    (the counts converted with ``calibration``'s sensor gains: the rig file's)."""
    res = simulate(true, gains, scenario, seed=seed, probe=probe, calibration=calibration)
    m = res.meas
    outputs = np.column_stack([m[:, 2] - m[:, 3], m[:, 4] - m[:, 5], m[:, 0], m[:, 1]])
    ex = excitation(res.probe)
    bins = np.unique(np.concatenate([np.asarray(b) for b in ex.bins_of.values()]))
    return Signals(np.column_stack([res.u + res.probe, res.load]), outputs,
                   np.ones(len(outputs), bool), ex.start, ex.period, T, bins)


@pytest.fixture(scope='module')
def true_run(rig, default_gains):
    true = rig_with(rig, values_of(rig) * CHANGE, 'true')
    doc = yaml.safe_load(open(share_path('maglev_plant', 'scenarios', 'identify.yaml')))
    sc = scenario_from_dict({**doc, 'duration': 30.0})     # the shipped one is 60 s
    return true, _signals(true, default_gains, sc, Probe.make('ab', 5.0, T, start=1000, seed=1),
                          calibration=rig)


def test_the_linearised_plant_holds_the_design_models_lateral_modes(rig):
    """The 14-state linearisation of the simulator's plant has the 8-state design model's
    unstable lateral and yaw poles (within 3 %: roll, left out of the design model,
    shifts them a little) and the passive roll mode near 5 Hz besides."""
    A, B, C = linearised(rig)
    ev = np.linalg.eigvals(A)
    unstable = np.sort(ev[ev.real > 1].real)
    design = np.sort([p.real for p in linear_model(rig).open_loop_poles() if p.real > 1])
    assert_allclose(unstable, design, rtol=0.03)
    roll = np.sqrt(4 * rig.permanent_magnets.K_z * rig.platform.b ** 2 / rig.platform.J_x)
    assert np.min(np.abs(np.abs(ev) - roll)) < 0.05 * roll


def test_a_rig_20_percent_off_is_recovered(rig, true_run):
    """30 s (13 periods used) of the identification scenario and a 5 V probe on both axes,
    the loop running the input rig's gains on a plant whose seven values differ by up to
    20 %: each value within 1 % (the damping C_y within its confidence interval, about
    ±15 %: the loop's own damping dominates the lateral modes), every true value inside
    its 95 % interval but C_y's within 1.5 of it."""
    true, s = true_run
    est = fit(rig, spectra(s), T)
    truth = values_of(true)
    err = est.values / truth - 1.0
    for name, e, h, v in zip(NAMES, err, est.half_width, truth):
        if name == 'C_y':
            assert abs(e * v) < 1.5 * h and h < 0.25 * abs(v), (name, e, h)
        else:
            assert abs(e) < 0.01, (name, e)
    assert est.chi2_reduced < 2.0


def test_a_load_that_does_not_repeat_is_refused(rig, true_run):
    _, s = true_run
    noisy = s.inputs.copy()
    noisy[:, 2] += np.random.default_rng(0).normal(0, 1.0, len(noisy))
    with pytest.raises(IdentifyError, match='does not repeat'):
        spectra(Signals(noisy, s.outputs, s.ok, s.start, s.period, T, s.probe_bins))


def test_too_few_periods_applied_on_time_are_refused(true_run):
    _, s = true_run
    ok = s.ok.copy()
    ok[s.start + 2000 * np.arange(13) + 500] = False   # a late answer in every period
    with pytest.raises(IdentifyError, match='at least 4'):
        averaged(s.inputs, s.outputs, ok, s.start, s.period, s.probe_bins, T)


def test_several_records_are_fitted_together(rig, true_run):
    """Two records of the same rig (here the two halves of one, 7 periods each, the first
    two of each left out) identify as one: the values within 1.5 % (C_y within 1.5 times
    its interval), the intervals about the whole record's (10 periods against 12)."""
    from maglev_tools.identify.spectra import Spectra
    true, s = true_run
    half = s.start + 7 * s.period
    first = Signals(s.inputs[:half], s.outputs[:half], s.ok[:half], s.start, s.period, T,
                    s.probe_bins)
    shift = slice(half - s.start, None)        # the second half from its own first period
    second = Signals(s.inputs[shift], s.outputs[shift], s.ok[shift], s.start, s.period, T,
                     s.probe_bins)
    both = Spectra.combine([spectra(first), spectra(second)])
    assert both.periods == 10
    est = fit(rig, both, T)
    whole = fit(rig, spectra(s), T)
    for name, v, h, want, hw in zip(NAMES, est.values, est.half_width, values_of(true),
                                    whole.half_width):
        if name == 'C_y':
            assert abs(v - want) < 1.5 * h, (name, v, h)
        else:
            assert abs(v / want - 1.0) < 0.015, (name, v / want - 1.0)
        assert 0.7 * hw < h < 2.0 * hw, name


def test_the_position_gain_is_fixed_against_the_currents_but_one_common_scale_hardly_is(rig):
    """Why the current sensors are the reference (docs/identification.md). With the
    currents calibrated, a 5 % position-gain error changes the measured signals by 5 %
    (k_i enters both the force and the back-EMF), as much as the other values do. One
    common 5 % factor on Γ, R, mass, J_z, K_y, C_y and both sensor gains changes them by
    about a quarter of that (only through the roll coupling and gravity, whose values are
    kept from the input rig): with the current gain free as well, the fit would lean on
    values it does not identify."""
    from maglev_tools.identify.model import response
    f = np.array([0.5, 2.0, 7.5, 31.0, 120.0])
    cal = rig.sensors.position_gain
    G = response(rig, f, T, cal)
    size = np.abs(G).max(axis=0)

    def change(scale, current_gain=1.0):
        G2 = response(rig_with(rig, values_of(rig) * scale), f, T, cal)
        G2[:, :2] *= current_gain                 # current sensors reading more
        return np.max(np.abs(G2 - G) / size)
    lam = 1.05
    common = change(np.array([lam] * 5 + [1.0, lam, lam]), lam)      # the gap stays
    position = change(np.r_[np.ones(7), lam])
    assert_allclose(position, 0.05, rtol=0.05)
    assert common < 0.3 * position
