"""The launch file and `maglev run` share one description of a run: its options
(runargs), its nodes (graph), their launch actions and environment (launch_plan). These
tests need no launch; tests/graph/test_ros2cli.py runs the real `ros2 launch`."""
import argparse
import os

import pytest
import yaml

from maglev_msgs_py.node import matching
from maglev_tools.run.graph import MATCHED_DIR, START_GATE, RunOptions
from maglev_tools.run.launch_plan import node_actions
from maglev_tools.run.options import ARGUMENTS, RunArgumentError, add_arguments, choose, from_launch
from maglev_tools.run.plan import prepare_run


def _parsed(argv: list[str]) -> dict:
    p = argparse.ArgumentParser()
    add_arguments(p)
    return vars(p.parse_args(argv))


def test_every_option_has_one_description_and_both_front_ends_agree():
    assert all(a.help for a in ARGUMENTS)
    # the defaults: maglev run with no flags == the launch with no arguments
    assert choose(_parsed([])) == from_launch({})
    argv = ['--plant', 'hardware', '--mode', 'realtime', '--duration', '7.5', '--seed', '3',
            '--param', 'controller.saturation_alarm=0.5', '--param', 'observer.x=1',
            '--compose', 'observer,controller', '--emulator', '--network',
            '--no-realtime-priority', '--namespace', '/rig2']
    text = {'plant': 'hardware', 'mode': 'realtime', 'duration': '7.5', 'seed': '3',
            'param': 'controller.saturation_alarm=0.5 observer.x=1',
            'compose': 'observer,controller', 'emulator': 'true', 'network': 'true',
            'priority': 'false', 'namespace': '/rig2'}
    a, b = choose(_parsed(argv)), from_launch(text)
    assert a == b
    assert a.options.overrides == {'controller': {'saturation_alarm': 0.5}, 'observer': {'x': 1}}
    assert (a.network, a.priority, a.options.rate) == (True, False, None)


@pytest.mark.parametrize('text, match', [
    ({'duration': 'long'}, "duration:='long': write a number"),
    ({'seed': '1.5'}, "seed:='1.5': write an integer"),
    ({'emulator': 'maybe'}, "emulator:='maybe': write true or false"),
    ({'plant': 'rocket'}, "plant:='rocket'; allowed: sim, hardware"),
    ({'param': 'controller.gain'}, "param 'controller.gain': write NODE.NAME=VALUE"),
])
def test_bad_launch_arguments_name_the_argument_and_the_fix(text, match):
    with pytest.raises(RunArgumentError, match=match):
        from_launch(text)


def test_launch_actions_are_the_graph_description(tmp_path):
    plan = prepare_run(RunOptions(out=str(tmp_path / 'run')))
    actions = node_actions(plan)
    assert [(a['package'], a['executable'], a['name'], a['exec_name']) for a in actions] == \
        [(s.package, s.executable, s.name, s.name) for s in plan.nodes]
    for a, spec in zip(actions, plan.nodes):
        assert a['namespace'] == '/maglev'
        assert a['parameters'] == [str(spec.params_file)] and spec.params_file.exists()
        env = a['additional_env']
        assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'   # unless network
        assert env['MAGLEV_PARENT_PID'] == str(os.getpid())        # dies with the launch
        assert float(a['sigterm_timeout']) >= 10
    # every process joins at the start gate, and every node reports its matched peers
    # where the plant side looks for them before its first sample (both front ends)
    names = 'recorder,observer,controller,injector,plant_sim'
    for a in actions:
        env = a['additional_env']
        assert env['MAGLEV_START_GATE'] == str(plan.run_dir / START_GATE)
        assert env[matching.ENV_DIR] == str(plan.run_dir / MATCHED_DIR)
        assert env[matching.ENV_NODES] == names
    assert plan.nodes[-1].parameters['start_grace'] == 0.0     # no grace in a bring-up
    viewed = prepare_run(RunOptions(out=str(tmp_path / 'run2'), view='127.0.0.1:0'))
    viewer = next(a for a in node_actions(viewed) if a['name'] == 'viewer')
    assert matching.ENV_DIR not in viewer['additional_env']    # a watcher holds up nothing
    assert node_actions(viewed)[0]['additional_env'][matching.ENV_NODES] == names
    assert node_actions(plan, network=True)[0]['additional_env'][
        'ROS_AUTOMATIC_DISCOVERY_RANGE'] != 'LOCALHOST'


def test_composed_graph_runs_observer_and_controller_in_one_process(tmp_path):
    plan = prepare_run(RunOptions(out=str(tmp_path / 'run'), compose=('observer', 'controller'),
                                  overrides={'controller': {'saturation_alarm': 0.5}}))
    names = [s.name for s in plan.nodes]
    assert names == ['recorder', 'observer+controller', 'injector', 'plant_sim']
    spec = plan.nodes[1]
    assert (spec.package, spec.executable) == ('maglev_tools', 'container')
    assert spec.node_names == ('observer', 'controller') == tuple(spec.arguments)
    doc = yaml.safe_load(spec.params_file.read_text())
    assert set(doc) == {'/**/observer', '/**/controller'}
    assert doc['/**/controller']['ros__parameters']['saturation_alarm'] == 0.5
    assert doc['/**/observer']['ros__parameters']['gains_file'].endswith('gains.yaml')
    # the launch keeps the nodes' own names for the composed process, labelled by them
    composed = node_actions(plan)[1]
    assert composed['name'] is None and composed['exec_name'] == 'observer+controller'
    assert composed['arguments'] == ['observer', 'controller']


def test_a_composed_plant_still_starts_last(tmp_path):
    plan = prepare_run(RunOptions(out=str(tmp_path / 'run'),
                                  compose=('plant', 'controller', 'observer', 'injector')))
    assert [s.name for s in plan.nodes] == ['recorder', 'observer+controller+injector+plant_sim']
    assert plan.nodes[-1].node_names == ('observer', 'controller', 'injector', 'plant_sim')


@pytest.mark.parametrize('names', [('observer',), ('observer', 'recorder'), ('observer', 'x')])
def test_bad_compositions_are_refused_with_the_choices(tmp_path, names):
    with pytest.raises(ValueError, match='give two or more of .*observer'):
        prepare_run(RunOptions(out=str(tmp_path / 'run'), compose=names))


def test_one_run_per_domain_and_namespace(monkeypatch, tmp_path):
    from maglev_tools.run.occupied import OccupiedError as RunError
    from maglev_tools.run.occupied import claim_graph
    held = claim_graph(77, '/maglev')
    with pytest.raises(RunError, match='ROS_DOMAIN_ID=77 and namespace /maglev'):
        claim_graph(77, '/maglev')
    # the lock does not depend on the caller's TMPDIR
    monkeypatch.setenv('TMPDIR', str(tmp_path))
    import tempfile
    monkeypatch.setattr(tempfile, 'tempdir', None)     # re-read TMPDIR
    with pytest.raises(RunError, match='ROS_DOMAIN_ID=77 and namespace /maglev'):
        claim_graph(77, '/maglev')
    other = claim_graph(77, '/maglev2')      # another namespace: fine
    other.close()
    held.close()
    claim_graph(77, '/maglev').close()       # free again


def test_the_domain_is_the_one_rcl_reads(tmp_path):
    """ROS_DOMAIN_ID is read by rcl as C's strtoul(base 0): the run's lock is keyed by
    that number, asked of rcl with the nodes' own environment."""
    from rigprocs import fresh_env

    from maglev_tools.run.occupied import occupancy, start_occupancy_check
    env = fresh_env()
    n = int(env['ROS_DOMAIN_ID'])
    for text, want in ((str(n), n), (hex(n), n), (f' {n}', n), ('012', 10)):
        domain, found = occupancy(start_occupancy_check({**env, 'ROS_DOMAIN_ID': text},
                                                        '/nobody_here'))
        assert (domain, found) == (want, []), text


@pytest.mark.parametrize('priority, mode', [(True, 'lockstep'), (True, 'realtime'),
                                            (False, 'lockstep')])
def test_launch_sets_the_loop_priorities_as_maglev_run(monkeypatch, tmp_path, priority, mode):
    """The loop at 50; the recorder below it in realtime (the loop has deadlines) and at
    the loop's priority in lockstep (nothing has, and the plant does not wait for it)."""
    import maglev_tools.run.launch_plan as launch_plan
    monkeypatch.setattr(launch_plan, 'can_realtime', lambda: True)
    plan = prepare_run(RunOptions(out=str(tmp_path / 'run'), mode=mode))
    got = {a['name']: a['additional_env'].get('MAGLEV_RT_PRIORITY')
           for a in node_actions(plan, priority=priority)}
    assert all(a.get('prefix') is None for a in node_actions(plan))   # no chrt of the process
    if not priority:
        assert set(got.values()) == {None}
        return
    assert got == {'recorder': '10' if mode == 'realtime' else '50', 'observer': '50',
                   'controller': '50', 'injector': '50', 'plant_sim': '50'}


def test_composed_processes_get_the_loop_priority():
    from maglev_tools.run.env import RECORDER_PRIORITY, RT_PRIORITY, fifo_priority
    assert fifo_priority(('observer', 'controller')) == RT_PRIORITY
    assert fifo_priority(('recorder',)) == RECORDER_PRIORITY
    assert fifo_priority(('recorder',), 'lockstep') == RT_PRIORITY
    assert fifo_priority(('something_else',)) is None


def test_both_front_ends_stop_in_one_order():
    from maglev_tools.run.graph import stop_order
    assert stop_order(['recorder', 'observer', 'hardware_driver', 'lifecycle',
                       'board_emulator']) == [['observer', 'hardware_driver', 'lifecycle'],
                                              ['recorder'], ['board_emulator']]
    assert stop_order(['recorder', 'plant_sim']) == [['plant_sim'], ['recorder'], []]
