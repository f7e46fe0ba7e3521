"""A sweep's worst case, rerun as a recorded graph run with the command the report prints:
the graph's plant is the case's rig (it rests where that rig predicts), the controller the
nominal one."""
import json
import shlex

import yaml
from rigprocs import fresh_env, maglev

from maglev_plant.rig import load_rig
from maglev_plant.statics import RestPredictor
from maglev_tools.sweep.cli import run_sweep, write_report
from maglev_tools.sweep.spec import load_spec


def test_the_worst_cases_command_runs_that_plant_in_the_graph(tmp_path):
    spec_path = tmp_path / 'spec.yaml'
    spec_path.write_text(yaml.safe_dump({
        'name': 'rerun', 'duration': 3.0, 'seed': 2,
        'sampling': {'method': 'grid', 'points': 2},
        'parameters': {'permanent_magnets.K_y': {'scale': [0.7, 1.4]}},
        'report': {'worst': 3}}))
    spec = load_spec(spec_path)
    folder = tmp_path / 'sweep'
    run_sweep(spec, folder, workers=1, progress=False)
    doc, _ = write_report(spec, folder)
    nominal_k_y = load_rig().permanent_magnets.K_y
    worst = [w for w in doc['worst'] if w['values']['permanent_magnets.K_y'] != nominal_k_y][0]
    k_y = worst['values']['permanent_magnets.K_y']
    out = tmp_path / 'run'
    res = maglev(*shlex.split(worst['rerun'])[1:], '--out', str(out), '--quiet',
                 env=fresh_env(), timeout=600)
    assert res.returncode in (0, 3), res.stdout + res.stderr      # 3: incomplete record
    params = yaml.safe_load((out / 'params' / 'plant_sim.yaml').read_text())
    assert params['/**']['ros__parameters']['rig_file'].endswith(
        f'case-{worst["case"]:06d}.rig.yaml')
    a = maglev('analyze', str(out), '--json', env=fresh_env())
    m = json.loads(a.stdout)['metrics']
    assert m['verdict']['levitated']
    loaded = m['segments'][-1]
    assert loaded['force_y_n'] == 100.0
    rig = load_rig()
    from maglev_plant.rig import perturbed
    case_rest = RestPredictor(perturbed(rig, {'permanent_magnets.K_y': k_y}))(100.0, 0.0).y
    nominal_rest = RestPredictor(rig)(100.0, 0.0).y
    assert abs(loaded['y_steady'] - case_rest) < 0.03 * abs(case_rest)
    assert abs(case_rest - nominal_rest) > 0.1 * abs(nominal_rest)     # the case is not
