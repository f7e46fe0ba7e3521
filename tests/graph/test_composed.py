"""Nodes composed in one process (`maglev run --compose`, `maglev_tools container`): the
same nodes, names, parameters and topics, so the bag is the same as with separate
processes."""
import yaml
from rigprocs import fresh_env, maglev

from maglev_tools.bag.read import read_bag

from .test_graph_lockstep import DATA_TOPICS, _payloads


def test_composed_run_records_the_same_bag(lockstep_run, tmp_path):
    out = tmp_path / 'run'
    res = maglev('run', '--compose', '--scenario', 'step100', '--duration', '5', '--seed', '1',
                 '--out', str(out), '--quiet', '--param', 'controller.saturation_alarm=1',
                 env=fresh_env())
    assert res.returncode == 0, res.stdout + res.stderr
    pids = yaml.safe_load((out / 'pids.yaml').read_text())
    assert 'observer+controller' in pids and 'observer' not in pids and 'controller' not in pids
    params = yaml.safe_load((out / 'params' / 'observer+controller.yaml').read_text())
    # an int for a float: accepted
    assert params['/**/controller']['ros__parameters']['saturation_alarm'] == 1
    assert 'saturation_alarm' not in params['/**/observer']['ros__parameters']
    # same payloads as the separate-process run of the same seed (the override does not act:
    # nothing saturates in this run)
    a, b = _payloads(lockstep_run[0] / 'bag'), _payloads(out / 'bag')
    for topic in DATA_TOPICS:
        assert sorted(a[topic]) == sorted(b[topic]), topic
    names = {d['name'] for d in read_bag(out / 'bag', decode='fast').diagnostics}
    assert {'maglev/observer', 'maglev/controller'} <= names, names


def test_the_whole_loop_in_one_process_records_the_same_bag(lockstep_run, tmp_path):
    out = tmp_path / 'run'
    res = maglev('run', '--compose', 'plant,observer,controller,injector', '--scenario',
                 'step100', '--duration', '5', '--seed', '1', '--out', str(out), '--quiet',
                 env=fresh_env())
    assert res.returncode == 0, res.stdout + res.stderr
    assert set(yaml.safe_load((out / 'pids.yaml').read_text())) == {
        'recorder', 'observer+controller+injector+plant_sim'}
    a, b = _payloads(lockstep_run[0] / 'bag'), _payloads(out / 'bag')
    for topic in DATA_TOPICS:
        assert sorted(a[topic]) == sorted(b[topic]), topic
