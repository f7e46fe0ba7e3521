"""Honest verdicts: a bag that is not a complete record of its run never gets "yes".

Bags are written with the recorder's own writer from an offline run (levitated, zero
power in the data), with messages left out as a recorder would miss them; the analysis
and `maglev analyze` must then say INCOMPLETE with the counts, and exit 3."""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from maglev_tools.analysis.completeness import EXIT_INCOMPLETE, check_record
from maglev_tools.analysis.pipeline import analyze_bag
from maglev_tools.bag.synthetic import offline_bag

SECONDS = 3.0
CONTEXT = {'plant': 'sim', 'mode': 'lockstep', 'duration_s': str(SECONDS), 'rate_hz': '1000.0',
           'scenario_name': 'step100'}


@pytest.fixture(scope='module')
def offline():
    from maglev_controller.design import design, load_poles
    from maglev_controller.gains import gains_of
    from maglev_plant.rig import load_rig
    from maglev_plant.scenario import load_scenario
    from maglev_tools.analysis.offline import simulate
    rig = load_rig()
    return rig, simulate(rig, gains_of(design(rig, load_poles())), load_scenario('step100', rig),
                         duration=SECONDS)


def _analyze(path):
    return subprocess.run([sys.executable, '-m', 'maglev_tools.cli', 'analyze', str(path)],
                          capture_output=True, text=True, timeout=120)


def test_a_complete_bag_gets_its_yes_and_exit_0(tmp_path, offline):
    rig, res = offline
    offline_bag(tmp_path / 'bag', rig, res, int(SECONDS * 1000), CONTEXT)
    m = analyze_bag(tmp_path / 'bag').metrics
    assert m['record'] == {'complete': True, 'problems': []}
    assert m['verdict']['complete'] and m['verdict']['levitated'] and m['verdict']['zero_power']
    out = _analyze(tmp_path / 'bag')
    assert out.returncode == 0, out.stderr
    assert 'levitated ......... yes' in out.stdout and 'record ............ complete' in out.stdout


def _late_start(topic, k):
    return k < 250                                   # the recorder matched 250 ms late


def _gap(topic, k):
    return topic.endswith('/command') and 1000 <= k < 1100


def _no_truth(topic, k):
    return topic.endswith('/truth')


@pytest.mark.parametrize('drop, n, kinds, counts', [
    (_late_start, 3000, {'before_first'},
     {('before_first', 'measurement'): 250, ('before_first', 'command'): 250}),
    (_gap, 3000, {'lost'}, {('lost', 'command'): 100}),
    (_no_truth, 3000, {'topic_missing'}, {('topic_missing', 'truth'): 0}),
    (None, 2000, {'ended_early'}, {('ended_early', 'measurement'): 1000}),   # ended at 2 s
])
def test_an_incomplete_bag_never_gets_yes(tmp_path, offline, drop, n, kinds, counts):
    rig, res = offline
    offline_bag(tmp_path / 'bag', rig, res, n, CONTEXT, drop=drop)
    m = analyze_bag(tmp_path / 'bag').metrics
    rec = m['record']
    assert not rec['complete'] and not m['verdict']['complete']
    assert {p['kind'] for p in rec['problems']} == kinds, rec
    for (kind, topic), count in counts.items():
        assert [p['count'] for p in rec['problems']
                if (p['kind'], p['topic']) == (kind, topic)] == [count], rec
    out = _analyze(tmp_path / 'bag')
    assert out.returncode == EXIT_INCOMPLETE, out.stderr
    assert ' yes' not in out.stdout.replace('(yes in what was recorded)', '')
    assert 'record ............ INCOMPLETE: ' in out.stdout
    assert 'levitated ......... INCOMPLETE' in out.stdout


def test_the_run_folder_is_analysed_as_its_bag(tmp_path, offline):
    """`maglev analyze RUN_FOLDER` (what `maglev run` prints first) reads RUN_FOLDER/bag."""
    rig, res = offline
    offline_bag(tmp_path / 'run' / 'bag', rig, res, int(SECONDS * 1000), CONTEXT)
    out = _analyze(tmp_path / 'run')
    assert out.returncode == 0, out.stderr
    assert 'levitated ......... yes' in out.stdout


@pytest.mark.parametrize('recorder, kind', [
    (None, 'recorder_count_missing'),
    ({'lost': {'measurement': None, 'state': 0, 'command': 0, 'truth': 0},
      'before_first': {}}, 'several_writers'),
    ({'lost': {'measurement': 0, 'state': 0, 'command': 0}, 'before_first': {}}, 'not_counted'),
])
def test_what_the_recorder_cannot_vouch_for_is_incomplete(recorder, kind):
    counts = {f'/maglev/{t}': 3000 for t in ('measurement', 'state', 'command', 'truth')}
    rec = check_record(CONTEXT, counts, recorder, {})
    assert not rec['complete'] and [p['kind'] for p in rec['problems']] == [kind], rec


@pytest.mark.parametrize('plant, missing', [('sim', ['truth']), ('hardware', [])])
def test_only_the_simulator_owes_the_record_its_truth(plant, missing):
    counts = {f'/maglev/{t}': 3000 for t in ('measurement', 'state', 'command')}
    lost = {'lost': {t: 0 for t in ('measurement', 'state', 'command')}, 'before_first': {}}
    rec = check_record({**CONTEXT, 'plant': plant}, counts, lost, {})
    assert [p['topic'] for p in rec['problems'] if p['kind'] == 'topic_missing'] == missing


def test_simulator_overruns_void_the_realtime_result():
    counts = {f'/maglev/{t}': 3000 for t in ('measurement', 'state', 'command', 'truth')}
    recorder = {'lost': {t: 0 for t in ('measurement', 'state', 'command', 'truth')},
                'before_first': {}}
    rec = check_record({**CONTEXT, 'mode': 'realtime'}, counts, recorder,
                       {'simulator_overruns': 2, 'simulator_overrun_longest_ms': 151.0,
                        'simulator_overrun_at': '3000@151.0ms 5000@6.0ms'})
    assert [p['kind'] for p in rec['problems']] == ['simulator_overruns']
    assert '3000@151.0ms' in rec['problems'][0]['text']
    assert check_record(CONTEXT, counts, recorder, {})['complete']


def _hostile(k):
    """What another publisher sent on the rig topics once, at sample 1500: absurd stamps,
    a 1e6 N load, broken and valid-looking messages."""
    if k != 1500:
        return ()
    from maglev_msgs_py import contract as c
    from maglev_tools.bag.read import STORE
    T = STORE.types

    def joint(sec, names, values):
        return STORE.serialize_cdr(T['sensor_msgs/msg/JointState'](
            header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
                sec=sec, nanosec=0), frame_id=c.FRAME_ID), name=list(names),
            position=np.asarray(values, float), velocity=np.zeros(0), effort=np.zeros(0)),
            'sensor_msgs/msg/JointState')
    V = T['geometry_msgs/msg/Vector3']
    load = STORE.serialize_cdr(T['geometry_msgs/msg/WrenchStamped'](
        header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
            sec=1, nanosec=0), frame_id=c.LOAD_FRAME_ID), wrench=T['geometry_msgs/msg/Wrench'](
            force=V(x=0.0, y=1e6, z=0.0), torque=V(x=0.0, y=0.0, z=0.0))),
        'geometry_msgs/msg/WrenchStamped')
    return [('/maglev/command', joint(2 ** 31 - 1, c.COMMAND_CHANNELS, [1.0, 1.0])),
            ('/maglev/measurement', joint(-100, c.MEASUREMENT_CHANNELS, [0.0] * 6)),
            ('/maglev/state', joint(1, c.STATE_CHANNELS, [math.nan] * 8)),
            ('/maglev/load', load),
            ('/maglev/command', b'\x00\x01\x00\x00garbage')]


def test_the_analysis_survives_any_recorded_message(tmp_path, offline):
    """Messages a second publisher left on the rig topics: the analysis reports and skips
    them (a 2**31 s stamp once made it allocate 250 GiB) and says the record cannot be
    vouched for."""
    rig, res = offline
    offline_bag(tmp_path / 'bag', rig, res, int(SECONDS * 1000), CONTEXT, extra=_hostile)
    out = _analyze(tmp_path / 'bag')
    assert out.returncode == EXIT_INCOMPLETE, out.stderr
    assert 'Traceback' not in out.stderr
    assert 'stamped outside the run left out' in out.stdout
    m = analyze_bag(tmp_path / 'bag').metrics
    assert m['samples'] == int(SECONDS * 1000)
    assert abs(m['segments'][-1]['y_steady'] - m['segments'][-1]['predicted_y_m']) < 2e-5
    assert {p['kind'] for p in m['record']['problems']} == {'several_writers'}, m['record']
    assert {p['topic'] for p in m['record']['problems']} == {'command', 'measurement', 'state',
                                                             'load'}
