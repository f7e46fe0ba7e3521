"""`maglev sweep`: specs, cases, one case's judgement, the engines, the resumable store and
the report (docs/sweeps.md)."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from maglev_controller.verify import closed_loop, loop_margins
from maglev_plant.rig import RigConfigError, load_rig, perturbed
from maglev_tools.sweep.case import linear_check, run_case
from maglev_tools.sweep.cases import cases, count, unit_samples
from maglev_tools.sweep.cli import run_sweep, write_report
from maglev_tools.sweep.spec import SweepSpecError, load_spec, spec_from_dict
from maglev_tools.sweep.store import ResultStore, SweepStoreError, read_results

THREE = {'permanent_magnets.K_y': {'scale': [0.8, 1.2]}, 'platform.J_z': {'scale': [0.8, 1.2]},
         'platform.mass': {'scale': [0.8, 1.2]}}


def _spec(tmp_path, **over):
    data = {'name': 'test', 'duration': 2.0, 'seed': 7,
            'sampling': {'method': 'lhs', 'cases': 5}, 'parameters': THREE, **over}
    path = tmp_path / 'spec.yaml'
    path.write_text(yaml.safe_dump(data))
    return load_spec(path)


@pytest.mark.parametrize('over, words', [
    ({'parameters': {'platform.weight': {'scale': [0.9, 1.1]}}}, ['platform.weight',
                                                                  'mass']),
    ({'parameters': {'platform.mass': {'scale': [1.1, 1.1]}}}, ['LOW must be below']),
    ({'parameters': {'platform.mass': {'spread': 3}}}, ['scale: [LOW, HIGH]']),
    ({'parameters': {'loop.rate': {'scale': [0.5, 1.0]}}}, ['redesign']),
    ({'sampling': {'method': 'sobol'}}, ['sobol', 'grid, lhs, montecarlo']),
    ({'judge': {'require': ['happy']}}, ['happy', 'stable']),
    ({'report': {'map': ['platform.mass', 'platform.J_x']}}, ['report.map', 'J_x']),
    ({'parameters': {}}, ['nothing varies']),
    ({'controller': 'adaptive'}, ['adaptive', 'redesign']),
    ({'choices': {'command_drops': [[[1.0]]]}}, ['[START, DURATION]']),
    ({'choices': {'command_drops': [[[1.0, 0.1]]], 'sensor_faults': [['stuck:y_a:1:0.1']]}},
     ['cannot be combined']),
    ({'choices': {'horizon': [-1]}}, ['horizon', '>= 0']),
])
def test_a_bad_spec_is_refused_naming_the_field(tmp_path, over, words):
    data = {'sampling': {'method': 'lhs', 'cases': 5}, 'parameters': THREE, **over}
    with pytest.raises(SweepSpecError) as err:
        spec_from_dict(data, 'spec.yaml', tmp_path)
    for w in words:
        assert w in str(err.value)


def test_a_shipped_spec_is_found_by_name_and_an_unknown_name_lists_them():
    assert load_spec('robust20').name == 'robust20'
    assert count(load_spec('robust20')) == 1001
    with pytest.raises(SweepSpecError, match='robust20'):
        load_spec('robust99')


def test_the_cases_are_the_same_for_the_same_seed_and_cover_the_intervals(tmp_path):
    spec = _spec(tmp_path, sampling={'method': 'lhs', 'cases': 50})
    a, b = list(cases(spec)), list(cases(spec))
    assert a == b and len(a) == count(spec) == 51
    assert a[0].nominal and not any(c.nominal for c in a[1:])
    assert len({c.seed for c in a}) == len(a)
    u = unit_samples(spec)                 # Latin hypercube: one sample per stratum
    for j in range(u.shape[1]):
        assert sorted(np.floor(u[:, j] * 50).astype(int)) == list(range(50))
    v = np.array([c.values for c in a[1:]])
    for j, p in enumerate(spec.parameters):
        assert p.low <= v[:, j].min() and v[:, j].max() <= p.high
        assert_allclose([p.low, p.high], sorted([0.8 * p.nominal, 1.2 * p.nominal]))
    other = _spec(tmp_path, seed=8, sampling={'method': 'lhs', 'cases': 50})
    assert [c.values for c in cases(other)][1:] != [c.values for c in a][1:]


def test_a_grid_holds_every_corner_and_normal_draws_have_the_interval_as_95_percent(tmp_path):
    grid = _spec(tmp_path, sampling={'method': 'grid', 'points': 3})
    vals = np.array([c.values for c in cases(grid)][1:])
    assert len(vals) == 27
    for corner in np.array(np.meshgrid(*[[p.low, p.high] for p in grid.parameters])
                           ).reshape(3, -1).T:
        assert np.any(np.all(np.isclose(vals, corner), axis=1))
    mc = _spec(tmp_path, sampling={'method': 'montecarlo', 'cases': 4000},
               parameters={'platform.mass': {'scale': [0.9, 1.1], 'distribution': 'normal'}})
    m = np.array([c.values[0] for c in cases(mc)][1:])
    nominal = mc.parameters[0].nominal
    assert_allclose(m.mean(), nominal, rtol=2e-3)
    assert_allclose(np.mean(np.abs(m - nominal) <= 0.1 * nominal), 0.95, atol=0.015)


def test_a_perturbed_rig_has_the_values_and_refuses_impossible_ones(rig):
    r = perturbed(rig, {'platform.mass': 250.0, 'permanent_magnets.K_y': -1e4})
    assert r.platform.mass == 250.0 and r.permanent_magnets.K_y == -1e4
    assert r.platform.J_z == rig.platform.J_z and r.pm_map == rig.pm_map
    with pytest.raises(RigConfigError, match='permanent_magnets.K_y'):
        perturbed(rig, {'permanent_magnets.K_y': 5.0})
    with pytest.raises(RigConfigError, match='coils touch the rails'):
        perturbed(rig, {'electromagnets.gap': 0.5 * rig.electromagnets.gap})
    with pytest.raises(RigConfigError, match='does not exist'):
        perturbed(rig, {'platform.massive': 1.0})


def test_the_loop_on_its_own_plant_is_the_designed_loop(default_design, rig):
    """The mismatch path of the linear check, given the design's own model, is the design's
    closed loop: the same eigenvalues and margins."""
    own = closed_loop(default_design)
    via = closed_loop(default_design, None, default_design.model, (1.0, 1.0))
    assert_allclose(via, own)
    twin = perturbed(rig, {})            # an equal rig that is not the design's object
    got = linear_check(default_design, twin, rig)
    want = [loop_margins(default_design, ch, 1000) for ch in (0, 1)]
    assert got['stable']
    assert_allclose(got['spectral_radius'], np.max(np.abs(np.linalg.eigvals(own))),
                    rtol=1e-9)
    assert_allclose(got['delay_margin_s'], min(m['delay_margin_s'] for m in want),
                    rtol=1e-6)
    assert_allclose(got['gain_margin_upper'], min(m['gain_margin_upper'] for m in want),
                    rtol=1e-5)             # 20 bisections against the design's 40
    assert_allclose(got['gain_margin_lower'], max(m['gain_margin_lower'] for m in want),
                    rtol=1e-5)


def test_the_linear_check_and_the_simulation_agree_on_a_miscalibrated_sensor(tmp_path):
    """Position sensors 0.4 or 3 times as sensitive as the rig file says: the loop on that
    plant is unstable in the linear check (spectral radius > 1), and the simulated loop
    never reaches zero power; at 1.7 times both say stable and zero power."""
    spec = _spec(tmp_path, duration=3.0, sampling={'method': 'grid', 'points': 3},
                 parameters={'sensors.position_gain': {'scale': [0.4, 3.0]}})
    rows = {round(c.values[0] / spec.parameters[0].nominal, 2): run_case(spec, c)
            for c in cases(spec)}
    assert set(rows) == {1.0, 0.4, 1.7, 3.0}
    for scale in (0.4, 3.0):
        r = rows[scale]
        assert not r['stable'] and r['spectral_radius'] > 1.0
        assert not r['zero_power'] and not r['passed'], scale
    for scale in (1.0, 1.7):
        r = rows[scale]
        assert r['stable'] and r['zero_power'] and r['levitated'], scale


def test_a_known_unstable_corner_is_reported_unstable_and_the_nominal_stable(tmp_path):
    """A 2-point grid over the gap (1-2.2x: the coil force falls as 1/gap², k_i with it)
    and J_z (0.25-1x): the corner of the widest gap and the nominal J_z is unstable in the
    linear check and drops in the simulation; the nominal passes."""
    spec = _spec(tmp_path, sampling={'method': 'grid', 'points': 2},
                 parameters={'electromagnets.gap': {'scale': [1.0, 2.2]},
                             'platform.J_z': {'scale': [0.25, 1.0]}})
    out = tmp_path / 'sweep'
    assert run_sweep(spec, out, workers=1, progress=False) == 5
    table = read_results(out).to_pylist()
    rows = {(round(r['electromagnets.gap'], 6), round(r['platform.J_z'], 6)): r
            for r in table if not r['nominal']}
    rig = load_rig()
    g, j = rig.electromagnets.gap, rig.platform.J_z
    nominal, = (r for r in table if r['nominal'])
    assert nominal['passed'] and nominal['stable'] and nominal['levitated']
    corner = rows[(round(2.2 * g, 6), round(j, 6))]
    assert not corner['stable'] and not corner['passed']
    assert 'stable' in corner['failed'].split(',')
    assert not corner['zero_power']
    doc, text = write_report(spec, out)
    assert doc['cases'] == 5 and doc['nominal_passed']
    assert doc['passed'] < 5 and doc['pass_radius'] is not None
    assert 'unstable' not in text or 'FAILED' in text
    assert (out / 'pass_map.png').stat().st_size > 0
    assert (out / 'figures.png').stat().st_size > 0


def test_an_interrupted_sweep_resumes_without_rerunning_a_finished_case(tmp_path):
    spec = _spec(tmp_path, sampling={'method': 'lhs', 'cases': 6}, duration=1.0)
    out = tmp_path / 'sweep'
    assert run_sweep(spec, out, workers=1, progress=False, limit=3) == 3
    first = read_results(out).to_pylist()
    (out / 'results' / 'part-000099.tmp').write_bytes(b'cut short')
    assert run_sweep(spec, out, workers=2, progress=False) == count(spec) - 3
    rows = read_results(out).to_pylist()
    assert sorted(r['case'] for r in rows) == list(range(count(spec)))
    assert [r for r in rows if r['case'] in {f['case'] for f in first}] == first
    assert not list((out / 'results').glob('*.tmp'))
    assert run_sweep(spec, out, workers=1, progress=False) == 0
    with pytest.raises(SweepStoreError, match='another sweep'):
        ResultStore(out, _spec(tmp_path, seed=99))


def test_the_same_seed_gives_the_same_rows_locally_and_on_a_dask_cluster(tmp_path):
    pytest.importorskip('distributed')
    spec = _spec(tmp_path, sampling={'method': 'montecarlo', 'cases': 5}, duration=1.0)
    run_sweep(spec, tmp_path / 'local', workers=2, progress=False)
    run_sweep(spec, tmp_path / 'dask', workers=2, scheduler='local', progress=False)
    a = read_results(tmp_path / 'local').drop_columns(['runtime_s'])
    b = read_results(tmp_path / 'dask').drop_columns(['runtime_s'])
    assert a.num_rows == count(spec) and a.equals(b)


def test_one_case_is_judged_from_its_own_run(tmp_path):
    spec = _spec(tmp_path, judge={'max_peak_command_v': 1.0})
    row = run_case(spec, next(iter(cases(spec))))
    assert row['nominal'] and row['stable'] and row['levitated'] and row['zero_power']
    assert row['peak_command_v'] > 1.0 and not row['passed']
    assert row['failed'] == 'peak_command'


def test_an_identified_rig_sweeps_its_confidence_intervals(tmp_path, rig):
    from maglev_tools.identify.model import PARAMETERS, values_of
    values = values_of(rig)
    doc = {'parameters': {p.name: {'value': float(v), 'ci95': 0.02 * abs(float(v)),
                                   'input': float(v), 'unit': p.unit}
                          for p, v in zip(PARAMETERS, values)}}
    (tmp_path / 'identification.json').write_text(json.dumps(doc))
    spec = _spec(tmp_path, identified='identification.json', parameters={})
    by = {p.name: p for p in spec.parameters}
    assert set(by) == {'platform.mass', 'platform.J_z', 'permanent_magnets.K_y',
                       'permanent_magnets.C_y', 'electromagnets.area', 'electromagnets.gap',
                       'electromagnets.resistance', 'sensors.position_gain'}
    assert all(p.distribution == 'normal' for p in spec.parameters)
    assert_allclose([by['platform.mass'].low, by['platform.mass'].high],
                    [0.98 * rig.platform.mass, 1.02 * rig.platform.mass])
    area = rig.electromagnets.area           # Γ ∝ area with the turns kept
    assert_allclose([by['electromagnets.area'].low, by['electromagnets.area'].high],
                    [0.98 * area, 1.02 * area])
    doc['parameters']['mass']['value'] *= 1.1
    (tmp_path / 'identification.json').write_text(json.dumps(doc))
    with pytest.raises(SweepSpecError, match='mass'):
        _spec(tmp_path, identified='identification.json', parameters={})


def test_the_worst_case_rerun_command_names_a_rig_file_with_its_values(tmp_path):
    from maglev_tools.sweep.report import rerun
    spec = _spec(tmp_path)
    row = {'case': 3, 'seed': 12345, 'scenario': 'step100', 'platform.mass': 210.0,
           'platform.J_z': 26.0, 'permanent_magnets.K_y': -31000.0}
    cmd = rerun(spec, row, tmp_path)
    path = tmp_path / 'cases' / 'case-000003.rig.yaml'
    assert f'plant_sim.rig_file={path}' in cmd and '--mode lockstep' in cmd
    assert 'plant_sim.calibration_file=' in cmd
    got = load_rig(path)
    assert (got.platform.mass, got.platform.J_z, got.permanent_magnets.K_y) == (
        210.0, 26.0, -31000.0)


def test_the_nominal_design_from_the_gain_cache_is_the_design(tmp_path, monkeypatch, rig,
                                                              default_design):
    """Cold (designed and cached) and warm (read from the cache): the gains, the observer
    model and the margins of the design itself, bit for bit."""
    from maglev_controller.gains import gains_of
    from maglev_tools.sweep.case import nominal_design
    monkeypatch.setenv('MAGLEV_GAIN_CACHE', str(tmp_path / 'cache'))
    want = gains_of(default_design)
    for _ in ('cold', 'warm'):
        d, g = nominal_design(rig, None)
        assert np.array_equal(d.K, default_design.K) and np.array_equal(d.L, default_design.L)
        for name in ('Phi', 'G0', 'G1', 'C', 'L', 'K'):
            assert np.array_equal(getattr(g, name), getattr(want, name)), name
        for name in ('Phi_p', 'Gam_p', 'Phi_m', 'G0_m', 'G1_m', 'C_m'):
            assert np.array_equal(getattr(d.model, name), getattr(default_design.model, name))
    assert list((tmp_path / 'cache').glob('*.yaml'))


def test_a_lost_command_window_rides_through_on_the_horizon_and_not_on_plain_hold(tmp_path):
    """The choices command_drops x horizon: 100 ms of lost commands under the 100 N load
    touch down with plain hold (horizon 0) and not on the controller's default horizon;
    the rerun command carries both (the plant side's feedback on, as in the graph)."""
    from maglev_tools.sweep.report import rerun
    spec = _spec(tmp_path, duration=2.5, sampling={'method': 'montecarlo', 'cases': 1},
                 parameters={'platform.mass': {'scale': [0.95, 1.05]}},
                 choices={'command_drops': [[[1.7, 0.1]]], 'horizon': [0, 150]})
    rows = {dict(c.choice)['horizon']: run_case(spec, c) for c in cases(spec) if c.nominal}
    assert rows[150]['levitated'] and rows[150]['touchdowns'] == 0
    assert not rows[0]['levitated'] and rows[0]['touchdowns'] > 0
    assert rows[0]['command_drops'] == 'drop:1.7:0.1'
    cmd = rerun(spec, rows[0], tmp_path)
    assert 'plant_sim.command_faults=[drop:1.7:0.1]' in cmd
    assert 'controller.horizon_samples=0' in cmd
    assert '--no-horizon-feedback' not in cmd


@pytest.mark.parametrize('to_group', [True, False], ids=['terminal', 'process'])
def test_ctrl_c_keeps_the_finished_cases_and_the_same_command_resumes(tmp_path, to_group):
    """A real interruption: SIGINT to a running `maglev sweep` once a part is written (as a
    terminal's Ctrl-C, to the whole process group, or to the sweeping process alone); it
    lets the running batches finish, exits 130 with whole parts only, and the same command
    runs the rest, none twice."""
    import signal
    import subprocess
    import sys
    import time
    spec_path = tmp_path / 'spec.yaml'
    spec_path.write_text(yaml.safe_dump({
        'name': 'cut', 'duration': 0.5, 'seed': 5, 'sampling': {'method': 'lhs', 'cases': 500},
        'parameters': THREE}))      # parts of 64 rows: the first comes long before the end
    out = tmp_path / 'sweep'
    cmd = [sys.executable, '-m', 'maglev_tools.cli', 'sweep', str(spec_path), '--out', str(out),
           '--workers', '1', '--quiet']
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    deadline = time.monotonic() + 300
    while not list((out / 'results').glob('part-*.parquet')):
        assert proc.poll() is None, proc.stdout.read()
        assert time.monotonic() < deadline, 'no part written in 300 s'
        time.sleep(0.05)
    if to_group:
        os.killpg(proc.pid, signal.SIGINT)          # Ctrl-C reaches the whole group
    else:
        proc.send_signal(signal.SIGINT)
    text, _ = proc.communicate(timeout=300)
    assert proc.returncode == 130, text
    assert 'resume' in text
    assert not list((out / 'results').glob('*.tmp'))
    first = read_results(out).to_pylist()
    assert 0 < len(first) < 501
    res = subprocess.run([*cmd[:-2], '2', '--quiet'], capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    rows = read_results(out).to_pylist()
    assert sorted(r['case'] for r in rows) == list(range(501))
    assert [r for r in rows if r['case'] in {f['case'] for f in first}] == first


def test_a_gains_file_is_the_fixed_controller_the_cases_are_tested_with(tmp_path,
                                                                       default_design):
    """`gains: FILE`: the file's controller on every case; on the nominal rig it gives the
    row of the design it was written from, and the rerun command passes it on."""
    from maglev_controller.gains import write_gains
    from maglev_tools.sweep.report import rerun
    write_gains(default_design, tmp_path / 'gains.yaml')
    with_file = _spec(tmp_path, gains='gains.yaml', duration=1.0)
    designed = _spec(tmp_path, duration=1.0)
    a = run_case(with_file, next(iter(cases(with_file))))
    b = run_case(designed, next(iter(cases(designed))))
    for key in ('stable', 'spectral_radius', 'delay_margin_s', 'levitated', 'peak_command_v',
                'peak_current_a', 'offset_error'):
        assert a[key] == b[key], key
    assert f'--gains {tmp_path / "gains.yaml"}' in rerun(with_file, a, tmp_path)
    with pytest.raises(SweepSpecError, match='controller: fixed'):
        _spec(tmp_path, gains='gains.yaml', controller='redesign')


def test_redesign_designs_each_case_for_its_own_rig_and_rate(tmp_path, rig):
    """controller: redesign: each case's loop is designed for that case's rig (here the
    loop rate varies), so its linear check is the design's own closed loop."""
    from maglev_controller.design import design, load_poles
    from maglev_controller.verify import closed_loop as loop
    spec = _spec(tmp_path, controller='redesign', duration=1.0,
                 sampling={'method': 'montecarlo', 'cases': 1},
                 parameters={'loop.rate': {'scale': [0.8, 1.2]}})
    case = list(cases(spec))[1]
    row = run_case(spec, case)
    own = design(perturbed(rig, case.value_map(spec)), load_poles())
    assert row['stable'] and row['levitated'] and not row.get('error')
    assert_allclose(row['spectral_radius'], np.max(np.abs(np.linalg.eigvals(loop(own)))),
                    rtol=1e-12)
    assert_allclose(row['delay_margin_s'], min(m['delay_margin_s']
                                               for m in own.report['margins']), rtol=1e-3)


def test_the_spec_in_docs_sweeps_md_is_a_valid_spec():
    import re
    from pathlib import Path
    text = (Path(__file__).resolve().parent.parent / 'docs' / 'sweeps.md').read_text()
    block = re.search(r'```yaml\n(name: mine.*?)```', text, re.S).group(1)
    spec = spec_from_dict(yaml.safe_load(block), 'docs/sweeps.md')
    assert count(spec) == 8 * 1001 and spec.judge.min_delay_margin_s == 0.002


def test_the_report_counts_passes_per_combination_of_the_choices(tmp_path):
    """A sweep with choices reports each combination's pass count and its nominal case,
    so a horizon that holds is not hidden in the failures of one that does not."""
    import pyarrow as pa

    from maglev_tools.sweep.report import SPREAD, by_choice, format_report, summary
    spec = _spec(tmp_path, parameters={'platform.mass': {'scale': [0.95, 1.05]}},
                 choices={'command_drops': [[], [[3.0, 0.15]]], 'horizon': [150, 200]})
    drops = ['none', 'none', 'drop:3:0.15', 'drop:3:0.15', 'drop:3:0.15', 'drop:3:0.15']
    horizons = ['150', '200', '150', '150', '200', '200']
    passed = [True, True, False, True, True, True]
    nominal = [True, True, True, False, True, False]
    table = pa.table({'case': list(range(6)), 'nominal': nominal, 'passed': passed,
                      'command_drops': drops, 'horizon': horizons,
                      'scenario': ['step100'] * 6, 'platform.mass': [200.0] * 6,
                      'stable': [True] * 6, 'failed': ['' if p else 'levitated' for p in passed],
                      'error': [None] * 6,
                      **{name: [1.0] * 6 for name in SPREAD}})
    groups = by_choice(spec, table)
    assert [(g['choice'], g['passed'], g['cases'], g['nominal_passed']) for g in groups] == [
        ({'command_drops': 'none', 'horizon': '150'}, 1, 1, True),
        ({'command_drops': 'none', 'horizon': '200'}, 1, 1, True),
        ({'command_drops': 'drop:3:0.15', 'horizon': '150'}, 1, 2, False),
        ({'command_drops': 'drop:3:0.15', 'horizon': '200'}, 2, 2, True)]
    text = format_report(summary(spec, table), spec)
    assert ('command_drops drop:3:0.15, horizon 150: 1 of 2 passed, the nominal rig FAILED'
            in text)
    assert by_choice(_spec(tmp_path), table) == []      # nothing chosen among: no table
