"""Scenario files: shapes, validation, the rig's load limits and the limiter."""
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from maglev_plant.scenario import (
    LoadLimiter,
    ScenarioError,
    ScenarioPlayer,
    check_limits,
    load_scenario,
    scenario_from_dict,
)


def test_shipped_step100_is_the_papers_test(rig):
    sc = load_scenario('step100', rig)
    assert sc.wrench(0.4) == (0.0, 0.0)
    assert sc.wrench(0.5) == (100.0, 0.0)
    assert sc.wrench(sc.duration - 1e-3) == (100.0, 0.0)


@pytest.mark.parametrize('name', ['step100', 'yaw20', 'mixed'])
def test_shipped_scenarios_load_within_limits(rig, name):
    load_scenario(name, rig)


def test_shapes():
    sc = scenario_from_dict({'duration': 10, 'segments': [
        {'start': 1, 'end': 2, 'force_y': 10, 'shape': 'ramp', 'rise': 0.5},
        {'start': 3, 'end': 4, 'force_y': 5, 'shape': 'sine', 'frequency': 2},
        {'start': 5, 'end': 6, 'torque_z': 1, 'shape': 'chirp', 'f0': 1, 'f1': 3},
        {'start': 7, 'end': 9, 'force_y': 2, 'shape': 'noise', 'bandwidth': 20, 'seed': 4},
        {'start': 9, 'force_y': 10, 'x': 0.3}]})
    assert sc.wrench(1.25)[0] == pytest.approx(5.0)
    assert sc.wrench(1.75)[0] == pytest.approx(10.0)
    assert sc.wrench(2.0)[0] == 0.0                      # end is exclusive
    assert sc.wrench(3.125)[0] == pytest.approx(5.0)     # quarter period of 2 Hz
    assert sc.wrench(5.0)[1] == pytest.approx(0.0)
    noise = np.array([sc.wrench(t)[0] for t in np.arange(7, 9, 1e-3)])
    assert noise.std() == pytest.approx(2.0, rel=0.3)    # RMS as asked
    assert sc.wrench(9.5) == (10.0, pytest.approx(3.0))  # off-centre force: M_z = x·F


def test_noise_is_seeded():
    seg = {'start': 0, 'force_y': 1, 'shape': 'noise', 'bandwidth': 10, 'seed': 1}
    a = scenario_from_dict({'duration': 1, 'segments': [seg]})
    b = scenario_from_dict({'duration': 1, 'segments': [seg]})
    assert a.wrench(0.3) == b.wrench(0.3)


@pytest.mark.parametrize('data, fragment', [
    ({'segments': []}, 'duration is required'),
    ({'duration': -1}, 'duration = -1 must be a finite positive number'),
    ({'duration': 1, 'segments': [{'start': 0, 'force_y': 1, 'shape': 'square'}]},
     "segments[0]: shape = 'square'"),
    ({'duration': 1, 'segments': [{'start': 0}]}, 'give force_y'),
    ({'duration': 1, 'segments': [{'start': 0, 'force_y': 'lots'}]}, "force_y = 'lots'"),
    ({'duration': 1, 'segments': [{'start': 0.5, 'end': 0.2, 'force_y': 1}]}, 'start < end'),
    ({'duration': 1, 'segments': [{'force_y': 1, 'shape': 'chirp', 'f0': 1, 'f1': 2}]},
     'a chirp needs an end time'),
    ({'duration': 1, 'segments': [{'force_y': 1, 'colour': 'red'}]}, "unknown field(s) ['colour']"),
    ({'duration': 1, 'segments': [{'force_y': math.inf}]}, 'must be a finite'),
])
def test_invalid_scenarios_name_the_field(data, fragment):
    with pytest.raises(ScenarioError) as exc:
        scenario_from_dict(data, 'sc.yaml')
    assert fragment in str(exc.value)


def test_scenario_above_the_rig_limit_is_refused(rig, tmp_path):
    sc = scenario_from_dict({'duration': 1, 'segments': [{'start': 0, 'force_y': 500}]})
    with pytest.raises(ScenarioError, match='exceeds the rig limit limits.max_force = 200 N'):
        check_limits(sc, rig)
    p = tmp_path / 'big.yaml'
    p.write_text('duration: 1\nsegments:\n  - {start: 0, torque_z: 100}\n')
    with pytest.raises(ScenarioError, match='limits.max_torque'):
        load_scenario(p, rig)


def test_unknown_scenario_name_lists_the_shipped_ones():
    with pytest.raises(ScenarioError, match='step100'):
        load_scenario('no-such-scenario')


def test_limiter_enforces_magnitude_and_rate(rig):
    lim = LoadLimiter(rig, rig.period)
    step = rig.limits.max_force_rate * rig.period
    out = [lim((1e6, 0.0))[0] for _ in range(5000)]
    assert out[0] == pytest.approx(step)
    assert np.max(np.diff(np.r_[0.0, out])) <= step + 1e-9
    assert out[-1] == pytest.approx(rig.limits.max_force)
    assert lim((math.nan, 0.0))[0] <= rig.limits.max_force   # garbage never passes


def test_player_is_sequential_and_repeatable(rig):
    sc = load_scenario('step100', rig)
    p = ScenarioPlayer(sc, rig)
    loads = [p.load(k)[0] for k in range(600)]
    assert loads[499] == 0.0 and loads[500] == pytest.approx(100.0)
    assert p.load(599)[0] == loads[599]          # the same tick again is allowed
    with pytest.raises(ValueError):
        p.load(10)


def test_a_player_is_replaced_and_paused_while_it_plays(rig):
    """The injector's live scenario: a replaced scenario starts at the next tick from its
    own time 0; paused, the scenario's time stands still and the load holds; the rate
    limits hold across every change."""
    step = load_scenario('step100', rig)           # 100 N from 0.5 s
    p = ScenarioPlayer(step, rig)
    assert p.load(498)[0] == 0.0
    p.pause()                                      # at 0.499 s: the step never comes
    assert max(p.load(k)[0] for k in range(499, 1499)) == 0.0
    p.resume()                                     # the scenario goes on at its 0.499 s
    assert p.scenario_time(1500) == pytest.approx(0.5)
    assert p.load(1500)[0] == pytest.approx(100.0)
    p.pause()
    assert_allclose([p.load(k)[0] for k in range(1501, 1600)], 100.0)
    p.replace(load_scenario('yaw20', rig))         # from its start, at the next tick
    assert p.paused is False and p.scenario_time(1600) == 0.0
    fresh = ScenarioPlayer(load_scenario('yaw20', rig), rig)
    want = [fresh.load(k) for k in range(2000)]
    got = [p.load(1600 + k) for k in range(2000)]
    limit = LoadLimiter(rig, rig.period).step[0]    # the change from 100 N is rate limited
    assert np.max(np.abs(np.diff([g[0] for g in got]))) <= limit + 1e-9
    assert_late = [np.allclose(g, w) for g, w in zip(got[1000:], want[1000:])]
    assert all(assert_late)                        # settled onto the new scenario


@pytest.mark.parametrize('name', ['step100', 'mixed', 'yaw20', 'identify'])
def test_the_loads_at_once_are_the_loads_tick_by_tick(rig, name):
    """ScenarioPlayer.loads(n) (the offline loop's) gives the same numbers, bit for bit,
    as load(k) for every tick, and leaves the limiter where the ticks would."""
    from maglev_plant.scenario import ScenarioPlayer, load_scenario
    sc = load_scenario(name, rig)
    n = int(round(min(sc.duration, 12.0) / rig.period))
    one, all_ = ScenarioPlayer(sc, rig), ScenarioPlayer(sc, rig)
    want = np.array([one.load(k) for k in range(n)])
    got = all_.loads(n)
    assert np.array_equal(got, want)
    assert all_.limiter.clamped == one.limiter.clamped
    assert np.array_equal(all_.load(n), one.load(n))
    with pytest.raises(ValueError, match='already played'):
        all_.loads(3)


def test_every_shape_at_once_is_the_shape_tick_by_tick(rig):
    from maglev_plant.scenario import ScenarioPlayer
    sc = scenario_from_dict({'duration': 3.0, 'segments': [
        {'start': 0.1, 'force_y': 150.0},
        {'start': 0.2, 'end': 1.5, 'force_y': -80.0, 'shape': 'ramp', 'rise': 0.3},
        {'start': 0.5, 'end': 2.5, 'torque_z': 12.0, 'shape': 'sine', 'frequency': 3.0},
        {'start': 1.0, 'end': 2.0, 'force_y': 30.0, 'x': 0.2, 'shape': 'chirp', 'f0': 1.0,
         'f1': 20.0},
        {'start': 1.5, 'force_y': 20.0, 'torque_z': -5.0, 'shape': 'noise',
         'bandwidth': 40.0, 'seed': 4}]})
    n = 3000
    one = ScenarioPlayer(sc, rig)
    assert np.array_equal(ScenarioPlayer(sc, rig).loads(n),
                          np.array([one.load(k) for k in range(n)]))


def test_playing_tick_by_tick_imports_no_numba():
    """The injector plays the scenario tick by tick: that path must not import numba (its
    import would add to every run's start-up); a whole run at once compiles the limiter."""
    import subprocess
    import sys
    code = ('import sys\nfrom maglev_plant.rig import load_rig\n'
            'from maglev_plant.scenario import ScenarioPlayer, load_scenario\n'
            'rig = load_rig(); p = ScenarioPlayer(load_scenario("mixed", rig), rig)\n'
            '[p.load(k) for k in range(300)]\n'
            'assert "numba" not in sys.modules, "tick by tick imported numba"\n'
            'ScenarioPlayer(load_scenario("mixed", rig), rig).loads(3000)\n'
            'assert "numba" in sys.modules\n')
    res = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
