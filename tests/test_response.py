"""The loop measured with a probe at the plant input (offline): the multisine, the margins
read from a loop known at its bins, and the measured loop of the nonlinear plant beside
the design's prediction (with the probe in the law's delay state, and without)."""
import numpy as np
import pytest
from numpy.testing import assert_allclose

from maglev_controller.probe import Multisine, Probe, ProbeError
from maglev_controller.verify import loop_margins, loop_response
from maglev_plant.scenario import scenario_from_dict
from maglev_tools.analysis.offline import simulate
from maglev_tools.analysis.response import (
    ResponseError,
    excitation,
    margins,
    measure,
    measure_record,
)

T = 1e-3


def test_the_multisine_is_periodic_bounded_and_excites_only_its_bins():
    s = Multisine(1000, (3, 10, 40), amplitude=2.0, seed=4)
    one = s.values()
    assert abs(np.max(np.abs(one)) - 2.0) < 1e-12
    assert s.at(7) == s.at(1007) == one[7]
    spectrum = np.abs(np.fft.rfft(one))
    assert set(np.flatnonzero(spectrum > 1e-9 * spectrum.max())) == {3, 10, 40}
    assert_allclose(s.frequencies_hz(T), [3.0, 10.0, 40.0])


@pytest.mark.parametrize('make, match', [
    (lambda: Multisine(1000, (0, 5), 1.0), 'bins'),
    (lambda: Multisine(1000, (5, 500), 1.0), 'Nyquist'),
    (lambda: Multisine(1000, (9, 5), 1.0), 'ascending'),
    (lambda: Multisine(1000, (5,), float('nan')), 'amplitude'),
    (lambda: Probe({'c': Multisine(1000, (5,), 1.0)}), "axes: \\['c'\\]"),
    (lambda: Probe.make('c', 1.0, T), "axes: 'c'"),
    (lambda: Probe.make('a', 60.0, T, limit=102.0), 'more than half the actuator limit'),
    (lambda: Probe({'a': Multisine(1000, (5,), 1.0), 'b': Multisine(500, (5,), 1.0)}),
     'one period'),
])
def test_a_probe_that_cannot_be_made_says_why(make, match):
    with pytest.raises(ProbeError, match=match):
        make()


@pytest.mark.parametrize('channel', [0, 1])
def test_margins_read_at_the_bins_are_the_designs(default_design, channel):
    """The reader of margins, on the design's own loop at a probe's bins, gives what the
    design's eigenvalue and dense-frequency checks give."""
    sig = Multisine.log_spaced(2000, 40, 0.5, 450.0, T, 5.0)
    got = margins(sig.frequencies_hz(T), loop_response(default_design, channel,
                                                       sig.frequencies_hz(T)))
    want = loop_margins(default_design, channel)
    assert got['phase_margin_deg'] == pytest.approx(want['phase_margin_deg'], abs=0.5)
    assert got['crossover_hz'] * 2 * np.pi == pytest.approx(want['crossover_rad_s'], rel=0.02)
    assert got['gain_margin_lower'] == pytest.approx(want['gain_margin_lower'], rel=0.02)
    assert got['gain_margin_upper'] == pytest.approx(want['gain_margin_upper'], rel=0.02)


@pytest.mark.parametrize('axis', ['a', 'b'])
def test_the_measured_loop_of_the_nonlinear_plant_is_the_design(rig, default_design,
                                                                default_gains, axis):
    """12 periods of a 5 V multisine on one axis of the offline loop, the probe in the
    law's delay state (ZeroPowerLaw.add_probe). Measured over 5 noise seeds (the nonlinear
    plant against the linear design model): |L| within 1.3 dB up to 30 Hz and 1.8 dB up to
    160 Hz but at the passive roll mode near 5 Hz (not in the design model), the phase
    within 7 deg there; the phase margin within 5 deg of the design's, the gain margins
    within 0.7 dB (docs/analysis.md, "Loop frequency response")."""
    sig = Multisine.log_spaced(2000, 40, 0.5, 450.0, T, 5.0, seed=1)
    sc = scenario_from_dict({'duration': 14 * 2.0, 'segments': []})
    res = simulate(rig, default_gains, sc, seed=3, probe=Probe({axis: sig}))
    ch = 'ab'.index(axis)
    assert np.array_equal(res.probe[:, 1 - ch], np.zeros(len(res.t)))
    r = measure(res.u[:, ch], res.probe[:, ch], sig, T, skip=2)
    assert r.periods == 12 and r.coherence.min() > 0.93
    pred = loop_response(default_design, ch, r.freq_hz)
    err_db = 20 * np.log10(np.abs(r.loop / pred))
    err_deg = np.degrees(np.angle(r.loop / pred))
    roll = (r.freq_hz > 3.5) & (r.freq_hz < 6.5)
    low, mid = (r.freq_hz <= 30) & ~roll, (r.freq_hz > 30) & (r.freq_hz <= 160)
    assert np.max(np.abs(err_db[low])) < 1.5 and np.max(np.abs(err_deg[low])) < 8.0
    assert np.max(np.abs(err_db[mid])) < 2.0 and np.max(np.abs(err_deg[mid])) < 8.0
    got, want = margins(r.freq_hz, r.loop), loop_margins(default_design, ch)
    assert got['phase_margin_deg'] == pytest.approx(want['phase_margin_deg'], abs=6.0)
    for key in ('gain_margin_lower', 'gain_margin_upper'):
        assert abs(20 * np.log10(got[key] / want[key])) < 1.0, key


def test_without_the_probe_in_the_delay_state_the_loop_is_not_the_designs(
        rig, default_design, default_gains, monkeypatch):
    """The probe added behind the law's back (its delay state the output without it): the
    upper gain margin then comes out ~1.5-2.5 dB low, as measured before add_probe."""
    from maglev_controller.law import ZeroPowerLaw
    sig = Multisine.log_spaced(2000, 40, 0.5, 450.0, T, 5.0, seed=1)
    sc = scenario_from_dict({'duration': 14 * 2.0, 'segments': []})
    # the plant gets u + r, the law keeps u
    monkeypatch.setattr(ZeroPowerLaw, 'add_probe', lambda self, r: self.d + r)
    res = simulate(rig, default_gains, sc, seed=3, probe=Probe({'a': sig}))
    r = measure(res.u[:, 0], res.probe[:, 0], sig, T, skip=2)
    got, want = margins(r.freq_hz, r.loop), loop_margins(default_design, 0)
    assert 20 * np.log10(got['gain_margin_upper'] / want['gain_margin_upper']) < -1.0


def test_too_few_periods_are_refused():
    sig = Multisine(100, (1, 2), 1.0)
    with pytest.raises(ResponseError, match='at least 3'):
        measure(np.zeros(250), np.zeros(250), sig, T)


def test_two_axes_probed_at_once_get_disjoint_bins_and_each_its_loop(rig, default_design,
                                                                     default_gains):
    """Both axes at once (alternate frequencies of one log-spaced set; ~31 each, the low
    bins coincide): read back from the record alone (start, period, bins), each loop's
    margins are the design's within the one-axis tolerances."""
    probe = Probe.make('ab', 5.0, T, start=500, seed=1)
    a, b = probe.signals['a'], probe.signals['b']
    assert not set(a.bins) & set(b.bins) and len(a.bins) >= 30 and len(b.bins) >= 30
    sc = scenario_from_dict({'duration': 0.5 + 14 * 2.0, 'segments': []})
    res = simulate(rig, default_gains, sc, seed=3, probe=probe)
    assert np.array_equal(res.probe[:500], np.zeros((500, 2)))
    ex = excitation(res.probe)
    assert (ex.start, ex.period, ex.bins_of) == (500, 2000, {'a': a.bins, 'b': b.bins})
    got = measure_record(res.u, res.probe, T, skip=2)
    for axis in 'ab':
        r = got[axis]
        assert r.periods == 12 and r.coherence.min() > 0.9
        m, want = margins(r.freq_hz, r.loop), loop_margins(default_design, 'ab'.index(axis))
        assert m['phase_margin_deg'] == pytest.approx(want['phase_margin_deg'], abs=6.0)
        for key in ('gain_margin_lower', 'gain_margin_upper'):
            assert abs(20 * np.log10(m[key] / want[key])) < 1.0, key


def test_the_excitation_is_read_from_a_record_with_gaps():
    """Rows missing from the record (NaN: no probe message) are left out of the period
    check and filled from the other periods; a few samples clipped at the limit are found
    and named (their periods are then left out); a probe that does not repeat is
    refused."""
    sig = Multisine(100, (1, 3, 7), 2.0, seed=2)
    probe = np.zeros((1000, 2))
    probe[200:, 1] = np.resize(sig.values(), 800)
    holed = probe.copy()
    holed[[250, 420, 999]] = np.nan
    ex = excitation(holed)
    assert (ex.start, ex.period, ex.bins_of) == (200, 100, {'b': (1, 3, 7)})
    assert_allclose(ex.fill(holed), probe, atol=1e-15)
    clipped = holed.copy()                  # less added at the actuator limit: 3 samples
    clipped[[300, 555, 777], 1] *= 0.5
    ex = excitation(clipped)
    assert (ex.start, ex.period) == (200, 100)
    assert set(np.flatnonzero(ex.deviant(clipped))) == {300, 555, 777}
    rng = np.random.default_rng(0)
    with pytest.raises(ResponseError, match='does not repeat'):
        excitation(rng.standard_normal((1000, 2)))
    with pytest.raises(ResponseError, match='zero throughout'):
        excitation(np.zeros((1000, 2)))


def test_the_probe_stays_within_the_limit_and_out_of_the_safe_state(default_gains):
    """What the law applies with a probe: the sum clipped at the actuator limit, and zero
    once the safe state is latched (a probe never drives a platform that is let down)."""
    from maglev_controller.law import ZeroPowerLaw
    law = ZeroPowerLaw(default_gains)
    own = law.update(np.zeros(8))
    lim = default_gains.dv_limit
    assert_allclose(law.add_probe(np.array([2.0, -3.0])), own + [2.0, -3.0])
    assert_allclose(law.add_probe(np.array([10 * lim, -10 * lim])), [lim, -lim])
    law.enter_safe_state()
    assert_allclose(law.update(np.zeros(8)), [0.0, 0.0])
    assert_allclose(law.add_probe(np.array([5.0, 5.0])), [0.0, 0.0])
