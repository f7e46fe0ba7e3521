"""The four nodes as separate processes, lockstep, zero power, determinism."""
import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from maglev_msgs_py import contract as c
from maglev_plant.linear import zero_power_offset
from maglev_tools.analysis.pipeline import analyze_bag
from maglev_tools.bag.read import STORE, read_bag

DATA_TOPICS = ['/maglev/measurement', '/maglev/state', '/maglev/innovation',
               '/maglev/command', '/maglev/load', '/maglev/truth', '/clock']


def test_levitates_and_reaches_zero_power_at_the_predicted_offset(lockstep_run, rig):
    out, _ = lockstep_run
    res = analyze_bag(out / 'bag')
    m = res.metrics
    assert m['verdict']['levitated']
    seg = [s for s in m['segments'] if s['force_y_n'] == pytest.approx(100.0)][0]
    i0 = rig.electromagnets.bias_current
    assert abs(seg['di_a_steady_a']) < 0.01 * i0 and abs(seg['di_b_steady_a']) < 0.01 * i0
    predicted = zero_power_offset(rig, 100.0, 0.0)[0]
    assert seg['y_steady'] == pytest.approx(predicted, rel=0.02)
    assert seg['y_steady'] < 0        # toward the side the load comes from
    # the true state agrees with the measured one
    truth = read_bag(out / 'bag', decode='fast').columns[c.TRUTH.name]
    y_true = truth.col('y')[-500:].mean()
    assert y_true == pytest.approx(predicted, rel=0.02)


def _payloads(bag):
    out = {}
    with AnyReader([bag], default_typestore=STORE) as r:
        for conn, _, raw in r.messages():
            out.setdefault(conn.topic, []).append(bytes(raw))
    return out


def test_two_runs_give_identical_payloads(lockstep_run, lockstep_rerun):
    a, b = _payloads(lockstep_run[0] / 'bag'), _payloads(lockstep_rerun[0] / 'bag')
    for topic in DATA_TOPICS:
        assert len(a[topic]) == len(b[topic]) > 0, topic
        # payloads sorted by header stamp: arrival order in the bag may interleave
        assert sorted(a[topic]) == sorted(b[topic]), topic


def test_every_node_reports_diagnostics(lockstep_run):
    bag = read_bag(lockstep_run[0] / 'bag', decode='fast')
    names = {d['name'] for d in bag.diagnostics}
    for node in ('maglev/plant_sim', 'maglev/observer', 'maglev/controller', 'maglev/injector',
                 'maglev/recorder'):
        assert node in names, names
    final = [d for d in bag.diagnostics if d['name'] == 'maglev/plant_sim'
             and d['values'].get('final') == 'True']
    assert final and final[-1]['values']['commands_late'] == '0'
    assert final[-1]['values']['watchdog'] == 'ok'


def test_command_stamps_answer_measurements(lockstep_run):
    bag = read_bag(lockstep_run[0] / 'bag', decode='fast')
    meas, cmd = bag.columns[c.MEASUREMENT.name], bag.columns[c.COMMAND.name]
    assert np.array_equal(np.sort(meas.stamp_ns), np.sort(cmd.stamp_ns))
    # one sample per 1 ms (a sample the plant re-sent after a 2 s stall is there twice)
    assert np.all(np.diff(np.unique(meas.stamp_ns)) == 1_000_000)


def test_the_plant_measures_its_sensor_to_command_latency(lockstep_run):
    tm = analyze_bag(lockstep_run[0] / 'bag').metrics['timing']
    lat = tm['sensor_to_command_latency_at_plant_s']
    assert lat['n'] == 5000                        # every sample answered, counted once
    assert 0 < lat['p50'] <= lat['p99'] <= lat['max'] < 2.0


def test_the_plant_reports_its_stepping_time(lockstep_run):
    """The plant's wall time from sample 0 to its last tick is in its final diagnostics
    (what the bench's lockstep row divides by), not only in a log line."""
    bag = read_bag(lockstep_run[0] / 'bag', decode='fast')
    final = [d for d in bag.diagnostics if d['name'] == 'maglev/plant_sim'
             and 'stepping_wall_s' in d['values']]
    assert len(final) == 1                          # the final report only
    wall = float(final[0]['values']['stepping_wall_s'])
    sent = bag.columns[c.MEASUREMENT.name].send_ns
    assert wall >= (int(sent[-1]) - int(sent[0])) / 1e9 > 0   # it spans every sample sent
    tm = analyze_bag(lockstep_run[0] / 'bag').metrics['timing']
    assert tm['plant_stepping_wall_s'] == wall
