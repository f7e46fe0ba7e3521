"""Sensor faults and alarms through the whole graph (lockstep, real processes): what the
nodes did is in the bag."""
from __future__ import annotations

import numpy as np
from rigprocs import fresh_env, maglev

from maglev_msgs_py import contract as c
from maglev_tools.bag.read import read_bag


def _run(tmp_path, *params: str, duration: str = '2.5'):
    args = ['run', '--scenario', 'step100', '--duration', duration, '--quiet', '--out',
            str(tmp_path / 'run')]
    for p in params:
        args += ['--param', p]
    res = maglev(*args, env=fresh_env(), timeout=240)
    return res, read_bag(tmp_path / 'run' / 'bag', decode='fast')


def _diag(bag, node: str) -> list[dict]:
    return [d for d in bag.diagnostics if d['name'] == f'maglev/{node}']


def test_stuck_sensor_is_declared_and_the_controller_drives_zero(tmp_path):
    res, bag = _run(tmp_path, "plant_sim.sensor_faults=['stuck:y_a:1.0:0']")
    assert res.returncode == 0, res.stderr      # the run itself completed
    st = bag.columns[c.SENSOR_STATUS.name]
    fault = st.stamp_ns[st.col('fault') > 0]
    t_fault = fault.min() * 1e-9
    assert 1.0 < t_fault < 1.05                 # frozen check + coast limit
    assert (st.col('invalid_a')[st.stamp_ns < fault.min()] > 0).any()   # it coasted first
    cmd = bag.columns[c.COMMAND.name]
    after = cmd.stamp_ns > fault.min() + 2_000_000        # allow the status in flight
    assert after.sum() > 1000 and np.all(cmd.values[after] == 0.0)
    assert any(d['level'] == 2 and 'sensor fault' in d['message'] for d in _diag(bag, 'observer'))
    assert any(d['level'] == 2 and 'safe state' in d['message'] for d in _diag(bag, 'controller'))
    plant = _diag(bag, 'plant_sim')
    assert any(d['message'] == 'touchdown on the stops' for d in plant)   # reported online
    assert 'sensor fault declared at 1.0' in res.stdout


def test_short_gap_of_samples_is_coasted_through(tmp_path):
    res, bag = _run(tmp_path, "plant_sim.sensor_faults=['missing:all:1.0:0.01']")
    assert res.returncode == 0, res.stderr
    meas = bag.columns[c.MEASUREMENT.name]
    assert len(meas.stamp_ns) == 2500 - 10      # ten samples never delivered
    st = bag.columns.get(c.SENSOR_STATUS.name)
    assert st is None or not (st.col('fault') > 0).any()
    assert 'levitated ......... yes' in res.stdout
    obs = _diag(bag, 'observer')
    assert obs and obs[-1]['values']['missing_samples'] == '10'


def test_saturation_and_touchdown_are_reported_when_detection_is_off(tmp_path):
    """A stuck sensor the observer does not catch drives the loop into saturation."""
    res, bag = _run(tmp_path, "plant_sim.sensor_faults=['stuck:y_a:1.0:0']",
                    'observer.frozen_samples=0', 'observer.innovation_gate=1.0',
                    'observer.max_abs_position=1.0', 'controller.saturation_alarm=0.05')
    ctl = _diag(bag, 'controller')
    assert any(d['level'] == 2 and d['message'] == 'saturation alarm' for d in ctl)
    assert int(ctl[-1]['values']['saturation_alarms']) >= 1
    assert int(_diag(bag, 'plant_sim')[-1]['values']['touchdowns']) >= 1
    assert 'levitated ......... NO' in res.stdout
