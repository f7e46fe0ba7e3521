"""A stall of the computer side, deterministic: in lockstep the plant treats the
controller's answers (and horizons) as missing for 100 ms (plant_sim.command_faults). With
the command horizon the graph rides through; with plain hold the same stall drops the
platform. 150 ms lost 10 ms after the load's step: the horizon alone touches down, the
horizon with the plant side's feedback (the default) rides through. Real processes; what
happened is in the bag."""
from __future__ import annotations

import numpy as np
import pytest
from rigprocs import fresh_env, maglev

from maglev_tools.analysis.pipeline import analyze_bag
from maglev_tools.bag.read import read_bag

DROP = "plant_sim.command_faults=['drop:2.5:0.1']"


def _run(tmp_path, *params: str, drop: str = DROP, duration: str = '5', flags=()):
    args = ['run', '--scenario', 'step100', '--duration', duration, '--quiet', '--out',
            str(tmp_path / 'run'), '--param', drop, *flags]
    for p in params:
        args += ['--param', p]
    res = maglev(*args, env=fresh_env(), timeout=300)
    return res, tmp_path / 'run' / 'bag'


def _plant_final(bag) -> dict:
    plant = [d for d in read_bag(bag, decode='fast').diagnostics
             if d['name'] == 'maglev/plant_sim']
    return plant[-1]['values']


@pytest.mark.timeout(400)
def test_the_horizon_rides_through_a_100_ms_stall(tmp_path):
    res, bag = _run(tmp_path)
    assert res.returncode == 0, res.stderr
    v = _plant_final(bag)
    assert v['watchdog'] == 'ok' and v['touchdowns'] == '0'
    assert v['commands_on_horizon'] == '100' and v['horizon_longest_run'] == '100'
    m = analyze_bag(bag).metrics
    assert m['verdict']['levitated']
    assert m['timing']['commands']['on_horizon'] == 100
    assert m['timing']['horizon_longest_run'] == 100
    assert m['timing']['lost_messages']['command_horizon'] == 0
    seg = [s for s in m['segments'] if s['force_y_n'] == pytest.approx(100.0)][0]
    assert np.hypot(seg['di_a_steady_a'], seg['di_b_steady_a']) < 0.03   # zero power again


@pytest.mark.timeout(400)
def test_plain_hold_drops_the_platform_in_the_same_stall(tmp_path):
    res, bag = _run(tmp_path, 'controller.horizon_samples=0')
    v = _plant_final(bag)
    assert v['watchdog'].startswith('tripped at tick') and int(v['touchdowns']) >= 1
    assert v['commands_on_horizon'] == '0'
    assert 'levitated ......... NO' in res.stdout


@pytest.mark.timeout(400)
@pytest.mark.parametrize('feedback', [True, False], ids=['feedback', 'horizon_alone'])
def test_150_ms_lost_right_after_the_step_needs_the_plant_side_feedback(tmp_path, feedback):
    res, bag = _run(tmp_path, drop="plant_sim.command_faults=['drop:0.51:0.15']",
                    duration='3', flags=() if feedback else ('--no-horizon-feedback',))
    assert res.returncode == 0, res.stderr
    v = _plant_final(bag)
    assert v['commands_on_horizon'] == '150' and v['watchdog'] == 'ok', v
    m = analyze_bag(bag).metrics
    if feedback:
        assert v['touchdowns'] == '0' and v['horizon_corrected'] == '150', v
        assert m['verdict']['levitated'] and m['timing']['horizon_corrected'] == 150
        seg = [s for s in m['segments'] if s['force_y_n'] == pytest.approx(100.0)][0]
        assert np.hypot(seg['di_a_steady_a'], seg['di_b_steady_a']) < 0.03  # zero power again
        assert 'the plant side\'s feedback corrected 150 of them' in res.stdout
    else:
        assert int(v['touchdowns']) >= 1 and v['horizon_corrected'] == '0', v
        assert 'levitated ......... NO' in res.stdout
