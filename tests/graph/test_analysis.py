"""Offline analysis of bags made by the project (no ROS imported by the analysis)."""
import json
import shutil
import subprocess
import sys

import numpy as np
import pytest
from numpy.testing import assert_allclose
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from maglev_controller.gains import load_gains
from maglev_plant.scenario import load_scenario
from maglev_tools.analysis.metrics import summarize
from maglev_tools.analysis.offline import simulate
from maglev_tools.analysis.offline_cli import series_of
from maglev_tools.analysis.pipeline import analyze_bag, rig_of
from maglev_tools.bag.read import STORE, BagError, read_bag


def test_analysis_imports_no_ros(lockstep_run):
    code = ('import sys; from maglev_tools.analysis.pipeline import analyze_bag; '
            f'r = analyze_bag({str(lockstep_run[0] / "bag")!r}, decode="fast"); '
            'from maglev_tools.analysis.plots import figure4; '
            'bad = [m for m in sys.modules if m.split(".")[0] in ("rclpy", "sensor_msgs", '
            '"geometry_msgs", "diagnostic_msgs", "rosgraph_msgs", "std_msgs", '
            '"builtin_interfaces")]; print(bad); assert not bad')
    res = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


def test_bag_metrics_match_the_offline_simulation(lockstep_run):
    """The node graph in lockstep and the one-process simulation are the same loop: the
    same seed gives the same measurements, so the metrics agree (up to float noise)."""
    out = lockstep_run[0]
    bag_res = analyze_bag(out / 'bag')
    rig = rig_of(bag_res.data)
    gains = load_gains(out / 'gains.yaml', rig)
    sim = simulate(rig, gains, load_scenario(out / 'scenario.yaml', rig), seed=1, duration=5.0)
    offline = summarize(series_of(sim, rig), rig)
    online = bag_res.metrics
    for key, value in offline['verdict'].items():
        assert online['verdict'][key] == pytest.approx(value, abs=1e-9), key
    for a, b in zip(online['segments'], offline['segments']):
        for key in ('y_steady', 'a_steady', 'di_a_steady_a', 'di_b_steady_a', 'y_peak_deviation'):
            assert a[key] == pytest.approx(b[key], rel=1e-6, abs=1e-9), key
    for k in ('a', 'b'):
        assert online['axes'][k]['rms_command_v'] == pytest.approx(
            offline['axes'][k]['rms_command_v'], rel=1e-6)
    assert_allclose(bag_res.series.y_a, sim.meas[:, 0], rtol=0, atol=1e-12)


@pytest.mark.parametrize('source', ['auto', 'rosbags'])
def test_fast_decoder_equals_generic_on_every_field(lockstep_run, source):
    """The templates (on the direct source, and on rosbags' batches) give what rosbags'
    deserialiser gives, field by field; the direct source also has the send times."""
    g = read_bag(lockstep_run[0] / 'bag', decode='generic')
    f = read_bag(lockstep_run[0] / 'bag', decode='fast', source=source)
    assert g.columns.keys() == f.columns.keys()
    assert g.diagnostics == f.diagnostics
    for k, a in g.columns.items():
        b = f.columns[k]
        if a is None:
            assert b is None
            continue
        assert a.names == b.names
        assert np.array_equal(a.values, b.values), k
        assert np.array_equal(a.stamp_ns, b.stamp_ns) and np.array_equal(a.receive_ns, b.receive_ns)
        assert a.send_ns is None
        if len(b.stamp_ns):
            assert (b.send_ns is None) == (source == 'rosbags'), k


def test_json_output_follows_the_documented_schema(lockstep_run):
    res = subprocess.run([sys.executable, '-m', 'maglev_tools.cli', 'analyze',
                          str(lockstep_run[0] / 'bag'), '--json'], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    data = json.loads(res.stdout)
    assert set(data) >= {'bag', 'context', 'counts', 'metrics', 'warnings'}
    m = data['metrics']
    assert set(m) >= {'duration_s', 'samples', 'axes', 'touchdown_events', 'segments', 'verdict',
                      'observer', 'timing', 'faults', 'record'}
    assert m['record'] == {'complete': True, 'problems': []}
    assert m['faults'] == {'sensor_fault_at_s': None, 'coasted_samples': 0,
                           'events': m['faults']['events']}
    assert set(m['verdict']) == {'levitated', 'zero_power', 'zero_power_after_s', 'offset_ok',
                                 'complete'}
    seg = m['segments'][-1]
    for key in ('start_s', 'end_s', 'force_y_n', 'torque_z_nm', 'predicted_y_m', 'y_steady',
                'y_settling_s', 'di_a_steady_a', 'zero_power', 'offset_error', 'offset_ok'):
        assert key in seg
    assert set(m['axes']['a']) == {'peak_position_m', 'rms_command_v', 'peak_command_v',
                                   'control_energy_j', 'saturation_time_s'}
    assert m['observer']['rms']['y_a'] < 2e-5          # estimate within ~10 um of the truth
    assert m['timing']['lost_messages']['measurement'] == 0
    cpu = m['cpu']           # every node's own CPU report, from /diagnostics in the bag
    assert set(cpu['nodes']) >= {'plant_sim', 'observer', 'controller', 'recorder'}
    assert all(0 < n['median_percent'] <= 100 * cpu['cpus'] for n in cpu['nodes'].values())
    assert cpu['at_limit'] is None            # lockstep: busy by design, no verdict


def test_plot_and_csv(lockstep_run, tmp_path):
    png, csvdir = tmp_path / 'fig4.png', tmp_path / 'csv'
    res = subprocess.run([sys.executable, '-m', 'maglev_tools.cli', 'analyze',
                          str(lockstep_run[0] / 'bag'), '--plot', str(png), '--csv', str(csvdir)],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 50_000
    meas = (csvdir / 'measurement.csv').read_text().splitlines()
    assert meas[0] == 'receive_ns,stamp_ns,y_a,y_b,i_1,i_2,i_3,i_4'
    assert len(meas) == 5001
    assert (lockstep_run[0] / 'figure4.png').exists()      # `maglev run` wrote one too


def test_compare_puts_runs_side_by_side(lockstep_run, lockstep_rerun):
    res = subprocess.run([sys.executable, '-m', 'maglev_tools.cli', 'compare',
                          str(lockstep_run[0] / 'bag'), str(lockstep_rerun[0] / 'bag'), '--json'],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    rows = {r['metric']: r['values'] for r in json.loads(res.stdout)['rows']}
    assert rows['levitated'] == ['yes', 'yes']
    assert rows['steady y'][0] == rows['steady y'][1]       # deterministic lockstep


def test_missing_metadata_names_the_repair(lockstep_run, tmp_path):
    bag = tmp_path / 'bag'
    shutil.copytree(lockstep_run[0] / 'bag', bag)
    (bag / 'metadata.yaml').unlink()
    with pytest.raises(BagError, match='maglev bag reindex'):
        analyze_bag(bag)
    with pytest.raises(BagError, match='no such bag'):
        analyze_bag(tmp_path / 'nothing')


def test_foreign_bag_is_analysed_as_far_as_it_goes(tmp_path, lockstep_run):
    """Other topics, no run context: warnings say what is missing; metrics still come."""
    src = read_bag(lockstep_run[0] / 'bag')
    bag = tmp_path / 'foreign'
    store = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([lockstep_run[0] / 'bag'], default_typestore=STORE) as r, \
            Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}
        for c in r.connections:
            if c.topic in ('/maglev/measurement', '/maglev/command'):
                conns[c.id] = w.add_connection(c.topic, c.msgtype, typestore=store)
        extra = w.add_connection('/camera/info', 'std_msgs/msg/String', typestore=store)
        w.write(extra, 1, store.serialize_cdr(store.types['std_msgs/msg/String'](data='hi'),
                                              'std_msgs/msg/String'))
        for c, t, raw in r.messages(connections=[x for x in r.connections if x.id in conns]):
            w.write(conns[c.id], t, raw)
    res = analyze_bag(bag)
    text = ' | '.join(res.warnings)
    assert 'no rig in the bag metadata' in text
    assert '/camera/info' in text and 'not part of the rig contract' in text
    assert 'no load messages' in text
    assert res.metrics['samples'] == len(src.columns['measurement'].stamp_ns)
    assert res.metrics['verdict']['levitated']


def test_fast_decoding_in_small_batches_equals_generic(lockstep_run, monkeypatch):
    from maglev_tools.bag import sources
    monkeypatch.setattr(sources, 'BATCH', 333)
    g = read_bag(lockstep_run[0] / 'bag', decode='generic')
    f = read_bag(lockstep_run[0] / 'bag', decode='fast', source='rosbags')
    for k, a in g.columns.items():
        if a is not None:
            assert np.array_equal(a.values, f.columns[k].values), k


def _close(a, b, path=''):
    import math
    if isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            _close(a[k], b[k], f'{path}/{k}')
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _close(x, y, f'{path}[{i}]')
    elif isinstance(a, float) and isinstance(b, float):
        assert math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-15), (path, a, b)
    else:
        assert a == b, (path, a, b)


def test_streaming_analysis_equals_the_whole_bag_at_once(lockstep_run):
    """The fast path streams the bag chunk by chunk (~1 MiB each, two passes); the
    generic path holds it all. Same numbers (running sums to 1e-9)."""
    bag = lockstep_run[0] / 'bag'
    streamed = analyze_bag(bag, decode='fast')
    whole = analyze_bag(bag, decode='generic')
    from maglev_tools.bag.mcapfile import open_chunks
    assert sum(1 for _ in open_chunks(next(bag.glob('*.mcap')))[1]) > 3   # really chunked
    _close(streamed.metrics, whole.metrics)
    assert_allclose(streamed.series.u, whole.series.u, rtol=0, atol=0)


@pytest.mark.parametrize('n', [10, 19_999, 1_000_001])
def test_plot_data_stays_bounded_and_keeps_the_extremes(n):
    from maglev_tools.analysis.metrics import Series
    from maglev_tools.analysis.pipeline import PlotData
    from maglev_tools.analysis.stream import Block
    rng = np.random.default_rng(1)
    pd = PlotData(n)
    spike = n // 3
    for a in range(0, n, 65_536):
        b = min(n, a + 65_536)
        t = np.arange(a, b) * 1e-3
        y = rng.standard_normal(b - a) * 1e-6
        if a <= spike < b:
            y[spike - a] = 5e-3
        s = Series(t, y, y, y, y, np.zeros((b - a, 2)), np.zeros((b - a, 2)))
        pd.feed(Block(s, np.arange(a, b), np.arange(a, b), np.full(b - a, -1), np.zeros(0),
                      np.zeros((0, 8)), np.zeros(0)))
    s = pd.series()
    assert len(s.t) <= 2 * PlotData.LIMIT and (len(s.t) == n or n > PlotData.LIMIT)
    assert s.y_a.max() == 5e-3 and s.t[0] == 0.0 and s.t[-1] == pytest.approx((n - 1) * 1e-3)
