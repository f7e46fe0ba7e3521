"""The platform on a track in the graph (issue 21): a lockstep `maglev run` of a scenario
with a track and a motion, whose /truth carries x and the speed, and which agrees with the
offline simulation of the same scenario and seed as the graph does at rest."""
from __future__ import annotations

import json

import pytest
import yaml
from numpy.testing import assert_allclose
from rigprocs import fresh_env, maglev

from maglev_controller.gains import load_gains
from maglev_plant.scenario import load_scenario
from maglev_tools.analysis.metrics import summarize
from maglev_tools.analysis.offline import simulate
from maglev_tools.analysis.offline_cli import series_of
from maglev_tools.analysis.pipeline import analyze_bag, rig_of
from maglev_tools.bag.read import read_bag


def test_a_lockstep_run_on_a_track_is_the_offline_simulation(tmp_path):
    (tmp_path / 'bumpy.yaml').write_text(yaml.safe_dump({
        'name': 'bumpy', 'length': 10.0, 'max_acceleration': 1.0, 'rails': {
            'pm_left': {'kind': 'sine', 'amplitude': 1e-4, 'wavelength': 0.3},
            'pm_right': {'kind': 'sine', 'amplitude': 1e-4, 'wavelength': 0.3},
            'em': {'kind': 'sine', 'amplitude': 5e-5, 'wavelength': 0.7}}}))
    scenario = tmp_path / 'ride.yaml'
    scenario.write_text(yaml.safe_dump({
        'name': 'ride', 'duration': 3.0, 'track': 'bumpy.yaml',
        'motion': {'x0': 1.0, 'v0': 0.2, 'phases': [[1.0, 0.5], [3.0, 0.0]]},
        'segments': [{'start': 0.5, 'force_y': 100.0, 'shape': 'step'}]}))
    out = tmp_path / 'run'
    res = maglev('run', '--scenario', str(scenario), '--seed', '1', '--out', str(out),
                 '--quiet', env=fresh_env(), timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    assert (out / 'track.yaml').exists()               # the run keeps its track
    truth = read_bag(out / 'bag').columns['truth']
    x, vx = truth.col('x'), truth.col('vx')
    # 1 s from 0.2 m/s at 0.5 m/s² (0.45 m), then 1.999 s at 0.7 m/s, to the last sample
    assert_allclose([x[-1], vx[-1]], [1.0 + 0.45 + 0.7 * 1.999, 0.7], rtol=1e-9)
    assert_allclose([x[0], vx[0]], [1.0, 0.2])
    bag_res = analyze_bag(out / 'bag')
    rig = rig_of(bag_res.data)
    sim = simulate(rig, load_gains(out / 'gains.yaml', rig),
                   load_scenario(out / 'scenario.yaml', rig), seed=1, duration=3.0)
    assert_allclose(bag_res.series.y_a, sim.meas[:, 0], rtol=0, atol=1e-12)
    offline = summarize(series_of(sim, rig), rig)
    for key, value in offline['verdict'].items():
        assert bag_res.metrics['verdict'][key] == pytest.approx(value, abs=1e-9), key
    for k in ('a', 'b'):
        assert bag_res.metrics['axes'][k]['rms_command_v'] == pytest.approx(
            offline['axes'][k]['rms_command_v'], rel=1e-6)
    figures = maglev('track', str(out), '--json', '--plot', str(tmp_path / 'track.png'),
                     env=fresh_env())
    assert figures.returncode == 0, figures.stdout + figures.stderr
    doc = json.loads(figures.stdout)
    assert doc['speed_max_m_s'] == pytest.approx(0.7, rel=1e-3)
    assert [b['samples'] for b in doc['speed_bands']] and (tmp_path / 'track.png').exists()
    # the sensors read against the EM rail (λ 0.7 m): the strongest; the PM rails' 0.3 m
    # among the next (on 1.8 m of track, bins 0.55 /m apart; the roll mode rings at 4.6 Hz)
    peaks = [p['wavelength_m'] for p in doc['spectrum_peaks']]
    assert peaks[0] == pytest.approx(0.7, rel=0.05)
    assert any(abs(w - 0.3) < 0.03 for w in peaks[1:]), peaks


def test_maglev_track_refuses_a_run_at_rest(lockstep_run):
    res = maglev('track', str(lockstep_run[0]), env=fresh_env())
    assert res.returncode == 2 and 'did not move along a track' in res.stdout
