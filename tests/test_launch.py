"""The launch file is a thin reader of the graph description (launch is not on PyPI, so
the launch API is replaced by recording stand-ins)."""
import importlib.util
import os
import sys
import types

import pytest
import yaml

from maglev_plant.paths import share_path
from maglev_tools.bringup import prepare_run
from maglev_tools.graph import RunOptions


class _Recorder:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _fake_launch(monkeypatch, values):
    launch = types.ModuleType('launch')
    launch.LaunchDescription = lambda entities: entities
    actions = types.ModuleType('launch.actions')
    actions.DeclareLaunchArgument = _Recorder
    actions.OpaqueFunction = _Recorder
    subs = types.ModuleType('launch.substitutions')

    class LaunchConfiguration:
        def __init__(self, name):
            self.name = name

        def perform(self, context):
            return values.get(self.name, context[self.name])
    subs.LaunchConfiguration = LaunchConfiguration
    launch_ros = types.ModuleType('launch_ros')
    ros_actions = types.ModuleType('launch_ros.actions')
    ros_actions.Node = _Recorder
    for name, mod in {'launch': launch, 'launch.actions': actions, 'launch.substitutions': subs,
                      'launch_ros': launch_ros, 'launch_ros.actions': ros_actions}.items():
        monkeypatch.setitem(sys.modules, name, mod)


def _launch(monkeypatch, values):
    """The launch file's entities with ``values`` for its arguments; the nodes it makes."""
    _fake_launch(monkeypatch, values)
    path = share_path('maglev_tools', 'launch', 'rig.launch.py')
    spec = importlib.util.spec_from_file_location('rig_launch', path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    entities = mod.generate_launch_description()
    defaults = {e.args[0]: e.kwargs['default_value'] for e in entities[:-1]}
    return defaults, entities[-1].kwargs['function']({**defaults, **values})


def _launch_nodes(monkeypatch, values):
    return _launch(monkeypatch, values)[1]


def test_launch_file_starts_the_graph_description(monkeypatch, tmp_path):
    out = tmp_path / 'launched'
    defaults, nodes = _launch(monkeypatch, {'out': str(out)})
    assert defaults['scenario'] == 'step100' and defaults['mode'] == 'lockstep'
    plan = prepare_run(RunOptions(out=str(tmp_path / 'direct')))
    assert [(n.kwargs['package'], n.kwargs['executable'], n.kwargs['name']) for n in nodes] == \
        [(s.package, s.executable, s.name) for s in plan.nodes]
    for n in nodes:
        assert n.kwargs['namespace'] == '/maglev'
        assert (out / 'params' / f'{n.kwargs["name"]}.yaml').exists()


def test_composed_graph_runs_observer_and_controller_in_one_process(monkeypatch, tmp_path):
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
    # the launch file keeps the nodes' own names for the composed process
    nodes = _launch_nodes(monkeypatch, {'out': str(tmp_path / 'launched'),
                                        'compose': 'observer,controller'})
    composed = [n for n in nodes if n.kwargs['executable'] == 'container']
    assert len(composed) == 1 and composed[0].kwargs['name'] is None
    assert composed[0].kwargs['arguments'] == ['observer', 'controller']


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
    from maglev_tools.occupied import OccupiedError as RunError, claim_graph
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
    from maglev_tools.occupied import occupancy, start_occupancy_check
    from rosgraph import fresh_env
    env = fresh_env()
    n = int(env['ROS_DOMAIN_ID'])
    for text, want in ((str(n), n), (hex(n), n), (f' {n}', n), ('012', 10)):
        domain, found = occupancy(start_occupancy_check({**env, 'ROS_DOMAIN_ID': text},
                                                        '/nobody_here'))
        assert (domain, found) == (want, []), text


@pytest.mark.parametrize('priority', ['true', 'false'])
def test_launch_file_sets_the_loop_priorities_as_maglev_run(monkeypatch, tmp_path, priority):
    import maglev_tools.bringup as bringup
    monkeypatch.setattr(bringup, 'can_realtime', lambda: True)
    nodes = _launch_nodes(monkeypatch, {'out': str(tmp_path / 'launched'), 'priority': priority})
    got = {n.kwargs['name']: dict(n.kwargs['additional_env']) for n in nodes}
    assert all(n.kwargs.get('prefix') is None for n in nodes)   # no chrt of the process
    for env in got.values():                        # each node dies with the launch
        assert env.pop('MAGLEV_PARENT_PID') == str(os.getpid())
    if priority == 'false':
        assert all(not env for env in got.values())
        return
    key = 'MAGLEV_RT_PRIORITY'
    assert got == {'recorder': {key: '10'}, 'observer': {key: '50'},
                   'controller': {key: '50'}, 'injector': {key: '50'},
                   'plant_sim': {key: '50'}}


def test_composed_processes_get_the_loop_priority():
    from maglev_tools.bringup import RECORDER_PRIORITY, RT_PRIORITY, fifo_priority
    assert fifo_priority(('observer', 'controller')) == RT_PRIORITY
    assert fifo_priority(('recorder',)) == RECORDER_PRIORITY
    assert fifo_priority(('something_else',)) is None
