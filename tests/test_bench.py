"""The benchmark's aggregation of repeated realtime runs (no runs: canned results)."""
import pytest

from maglev_tools.bench import runs as bench


def _fake_runs(monkeypatch, results):
    it = iter(results)

    def fake(root, env, seconds, rate, tag, extra=(), loaded=False):
        r = next(it)
        if isinstance(r, Exception):
            raise r
        return {'on_time_fraction': r[0], 'latency_p99_ms': r[1], 'plant_latency_p99_ms': r[2],
                'latency_max_ms': 5.0, 'recorder_lost': 0, 'levitated': True, 'tag': tag}
    monkeypatch.setattr(bench, 'realtime', fake)


def test_realtime_repeats_report_medians_and_the_median_run(monkeypatch, tmp_path):
    _fake_runs(monkeypatch, [(0.985, 0.9, 1.1), (0.991, 0.8, 1.0), (0.990, 1.2, 0.9)])
    r = bench.realtime_repeated(tmp_path, {}, 60.0, 1000.0, 'rt', repeats=3)
    assert r['on_time_fraction'] == pytest.approx(0.990)
    assert r['tag'] == 'rt-2'                       # the run with the median on-time share
    assert r['median_latency_p99_ms'] == pytest.approx(0.9)
    assert r['median_plant_latency_p99_ms'] == pytest.approx(1.0)
    assert [x['on_time_fraction'] for x in r['runs']] == [0.985, 0.991, 0.990]


def test_a_failed_run_counts_as_not_on_time(monkeypatch, tmp_path):
    _fake_runs(monkeypatch, [(0.99, 0.9, 1.0), RuntimeError('watchdog tripped'),
                             RuntimeError('watchdog tripped')])
    r = bench.realtime_repeated(tmp_path, {}, 60.0, 1000.0, 'rt', repeats=3)
    assert r['on_time_fraction'] == 0.0 and not r['levitated']
    assert sum(1 for x in r['runs'] if x['error']) == 2
    assert r['median_latency_p99_ms'] == pytest.approx(0.9)    # of the runs that finished


def test_steal_monitor_reports_the_vm_steal_of_its_time(monkeypatch):
    readings = iter(range(0, 10_000, 2))            # +2 jiffies per 20 ms sample
    monkeypatch.setattr(bench.StealMonitor, '_steal', staticmethod(lambda: next(readings)))
    import time
    with bench.StealMonitor() as mon:
        deadline = time.monotonic() + 5.0
        while len(mon.samples) < 20 and time.monotonic() < deadline:
            time.sleep(0.01)
    f = mon.figures()
    jiffy = 1000.0 / bench.os.sysconf('SC_CLK_TCK')
    n = len(mon.samples)
    assert f['steal_total_ms'] == pytest.approx(2 * (n - 1) * jiffy)
    assert 0 < f['steal_max_200ms_window_ms'] <= f['steal_total_ms']


def test_the_table_of_the_published_figures_states_each_verdict():
    """docs/benchmarks.json (what make bench wrote, plus the kept rows) as the table."""
    import json
    from pathlib import Path

    from maglev_tools.bench.table import format_table, rows
    res = json.loads((Path(__file__).parents[1] / 'docs' / 'benchmarks.json').read_text())
    table = {r[0]: r for r in rows(res)}
    assert table['lockstep speed (separate processes)'][3] == (
        'met' if res['lockstep']['lockstep_sim_s_per_wall_s'] >= 1.5 else 'MISSED')
    rt = table['realtime 1 kHz']
    assert rt[3] == 'met' or rt[3].startswith('MISSED: ')
    if res['realtime']['on_time_fraction'] < 0.99:
        assert 'on time' in rt[3]
    assert table['bag decoding'][3] == 'met' and table['analysis scaling'][3] == 'met'
    text = format_table(list(table.values()))
    assert text.count('\n') == len(table) + 1 and 'realtime 1 kHz, composed loop' in text


def test_a_failed_benchmark_is_a_missed_row():
    from maglev_tools.bench.table import rows
    got = dict((r[0], r) for r in rows({'realtime': {'error': 'watchdog tripped'},
                                         'lockstep': {'error': 'no plant'}}))
    assert got['realtime 1 kHz'][3] == 'MISSED' and got['lockstep speed'][3] == 'MISSED'


def test_the_realtime_row_judges_our_figures_against_the_probe():
    from maglev_tools.bench.table import _realtime
    run = {'on_time_fraction': 0.996, 'latency_p99_ms': 0.9, 'plant_latency_p99_ms': 0.95,
           'plant_latency_max_ms': 12.0, 'probe_max_ms': 11.0,
           'probe_within_period_fraction': 0.9994, 'recorder_lost': 0, 'levitated': True,
           'touchdowns': 0}
    row = {**run, 'runs': [run], 'targets': bench.QUIET}
    name, measured, target, verdict = _realtime('realtime 1 kHz', row)
    assert verdict == 'met' and 'probe: 99.94 %' in measured and 'probe max + 2 ms' in target
    late = {**run, 'plant_latency_max_ms': 20.0, 'touchdowns': 1}
    verdict = _realtime('x', {**late, 'runs': [late], 'targets': bench.QUIET})[3]
    assert verdict == 'MISSED: no touchdown, max age <= probe + 2 ms'


def test_a_realtime_row_whose_every_run_failed_beside_the_probe_still_has_a_row():
    """Every run of the row ended with a watchdog trip (no figures of ours), the probe ran
    beside them: the row says so and misses, rather than the table failing."""
    from maglev_tools.bench.table import _realtime
    run = {'on_time_fraction': 0.0, 'plant_latency_max_ms': None, 'probe_max_ms': 49.7,
           'probe_within_period_fraction': 0.9986, 'recorder_lost': None, 'levitated': False,
           'touchdowns': None, 'error': 'ended after a watchdog trip (stop_after_trip)\n'}
    row = {**run, 'runs': [run], 'targets': bench.QUIET}
    _, measured, _, verdict = _realtime('realtime 1 kHz', row)
    assert 'probe: 99.86 %' in measured and 'our max age: no run ended with one' in measured
    assert '1 of 1 run(s) failed: ended after a watchdog trip' in measured
    assert verdict.startswith('MISSED: on time')


@pytest.mark.parametrize('first, verdict', [(2.4, 'met'), (7.9, 'MISSED')])
def test_the_startup_row_judges_command_to_first_sample(first, verdict):
    from maglev_tools.bench.table import rows
    res = {'startup': {'command_to_first_sample_s': first, 'last_sample_to_exit_s': 3.2,
                       'wall_s': 40.0, 'duration_s': 30.0, 'target_first_s': 3.0},
           }
    row = {r[0]: r for r in rows(res)}['start-up (30 s lockstep run)']
    assert row[1] == (f'command to first sample {first:.1f} s, last sample to exit 3.2 s '
                      f'(wall 40.0 s)')
    assert row[2] == 'first sample <= 3 s' and row[3] == verdict
    failed = {r[0]: r for r in rows({'startup': {'error': 'no plant'}})}['start-up']
    assert failed[3] == 'MISSED'
    res['startup'].update(python_loop_ns=98.4, python_loop_ns_after=131.0)
    row = {r[0]: r for r in rows(res)}['start-up (30 s lockstep run)']
    assert row[1].endswith('; plain Python 98 ns per loop iteration before, 131 after')


def test_the_machines_python_speed_is_a_plausible_time_per_iteration():
    from maglev_tools.bench.timing import python_loop_ns
    ns = python_loop_ns(iterations=20_000, blocks=2)
    assert 1.0 < ns < 10_000.0


def test_the_realtime_row_states_the_loops_cpu_against_the_kernels_budget():
    from maglev_tools.bench.table import _realtime
    run = {'on_time_fraction': 0.92, 'latency_p99_ms': 3.0, 'recorder_lost': 0,
           'levitated': True, 'touchdowns': 0, 'cpu_realtime_percent': 184.0,
           'cpu_budget_percent': 190.0, 'cpu_at_limit': True}
    quiet = {**run, 'cpu_realtime_percent': 120.0, 'cpu_at_limit': False}
    measured = _realtime('x', {**run, 'runs': [run, quiet], 'targets': bench.QUIET})[1]
    assert 'CPU of the realtime processes up to 184 % of 190 %' in measured
    assert "at the kernel's realtime budget in 1 of 2" in measured
    from maglev_tools.bench.runs import _cpu_figures
    assert _cpu_figures(None) == {'cpu_realtime_percent': None}      # an older bag


def test_the_sweep_rows_state_the_scaling_and_judge_the_memory():
    from maglev_tools.bench.table import rows
    sw = {'cases': 200, 'duration_s': 5.0, 'cases_per_s_1_worker': 4.0,
          'cases_per_s_2_workers': 7.0, 'scaling': 1.75, 'peak_rss_mib': 200.0,
          'peak_rss_mib_4x_cases': 205.0, 'cases_4x': 801}
    speed, memory = [r for r in rows({'sweep': sw}) if r[0].startswith('maglev sweep')]
    assert '4.00 cases/s (1 worker)' in speed[1] and '1.75x' in speed[1]
    assert memory[3] == 'met'
    grown = dict(sw, peak_rss_mib_4x_cases=300.0)
    assert [r for r in rows({'sweep': grown}) if 'memory' in r[0]][0][3] == 'MISSED'


def test_the_viewer_row_compares_runs_with_a_client_against_the_runs_without(tmp_path,
                                                                           monkeypatch):
    """Pairs of runs, with and without the viewer; the verdict: each median with it within
    the range of the runs without (canned runs; the client is given as connected)."""
    from maglev_tools.bench import view

    figures = iter([(0.995, 0.7), (0.996, 0.8), (0.999, 0.6), (0.998, 0.75), (0.997, 0.9),
                    (0.9955, 0.65)])      # without, with, without, with, ...

    def fake(root, env, seconds, rate, tag, extra=()):
        assert rate == 1000.0
        on, p99 = next(figures)
        assert ('--view' in extra) == ('-with-' in tag)
        return {'on_time_fraction': on, 'plant_latency_p99_ms': p99, 'latency_p99_ms': p99}

    class Connected:
        def __init__(self, run_dir, timeout=0):
            self.received, self.error = 120, ''

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            pass
    monkeypatch.setattr(view, 'WatchingClient', Connected)
    r = view.viewed(fake, tmp_path, {}, 5.0, 3, rates=(1000.0,))['rates']['1000']
    assert r['without_median_on_time_fraction'] == pytest.approx(0.997)
    assert r['with_median_on_time_fraction'] == pytest.approx(0.996)
    assert r['without_range_plant_latency_p99_ms'] == (0.6, 0.9)
    [(name, measured, target, verdict)] = view.rows({'rates': {'1000': r}})
    assert name == 'realtime 1000 Hz, viewer + Foxglove client'
    assert verdict == 'met' and 'client received 120-120 messages' in measured
    r['with_median_on_time_fraction'] = 0.994             # below every run without it
    assert view._row(r)[3] == 'MISSED'
    r['with_median_on_time_fraction'] = 0.996
    r['with_median_plant_latency_p99_ms'] = 1.2           # above every run without it
    assert view._row(r)[3] == 'MISSED'
    r['with_median_plant_latency_p99_ms'] = 0.75
    r['clients'] = [{'messages': 0, 'error': 'the viewer never listened'}]
    assert view._row(r)[3] == 'MISSED'                      # no client: not measured


@pytest.mark.parametrize('argv, command', [
    ([], 'make bench'),
    (['--only', 'startup', '--repeats', '6'], "make bench ARGS='--only startup --repeats 6'"),
    (['--quick'], "make bench ARGS=--quick"),
])
def test_the_results_name_the_command_that_reproduces_them(argv, command):
    from maglev_tools.bench.machine import bench_command
    assert bench_command(argv) == command


def test_the_stall_rows_say_which_stopped_process_was_not_ridden_through():
    from maglev_tools.bench.stalls import rows
    ok = {'levitated': True, 'touchdowns': 0, 'watchdog': 'ok', 'on_horizon': 140,
          'horizon_longest_run': 140, 'simulator_overruns': 0, 'stop_ms': 150.0}
    res = {'stop_ms': 150.0, 'cases': [
        {**ok, 'plant': 'sim', 'node': 'plant_sim', 'simulator_overruns': 1},
        {**ok, 'plant': 'sim', 'node': 'controller', 'touchdowns': 2, 'levitated': False,
         'safe_state_at_s': 3.158},
        {'plant': 'hardware', 'node': 'observer', 'error': 'sample 3000 not reached'},
        {**ok, 'plant': 'hardware', 'node': 'controller'}]}
    sim, hw = rows(res)
    assert sim[0] == 'SIGSTOP 150 ms, simulator' and sim[3] == 'MISSED: controller'
    assert 'simulator overruns 1' in sim[1] and 'NOT levitated' in sim[1]
    assert 'safe state (tripped) at 3.158 s' in sim[1]
    assert hw[0].endswith('hardware driver + emulator') and hw[3] == 'MISSED: observer'
    res['cases'] = [c for c in res['cases'] if c['node'] != 'controller' and 'error' not in c]
    assert rows(res)[0][3] == 'met'


def test_a_param_override_reaches_the_graphs_of_the_loop_rows(monkeypatch, tmp_path):
    import json

    from maglev_tools.bench import stalls
    seen = {}

    def fake_realtime(root, env, seconds, rate, tag, extra=(), loaded=False):
        seen[tag] = tuple(extra)
        return {'on_time_fraction': 0.995, 'latency_p99_ms': 0.9, 'plant_latency_p99_ms': 0.9,
                'latency_max_ms': 5.0, 'recorder_lost': 0, 'levitated': True}

    def fake_stalled(root, env, plant, node, seconds=0.15, params=()):
        seen[f'stall-{plant}-{node}'] = tuple(params)
        return {'plant': plant, 'node': node, 'levitated': True, 'touchdowns': 0,
                'watchdog': 'ok', 'on_horizon': 140, 'horizon_longest_run': 140,
                'simulator_overruns': 0, 'stop_ms': seconds * 1e3}
    monkeypatch.setattr(bench, 'realtime', fake_realtime)
    monkeypatch.setattr(stalls, 'stalled', fake_stalled)
    param = 'controller.horizon_samples=200'
    assert bench.main(['--only', 'realtime,realtime_hardware,realtime_composed_loop,stalls',
                       '--repeats', '1',
                       '--out', str(tmp_path), '--param', param]) == 0
    assert seen['rt1000-0'] == ('--param', param)
    assert seen['rt1000-hw-0'][-2:] == ('--param', param)
    assert '--plant' in seen['rt1000-hw-0']
    assert seen['rt1000-loop-0'][-2:] == ('--param', param)
    assert {v for k, v in seen.items() if k.startswith('stall-')} == {(param,)}
    results = json.loads(next(tmp_path.glob('results-*.json')).read_text())
    assert results['params'] == [param]
