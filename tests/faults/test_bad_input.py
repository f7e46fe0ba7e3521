"""Bad input: messages off the contract on every subscribed topic of a running graph,
and bad configuration that must start nothing."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from rigprocs import fresh_env, maglev, wait_for

from maglev_tools.analysis.completeness import EXIT_INCOMPLETE
from maglev_tools.bag.read import read_bag

HERE = Path(__file__).resolve().parent


UNPINNED = [f'{n}.pin_publishers=false' for n in ('recorder', 'plant_sim', 'observer',
                                                   'controller', 'injector')]


def _run_with_rogue(tmp_path, rogue_args=(), params=(), rogues=None):
    """A 30 s lockstep run with the rogue publishing once the run is 1 s in (``rogues``:
    several rogue processes side by side, each with its arguments): (exit code, stdout,
    stderr, the bag's BagData, each node's newest diagnostics values)."""
    out, env = tmp_path / 'run', fresh_env()
    # 30 s: the nodes report rejections with their diagnostics every 1000 samples, so the
    # run must go on after the rogue has sent. Lockstep runs ~1.5x real time, and a cold
    # rogue (fresh clone) took ~6 s from start to sent: 10 s runs had ended by then
    run = subprocess.Popen([sys.executable, '-m', 'maglev_tools.cli', 'run', '--duration', '30',
                            '--out', str(out), '--quiet',
                            *[a for p in params for a in ('--param', p)]],
                           env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        log = out / 'logs' / 'plant_sim.log'
        wait_for(lambda: log.exists() and 'progress 1000' in log.read_text(), 120,
                 what='one simulated second')
        procs = [subprocess.Popen([sys.executable, str(HERE / 'rogue.py'), *args], env=env,
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
                 for args in (rogues or [rogue_args])]     # side by side: a cold start is slow
        for rogue in procs:
            said, _ = rogue.communicate(timeout=90)
            assert rogue.returncode == 0, said
        stdout, stderr = run.communicate(timeout=180)
    finally:
        if run.poll() is None:
            run.kill()
    bag = read_bag(out / 'bag', decode='fast')
    last = {}
    for d in bag.diagnostics:
        last[d['name']] = d['values']
    return run.returncode, stdout, stderr, bag, last


def test_nan_inf_and_wrong_lengths_are_rejected_and_counted(tmp_path):
    """The field checks of every node, with endpoint pinning off (as for nodes run by hand
    under other names): a second publisher's broken messages reach them."""
    from faults.rogue import N_PER_TOPIC
    rc, stdout, stderr, bag, last = _run_with_rogue(tmp_path, params=UNPINNED)
    # every node kept running (a failed node is exit 1); the bag holds a second publisher's
    # messages on the rig topics, so the recorder cannot vouch for it: INCOMPLETE (exit 3)
    assert rc == EXIT_INCOMPLETE, stderr
    assert 'levitated ......... INCOMPLETE (yes in what was recorded)' in stdout
    assert 'zero power ........ INCOMPLETE (yes in what was recorded)' in stdout
    assert 'measurement: more than one publisher' in stdout
    assert last['maglev/plant_sim']['rejected_messages'] == str(2 * N_PER_TOPIC)  # command, load
    assert last['maglev/observer']['rejected_messages'] == str(N_PER_TOPIC)       # measurement
    assert last['maglev/controller']['rejected_messages'] == str(2 * N_PER_TOPIC)  # state, status
    assert any('NaN/Inf skipped' in w for w in bag.warnings)   # analysis skips them too
    assert any('other channels' in w for w in bag.warnings)


def test_with_pinning_off_every_field_is_still_checked(tmp_path):
    """Valid-looking messages that would hurt, with endpoint pinning off: a command for a
    sample not measured yet (2**31 s) or before the run (-7 s), a measurement and a state
    stamped 2**31 s ahead, loads of 1e6 N. Each node refuses the stamps outside its window
    and the plant clamps the loads to the rig's maximum: no trip, no NaN, no touchdown."""
    rc, stdout, stderr, bag, last = _run_with_rogue(
        tmp_path, ('--valid', 'command,load,measurement,state'), UNPINNED)
    assert rc == EXIT_INCOMPLETE, stderr        # a second publisher in the bag: unverifiable
    plant = last['maglev/plant_sim']
    assert plant['watchdog'] == 'ok' and plant['touchdowns'] == '0', plant
    assert plant['rejected_messages'] == '2'            # 2**31 s and -7 s: not measured
    assert plant['loads_clamped'] == '5'                # every rogue load beyond max_force
    assert last['maglev/observer']['rejected_messages'] == '2'     # 2**31 s ahead, -7 s
    assert last['maglev/controller']['rejected_messages'] == '2'
    assert 'levitated ......... INCOMPLETE (yes in what was recorded)' in stdout
    m = bag.columns['truth']
    assert np.isfinite(m.values).all()


def test_a_foreign_publisher_is_refused_by_every_node_and_named(tmp_path):
    """Endpoint pinning (on by default): messages on the rig topics from a node that does
    not own them, broken or valid-looking (an absurd stamp, the sensor-fault flag, a 1e6 N
    load, a full-scale command), are refused before they are read, counted by topic and
    node, and kept apart in the bag; the run is untouched and its record complete."""
    from faults.rogue import N_PER_TOPIC
    rc, stdout, stderr, bag, last = _run_with_rogue(tmp_path, rogues=[(), ('--valid',)])
    N = 2 * N_PER_TOPIC                       # broken ones, then valid-looking ones
    assert rc == 0, stdout + stderr
    assert 'levitated ......... yes' in stdout and 'zero power ........ yes' in stdout
    assert 'record ............ complete' in stdout
    assert 'FOREIGN publishers' in stdout and 'command from /maglev/rogue' in stdout
    # the recorder's count is final: every message of both rogues, kept apart
    for topic in ('command', 'load', 'measurement', 'state', 'sensor_status'):
        assert bag.counts[f'/maglev/{topic}/foreign'] == N, bag.counts
    # the nodes publish diagnostics once a second of samples: on a busy machine the
    # second rogue may send in the run's last second, after the newest of them
    want = {'maglev/plant_sim': ('command', 'load'), 'maglev/observer': ('measurement',),
            'maglev/controller': ('state', 'sensor_status')}
    for node, topics in want.items():
        v = last[node]
        got = ast.literal_eval(v['foreign_from'])
        assert set(got) == {f'{t} from /maglev/rogue' for t in topics}, (node, v)
        assert all(n in (N_PER_TOPIC, N) for n in got.values()), (node, v)
        assert v.get('rejected_messages', '0') == '0'        # never read: no field error
    assert last['maglev/plant_sim']['touchdowns'] == '0'
    assert last['maglev/plant_sim']['watchdog'] == 'ok'


def _bad_rig(tmp_path, change) -> Path:
    from maglev_plant.rig import load_rig
    d = load_rig().to_file_dict()
    change(d)
    p = tmp_path / 'rig.yaml'
    p.write_text(yaml.safe_dump(d))
    return p


@pytest.mark.parametrize('args, message', [
    (lambda t: ['--rig', str(_bad_rig(t, lambda d: d['platform'].__setitem__('mass', 'heavy')))],
     'platform.mass'),
    (lambda t: ['--rig', str(_bad_rig(t, lambda d: d['platform'].__setitem__('mass', '200 lb')))],
     'platform.mass'),
    (lambda t: ['--scenario', str(_over_limit(t))], 'max_force'),
    (lambda t: ['--gains', str(_other_rig_gains(t))], 'rig'),
    (lambda t: ['--param', 'nosuchnode.x=1'], 'no such node'),
    (lambda t: ['--rate', '0'], 'rate = 0.0 must be a positive number'),
    (lambda t: ['--rate', 'nan'], 'rate = nan must be a positive number'),
    (lambda t: ['--duration', '0'], 'duration = 0.0 must be a positive number'),
    (lambda t: ['--duration', '-2'], 'duration = -2.0 must be a positive number'),
    (lambda t: ['--namespace', 'bad//ns'], "namespace 'bad//ns' must be absolute"),
    (lambda t: ['--namespace', '/bad//ns'], 'an empty part'),
    (lambda t: ['--namespace', '/rig/2nd'], "the part '2nd'"),
    (lambda t: ['--namespace', '/maglev/'], 'an empty part'),
    (lambda t: ['--scenario', str(_after_the_end(t))], 'never be applied'),
])
def test_bad_configuration_starts_nothing(tmp_path, args, message):
    """Checked while the run is prepared: no process is started."""
    out = tmp_path / 'run'
    res = maglev('run', '--out', str(out), '--quiet', *args(tmp_path), env=fresh_env(),
                 timeout=120)
    assert res.returncode == 2
    assert message in res.stderr, res.stderr
    assert not (out / 'pids.yaml').exists()          # no node was started
    assert not (out / 'bag').exists()


@pytest.mark.parametrize('param, message', [
    ('plant_sim.watchdog_periods=0', 'watchdog_periods out of range'),
    ('observer.coast_limit=-3', 'coast_limit out of range'),
    ('plant_sim.mode=fast', 'mode'),
])
def test_out_of_range_node_parameters_stop_the_run_before_the_first_sample(tmp_path, param,
                                                                          message):
    """Ranges live with each node's declaration (rclpy refuses the value at start); the
    bring-up stops the others before the plant produced a sample."""
    out = tmp_path / 'run'
    res = maglev('run', '--out', str(out), '--quiet', '--param', param, env=fresh_env(),
                 timeout=120)
    assert res.returncode == 1 and message in res.stderr, res.stderr
    node = param.split('.')[0]
    assert f'node {node} failed (exit code 2: start-up error)' in res.stderr
    counts = read_bag(out / 'bag').counts
    assert counts.get('/maglev/measurement', 0) == 0 and counts.get('/maglev/command', 0) == 0


def _after_the_end(tmp_path) -> Path:
    p = tmp_path / 'late.yaml'
    p.write_text(yaml.safe_dump({'name': 'late', 'duration': 2.0, 'segments': [
        {'shape': 'step', 'start': 0.5, 'force_y': 50.0},
        {'shape': 'step', 'start': 2.5, 'force_y': 50.0}]}))
    return p


def test_a_run_shorter_than_a_segment_start_says_so(tmp_path):
    import contextlib
    import io

    from maglev_tools.run.graph import RunOptions
    from maglev_tools.run.plan import prepare_run
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        prepare_run(RunOptions(duration=0.3, out=str(tmp_path / 'run')))
    assert 'segments[0] (starts at 0.5 s)' in err.getvalue() and 'never applied' in err.getvalue()


@pytest.mark.parametrize('args, message', [
    (lambda t: ['--plot', '/nonexistent/dir/figure.png'], 'cannot write into /nonexistent/dir'),
    (lambda t: ['--plot', str(t)], 'is a folder'),
    (lambda t: ['--csv', str(_a_file(t))], 'is an existing file'),
    (lambda t: [], 'no such bag'),
])
def test_analyze_outputs_and_paths_give_clear_errors(tmp_path, args, message):
    """Checked before any analysis; no traceback."""
    bag = tmp_path / 'missing' if message == 'no such bag' else HERE.parent / 'data' / 'no-bag'
    res = maglev('analyze', str(bag), *args(tmp_path), env=fresh_env(), timeout=120)
    assert res.returncode == 2, res.stderr
    assert message in res.stderr and 'Traceback' not in res.stderr, res.stderr


def _a_file(tmp_path) -> Path:
    p = tmp_path / 'out.csv'
    p.write_text('already here\n')
    return p


def _over_limit(tmp_path) -> Path:
    p = tmp_path / 'too_much.yaml'
    p.write_text(yaml.safe_dump({'name': 'too_much', 'duration': 2.0, 'segments': [
        {'shape': 'step', 'start': 0.5, 'force_y': 500.0}]}))
    return p


def _other_rig_gains(tmp_path) -> Path:
    from maglev_controller.design import design, load_poles
    from maglev_controller.gains import write_gains
    from maglev_plant.rig import load_rig
    heavy = load_rig(HERE.parent / 'data' / 'heavy_rig.yaml')
    p = tmp_path / 'heavy_gains.yaml'
    write_gains(design(heavy, load_poles()), p)
    return p
