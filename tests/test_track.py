"""The track (issue 21): track files, the drive and the end stops with x free, the
platform moving along a track in the nonlinear model, and the closed loop's response to a
misaligned rail against the linear model's (docs/model.md, "The moving platform")."""
from __future__ import annotations

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from maglev_controller.design import design, load_poles
from maglev_controller.gains import gains_of
from maglev_controller.track_response import rail_response
from maglev_plant.model import PlantModel
from maglev_plant.rig import load_rig, perturbed
from maglev_plant.scenario import load_scenario, scenario_from_dict
from maglev_plant.track import (
    Drive,
    EndStopHits,
    EndStops,
    ForceProfile,
    Motion,
    SineSum,
    Track,
    TrackError,
    load_track,
    random_rail,
    track_from_dict,
)
from maglev_tools.analysis.offline import simulate


def test_a_track_file_with_every_kind_of_rail(tmp_path):
    f = tmp_path / 'track.yaml'
    f.write_text(yaml.safe_dump({
        'name': 'lab', 'length': 6.0, 'max_acceleration': 2.0, 'rails': {
            'pm_left': {'kind': 'sine', 'amplitude': 1e-4, 'wavelength': 0.5},
            'pm_right': {'kind': 'table', 'x': [0, 1, 2], 'r': [0, 2e-4, 0]},
            'em': {'kind': 'random', 'rms': 5e-5, 'wavelengths': [0.2, 2.0], 'seed': 3}}}))
    t = load_track(f)
    assert (t.name, t.length, t.max_acceleration) == ('lab', 6.0, 2.0)
    assert_allclose(t.pm_left.offset([0.125]), [1e-4])
    assert_allclose(t.pm_right.offset([0.5, 1.5]), [1e-4, 1e-4])
    assert_allclose(t.pm_right.slope([0.5, 1.5]), [2e-4, -2e-4])
    x = np.linspace(0, 200, 400_001)
    assert np.sqrt(np.mean(t.em.offset(x) ** 2)) == pytest.approx(5e-5, rel=0.05)
    assert t.em == random_rail(5e-5, 0.2, 2.0, 3)          # seeded: the same rail again


def test_slopes_are_the_derivatives():
    rail = random_rail(1e-4, 0.1, 1.0, 7)
    x = np.linspace(0.5, 3, 50)
    dx = 1e-6
    assert_allclose(rail.slope(x), (rail.offset(x + dx) - rail.offset(x - dx)) / (2 * dx),
                    rtol=1e-5, atol=1e-9)


@pytest.mark.parametrize('doc, says', [
    ({'length': 5}, 'max_acceleration is missing'),
    ({'length': -1, 'max_acceleration': 1}, 'length = -1: must be a positive number'),
    ({'length': 5, 'max_acceleration': 1, 'rails': {'pm_center': None}}, 'no such rail'),
    ({'length': 5, 'max_acceleration': 1, 'rails': {'em': {'kind': 'sine', 'amplitude': 1}}},
     'needs amplitude and wavelength'),
    ({'length': 5, 'max_acceleration': 1, 'rails': {'em': {'kind': 'table', 'x': [0, 0],
                                                           'r': [0, 1]}}}, 'x increasing'),
    ({'length': 5, 'max_acceleration': 1, 'rails': {'em': {'kind': 'random', 'rms': 1e-4,
                                                           'wavelengths': [2, 1]}}},
     'shortest, longest'),
])
def test_bad_track_files_name_the_field_and_the_fix(doc, says):
    with pytest.raises(TrackError, match=says):
        track_from_dict(doc, 'track.yaml')


def test_the_motion_profile_and_its_limits():
    m = Motion(0.5, 0.0, ((1.0, 2.0), (3.0, 0.0), (4.0, -2.0)))    # accelerate, cruise, brake
    assert_allclose(m.at(0.5), (0.75, 1.0, 2.0))
    assert_allclose(m.at(2.0), (3.5, 2.0, 0.0))
    assert_allclose(m.at(4.0), (6.5, 0.0, 0.0))
    assert_allclose(m.at(9.0), (6.5, 0.0, 0.0))
    m.check(Track(7.0, 2.0))
    with pytest.raises(TrackError, match='x0 = 0.5 m is off the 0.4 m track'):
        m.check(Track(0.4, 2.0))
    with pytest.raises(TrackError, match="beyond the drive's 1 m/s"):
        m.check(Track(7.0, 1.0))
    with pytest.raises(TrackError, match="force 300 N .* beyond the drive's 200 N"):
        ForceProfile(1.0, 0.0, ((1.0, 300.0),)).check(Track(7.0, 1.0), 200.0)


@pytest.mark.parametrize('motion, duration, extent', [
    (Motion(0.5, 0.0, ((1.0, 2.0), (3.0, 0.0), (4.0, -2.0))), 9.0, (0.5, 6.5)),
    (Motion(0.5, 0.0, ((1.0, 2.0), (3.0, 0.0), (4.0, -2.0))), 2.0, (0.5, 3.5)),
    (Motion(2.0, 1.0, ((2.0, -1.0),)), 2.0, (2.0, 2.5)),        # turns round at 1 s, 2.5 m
    (Motion(2.0, 1.0, ((2.0, -1.0),)), 3.0, (1.0, 2.5)),        # then backs at 1 m/s
    (Motion(1.0, -0.5), 1.0, (0.5, 1.0)),
])
def test_the_motions_extent_and_whether_it_reaches_an_end_stop(motion, duration, extent):
    assert_allclose(motion.extent(duration), extent)
    lo, hi = extent
    assert not motion.reaches_stop(Track(hi + 0.01, 2.0), duration)
    assert motion.reaches_stop(Track(hi - 0.01, 2.0), duration)
    if lo > 0.25:
        shifted = Motion(motion.x0 - lo - 0.01, motion.v0, motion.phases)
        assert shifted.reaches_stop(Track(100.0, 2.0), duration)


def test_the_drive_follows_a_speed_profile_exactly_and_a_force_profile_as_newton_says():
    """x is free: the servo's feedforward gives the profile's acceleration, so X(t) is the
    profile's (to 1 µm/s after 3 s of phases: RK4's inner stages leave the servo a small
    error to correct); a force F from rest gives X = x0 + F·t²/(2m), then it coasts."""
    rig = load_rig()
    m = rig.platform.mass
    model = PlantModel(rig, track=Track(20.0, 1.0))
    speed = Motion(2.0, 0.5, ((1.0, 1.0), (2.0, 0.0), (3.0, -0.8)))
    for profile, want in ((speed, speed.at(3.0)[:2]),
                          (ForceProfile(2.0, 0.0, ((2.0, 0.5 * m),)), (4.0, 1.0))):  # coasts
        drive = Drive(model.track, m, profile)
        x, along = model.equilibrium(), drive.start()
        for k in range(300):        # 3 s at 100 Hz
            x, along = model.step_along(x, along, drive, k * 0.01, 0.01, 0.0, 0.0)
        assert_allclose(along, want, atol=1e-6)


@pytest.mark.parametrize('scenario, profile', [
    ('accel_brake', None),                              # the lab track: 64 sines per rail
    ('cruise', ForceProfile(19.9, 0.5, ((0.3, 150.0),))),   # into the end stop, back out
])
def test_the_compiled_step_on_a_track_is_the_python_step(scenario, profile):
    """maglev_plant.track_kernel (rails tabulated, cubic Hermite on a 1 mm grid) against
    the Python reference under moving commands and loads: 400 ms, the states within 1e-9
    of the platform's µm-scale motion and x, speed within 1e-9."""
    rig = load_rig()
    sc = load_scenario(scenario, rig)
    py, nb = PlantModel(rig, track=sc.track, compiled=False), PlantModel(rig, track=sc.track)
    drive = Drive(sc.track, rig.platform.mass, profile or sc.motion)
    xa = xb = py.equilibrium()
    la = lb = drive.start()
    farthest = 0.0
    for k in range(400):
        dv = (0.8 * np.sin(k / 40), -0.5 * np.cos(k / 25))
        xa, la = py.step_along(xa, la, drive, k * 1e-3, 1e-3, *dv, 100.0, 5.0)
        xb, lb = nb.step_along(xb, lb, drive, k * 1e-3, 1e-3, *dv, 100.0, 5.0)
        farthest = max(farthest, la[0])
    assert_allclose(xb[:10], xa[:10], rtol=0, atol=1e-9)
    assert_allclose(xb[10:], xa[10:], rtol=0, atol=1e-7)      # A
    assert_allclose(lb, la, rtol=0, atol=1e-9)
    assert np.abs(xa[:5]).max() > 1e-5                          # it moved
    if profile is not None:
        assert farthest > 20.0 and la[1] < 0.0                 # into the stop and back


@pytest.mark.parametrize('profile', [
    ForceProfile(19.5, 0.0, ((10.0, 100.0),)),           # pushed into the far end, held
    Motion(18.0, 1.0),                                    # driven at 1 m/s past it
])
def test_the_end_stops_hold_the_platform_and_the_loop_keeps_it_levitated(profile):
    """A drive that runs past the track's end meets the end stop (a spring-damper that
    pushes, never pulls): the platform stops there, the drive's force (at most
    m·max_acceleration) presses it in by F/k, the hit is counted, and the lateral loop
    keeps it off the touchdown stops."""
    rig = load_rig()
    track = Track(20.0, 1.0)
    sc = scenario_from_dict({'name': 'still', 'duration': 6.0, 'segments': []})
    res = simulate(rig, gains_of(design(rig, load_poles())), sc, compiled=False,
                   track=track, motion=profile)
    X, V = res.motion[:, 0], res.motion[:, 1]
    stops = EndStops()
    force = 100.0 if isinstance(profile, ForceProfile) else rig.platform.mass * 1.0
    assert res.end_stop_hits >= 1 and X.max() > 20.0
    assert_allclose(X[-1] - 20.0, force / stops.stiffness, rtol=0.05)   # pressed, held
    assert abs(V[-1]) < 1e-3
    assert X.max() < 20.0 + 0.05                     # the buffer's travel (1 m/s: ~3.2 cm)
    ya, yb = PlantModel(rig).sensor_positions(res.truth.T)
    assert max(np.abs(ya).max(), np.abs(yb).max()) < 0.5 * rig.stops.lateral
    assert not res.fault.any()


def test_at_rest_on_a_straight_track_nothing_changes():
    """The Python loop with a track (the platform standing on it) gives the run without
    one, bit for bit."""
    rig = load_rig()
    g = gains_of(design(rig, load_poles()))
    sc = load_scenario('step100', rig)
    a = simulate(rig, g, sc, duration=1.0, compiled=False)
    b = simulate(rig, g, sc, duration=1.0, compiled=False, track=Track(3.0, 1.0),
                 motion=Motion(1.0))
    assert np.array_equal(a.truth, b.truth) and np.array_equal(a.u, b.u)
    assert_allclose(b.motion[-1], (1.0, 0.0, 0.0))


def test_the_drive_acceleration_pitches_the_platform_as_the_statics_say():
    """A held acceleration a: the drive's force at H tilts the platform until the pitch
    stiffness holds the moment m·h·a: θ = −m·h·a / (4·K_z·d̄² − m·g·h)."""
    rig = load_rig()
    model = PlantModel(rig, track=Track(100.0, 5.0))
    drive = Drive(model.track, rig.platform.mass, Motion(1.0, 0.0, ((20.0, 1.0),)))
    x, along = model.equilibrium(), drive.start()
    pitch = []
    for k in range(10000):      # 10 s, the last 2 s averaged: the pitch mode rings lightly
        x, along = model.step_along(x, along, drive, k * 1e-3, 1e-3, 0.0, 0.0)
        pitch.append(x[3])
    p = rig.platform
    want = -p.mass * p.h * 1.0 / (4 * rig.permanent_magnets.K_z * rig.dbar2
                                  - p.mass * 9.80665 * p.h)
    assert np.mean(pitch[-2000:]) == pytest.approx(want, rel=0.02)


@pytest.mark.parametrize('speed', [0.3, 0.9, 2.4])
def test_the_loop_follows_a_misaligned_rail_as_the_linear_model_predicts(speed):
    """Issue 21's acceptance: constant speed over sine misalignments (λ = 0.3 m) of both
    magnet rails and of the electromagnets' rail; the steady-state response of y_a at
    f = V/λ in the nonlinear closed loop (the offline simulation) against the linear
    model's (maglev_controller.track_response): 5 % in amplitude, 5° in phase. A rig
    with h = 0: the design model has no roll (on the default rig, h = 0.08 m, roll couples
    in near its 4.6 Hz mode: docs/model.md)."""
    rig = perturbed(load_rig(), {'platform.h': 0.0})
    d = design(rig, load_poles())
    sc = scenario_from_dict({'name': 'still', 'duration': 4.0, 'segments': []})
    lam, amp, x0 = 0.3, 1e-4, 1.0
    sine = SineSum((amp,), (2 * np.pi / lam,), (0.0,))
    for rails, track in ((('pm_left', 'pm_right'), Track(15.0, 1.0, pm_left=sine,
                                                         pm_right=sine)),
                         (('em',), Track(15.0, 1.0, em=sine))):
        res = simulate(rig, gains_of(d), sc, compiled=False, track=track,
                       motion=Motion(x0, speed))
        keep = res.t >= 1.5                          # settled (slowest poles: -5 rad/s)
        t, x = res.t[keep], res.truth[keep]
        y_a = x[:, 0] + rig.platform.a2 * x[:, 4]
        om = 2 * np.pi * speed / lam
        fit, *_ = np.linalg.lstsq(np.column_stack([np.sin(om * t), np.cos(om * t),
                                                   np.ones_like(t)]), y_a, rcond=None)
        measured = fit[0] + 1j * fit[1]              # y_a = Im(H·e^{jωt})
        phasor = amp * np.exp(1j * 2 * np.pi / lam * x0)      # the rail at the CG, t = 0
        predicted = sum(rail_response(d, rig, r, lam, speed)[0] for r in rails) * phasor
        assert abs(measured) == pytest.approx(abs(predicted), rel=0.05), rails
        assert abs(np.degrees(np.angle(measured / predicted))) < 5.0, rails


def test_the_acceleration_coupling_shows_in_an_accelerate_cruise_brake_run():
    """Issue 21's acceptance: under the 100 N lateral load, the drive's acceleration
    pitches the platform (its moment m·h·V̇), the pitch changes the magnets' lateral
    stiffness front and rear (K_yz), and the platform yaws: the zero-power rest with the
    acceleration (maglev_plant.statics) predicts ψ = −24.5 µrad at +1 m/s² and +24.5 µrad
    at −1 m/s² on the default rig; the closed loop settles there in each phase."""
    from maglev_plant.statics import zero_power_rest
    rig = load_rig()
    g = gains_of(design(rig, load_poles()))
    sc = load_scenario('step100', rig)
    motion = Motion(0.5, 0.0, ((2.0, 0.0), (4.5, 1.0), (7.0, 0.0), (9.5, -1.0)))
    res = simulate(rig, g, sc, duration=9.5, compiled=False, track=Track(15.0, 1.0),
                   motion=motion)
    period = 2 * np.pi / np.sqrt((4 * rig.permanent_magnets.K_z * rig.dbar2
                                  - rig.platform.mass * 9.80665 * rig.platform.h)
                                 / rig.platform.J_y)     # the pitch mode rings: whole periods
    for end, acc in ((4.5, 1.0), (7.0, 0.0), (9.5, -1.0)):
        keep = (res.t >= end - 4 * period) & (res.t < end)
        measured = np.mean(res.truth[keep, 4])
        want = zero_power_rest(rig, 100.0, 0.0, acceleration=acc).psi
        assert abs(measured - want) < 0.1 * 24.5e-6 + 1e-6, (acc, measured, want)
    assert zero_power_rest(rig, 100.0, 0.0, acceleration=1.0).psi == pytest.approx(
        -24.5e-6, rel=0.01)


@pytest.mark.parametrize('name', ['cruise', 'accel_brake', 'speed_sweep'])
def test_the_shipped_track_scenarios_load_and_stay_on_the_track(name):
    sc = load_scenario(name, load_rig())
    assert sc.track is not None and sc.track.name == 'lab'
    for t in np.linspace(0, sc.duration, 50):
        assert 0 <= sc.motion.at(t)[0] <= sc.track.length


def test_a_scenario_on_a_track_runs_offline_and_the_hardware_path_refuses_it():
    from rigprocs import fresh_env, maglev
    rig = load_rig()
    sc = load_scenario('cruise', rig)
    res = simulate(rig, gains_of(design(rig, load_poles())), sc, duration=0.3,
                   compiled=False)                   # the scenario's track and motion
    assert_allclose(res.motion[-1, :2], (2.0 + 0.299, 1.0))
    run = maglev('run', '--scenario', 'cruise', '--plant', 'hardware', '--mode', 'realtime',
                 '--quiet', env=fresh_env(), timeout=120)
    assert run.returncode == 2 and 'drive is not driven by this software' in \
        run.stderr + run.stdout


@pytest.mark.parametrize('doc, says', [
    ({'duration': 1, 'motion': {'speed': 1}}, 'motion needs a track'),
    ({'duration': 1, 'track': 'lab', 'motion': {'x0': 25}}, 'off the 20 m track'),
    ({'duration': 1, 'track': 'lab', 'motion': {'phases': [], 'forces': []}}, 'either'),
    ({'duration': 1, 'track': 'lab', 'motion': {'phases': [[0.5, 3.0]]}}, "beyond the drive"),
    ({'duration': 1, 'track': 'lab', 'motion': {'phases': [[0.5, 0], [0.2, 0]]}},
     'must increase'),
    ({'duration': 1, 'track': 'nowhere'}, 'no track'),
])
def test_bad_motions_are_refused_with_the_reason(doc, says):
    from maglev_plant.scenario import ScenarioError
    with pytest.raises(ScenarioError, match=says):
        scenario_from_dict(doc, 'sc.yaml')


def test_the_track_analysis_finds_the_rails_wavelength_and_bands_the_speed():
    """`maglev track`'s figures on an offline run over the shipped sine track (both PM
    rails, λ = 0.3 m) from 0.6 m/s up: the spectrum of y_a along the track peaks at 0.3 m
    with the amplitude the linear model gives there, and every speed band is reported."""
    from maglev_tools.analysis.track import from_sim, report
    rig = perturbed(load_rig(), {'platform.h': 0.0})
    d = design(rig, load_poles())
    sc = scenario_from_dict({'name': 's', 'duration': 4.0, 'track': 'sine',
                             'motion': {'x0': 1.0, 'speed': 1.0}, 'segments': []})
    res = simulate(rig, gains_of(d), sc, compiled=False)
    doc = report(from_sim(res, rig.platform.a2))
    peak = doc['spectrum_peaks'][0]
    assert peak['wavelength_m'] == pytest.approx(0.3, rel=0.02)
    want = abs(sum(rail_response(d, rig, r, 0.3, 1.0)[0] for r in ('pm_left', 'pm_right')))
    assert peak['amplitude_m'] == pytest.approx(want * 1e-4, rel=0.15)   # Hann, 3 m of track
    assert len(doc['speed_bands']) == 1 and doc['speed_bands'][0]['samples'] == 3000


def test_a_speed_sweep_is_separate_runs_and_follows_the_linear_model():
    """`maglev track --scenario SC --speeds ...`'s runs: the scenario at each constant
    speed over the sine track (both PM rails, λ = 0.3 m, 0.1 mm); each run's row has its
    speed, and the spread of its y_a is the linear model's sine over the sensor noise of
    the run at rest, √(|H|²·A²/2 + noise²), within 10 %; the current the loop pays grows
    with the frequency."""
    from maglev_tools.analysis.track import speed_runs, sweep_row
    rig = perturbed(load_rig(), {'platform.h': 0.0})
    d = design(rig, load_poles())
    sc = scenario_from_dict({'name': 'sine', 'duration': 2.0, 'track': 'sine',  # x0: r = 0
                             'motion': {'x0': 1.2, 'speed': 0.3}, 'segments': []})
    runs = speed_runs(sc, (0.0, 0.3, 0.9, 2.4), rig, gains_of(d))
    rows = [sweep_row(r) for r in runs]
    assert_allclose([r['speed_m_s'] for r in rows], (0.0, 0.3, 0.9, 2.4), atol=1e-9)
    spread = [np.std(r.y[r.t >= 1.0, 0]) for r in runs]   # about the rest the rails give
    for row, s in zip(rows[1:], spread[1:]):
        amp = abs(sum(rail_response(d, rig, k, 0.3, row['speed_m_s'])[0]
                      for k in ('pm_left', 'pm_right'))) * 1e-4
        assert s == pytest.approx(np.hypot(amp / np.sqrt(2), spread[0]), rel=0.10), row
        assert row['rms_y_a_m'] >= s
    rms = [r['rms_di_a_a'] for r in rows]
    assert rms[0] < rms[1] < rms[2] < rms[3]


def test_a_speed_sweep_that_would_reach_the_end_stop_is_refused():
    from maglev_tools.analysis.track import at_speed
    sc = load_scenario('cruise', load_rig())             # 10 s from x = 2 m on 20 m
    assert at_speed(sc, 1.5).motion == Motion(2.0, 1.5)
    with pytest.raises(ValueError, match='reaches the end stop'):
        at_speed(sc, 2.0)


def test_several_bags_make_a_speed_sweep_and_the_observer_is_judged_against_the_rail(
        tmp_path):
    """Two recorded runs on a track with a misaligned electromagnets' rail (30 µm RMS,
    the lab track's): `maglev track A B` gives a row per run at its speed and the sweep
    plot; the bag analysis judges the observer against the rail the sensors read (the
    truth's rail channels): its y_a error is a fraction of the rail's, as at rest."""
    from rigprocs import fresh_env, maglev

    from maglev_tools.analysis.pipeline import analyze_bag
    from maglev_tools.bag.synthetic import offline_bag
    rig = load_rig()
    g = gains_of(design(rig, load_poles()))
    bags = []
    for v in (0.5, 1.5):
        sc = scenario_from_dict({'name': f'lab{v}', 'duration': 2.0, 'track': 'lab',
                                 'motion': {'x0': 2.0, 'speed': v}, 'segments': []})
        res = simulate(rig, g, sc, compiled=False)
        bag = tmp_path / f'v{v}' / 'bag'
        offline_bag(bag, rig, res, len(res.t), {'plant': 'sim', 'mode': 'lockstep',
                                                'duration_s': '2.0', 'rate_hz': '1000.0',
                                                'scenario_name': sc.name})
        bags.append(bag)
    rail = res.rail[:, 0]
    y_a = res.truth[:, 0] + rig.platform.a2 * res.truth[:, 4] \
        - rig.electromagnets.height * res.truth[:, 2]
    q = analyze_bag(bags[1]).metrics['observer']['rms']
    assert np.std(rail) > 15e-6                               # the rail is there
    assert q['y_a'] < 0.2 * np.std(rail), q
    naive = np.sqrt(np.mean((res.z_hat[1000:, 6] - y_a[1000:]) ** 2))
    assert naive > 0.5 * np.std(rail)          # against the absolute truth it would be off
    out = maglev('track', *map(str, bags), '--json', '--plot', str(tmp_path / 'sweep.png'),
                 env=fresh_env())
    assert out.returncode == 0, out.stdout + out.stderr
    doc = yaml.safe_load(out.stdout)
    assert_allclose([r['speed_m_s'] for r in doc['runs']], (0.5, 1.5))
    assert (tmp_path / 'sweep.png').stat().st_size > 10_000


def test_an_end_stop_hit_is_counted_once_however_long_the_platform_stays_in_it():
    hits = EndStopHits(Track(2.0, 1.0))
    path = (1.0, 1.99, 2.01, 2.02, 2.01, 1.9, 2.05, 1.0, 0.0, -0.001, -0.002, 0.5)
    counts = []
    for X in path:
        hits.at(X)
        counts.append(hits.count)
    assert counts == [0, 0, 1, 1, 1, 1, 2, 2, 2, 3, 3, 3]
    assert not hits.inside


def test_the_graphs_simulator_counts_a_touchdown_once_while_the_platform_stays_down():
    """No control (zero voltage): the platform, unstable laterally, falls onto the stops
    and stays there: one touchdown, however many ticks it stays down."""
    from maglev_plant.simulator import Simulator
    sim = Simulator(load_rig())
    down = []
    for _ in range(3000):
        sim.advance((0.0, 0.0), (200.0, 0.0))      # a push onto the stops, no answer
        down.append(sim.touching)
    assert down[-1] and sum(down) > 100             # down, and for many ticks
    rises = sum(1 for a, b in zip([False] + down, down) if b and not a)
    assert sim.touchdowns == rises >= 1


def test_the_graphs_simulator_counts_the_end_stop_hits_and_publishes_the_rail():
    """maglev_plant.simulator (the plant node's core) on a track: its truth row is the
    contract's (state, x, speed, the sensors' rail), the measured positions are against
    that rail, and a force profile into the end counts the hit."""
    from maglev_msgs_py import contract as c
    from maglev_plant.simulator import Simulator
    rig = load_rig()
    track = Track(20.0, 1.0, em=SineSum((5e-5,), (2 * np.pi / 0.5,), (0.3,)))
    sim = Simulator(rig, rate=250.0, track=track,
                    motion=ForceProfile(19.95, 0.2, ((1.0, 150.0),)))
    hits = []
    for _ in range(250):                                     # 1 s, open loop (no command)
        truth = dict(zip(c.TRUTH_CHANNELS, sim.truth()))
        counts, si = sim.measure()
        y_a = truth['y'] + rig.platform.a2 * truth['psi'] - rig.electromagnets.height \
            * truth['phi']
        assert si[0] == pytest.approx(y_a - truth['rail_a'], abs=5 * rig.sensors.position_noise
                                      + 2 * sim.sensors.lsb / rig.sensors.position_gain)
        at = truth['x'] + rig.platform.a2
        assert truth['rail_a'] == pytest.approx(float(track.em.offset(at)), abs=1e-12)
        sim.advance((0.0, 0.0), (0.0, 0.0))
        hits.append(sim.end_stop_hits)
    assert len(c.TRUTH_CHANNELS) == len(sim.truth()) == 20
    assert hits[-1] >= 1 and hits[0] == 0
