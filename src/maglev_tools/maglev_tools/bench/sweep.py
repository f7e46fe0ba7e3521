"""Issue 19's rows: `maglev sweep` cases per second with 1 and 2 workers (the scaling) and
the sweeping process's peak memory against the number of cases (flat: results stream to
Parquet, a bounded number of cases is in flight)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import yaml

# a child process runs one sweep and reports its wall time and its own peak RSS
_CHILD = '''
import json, resource, sys, time
from pathlib import Path
from maglev_tools.sweep.cli import run_sweep
from maglev_tools.sweep.spec import load_spec
spec = load_spec(sys.argv[1])
t = time.perf_counter()
n = run_sweep(spec, Path(sys.argv[2]), workers=int(sys.argv[3]), progress=False)
print(json.dumps({"cases": n, "wall_s": time.perf_counter() - t,
                  "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
'''


def _spec(root: Path, cases: int, duration: float) -> Path:
    path = root / f'sweep-bench-{cases}.yaml'
    path.write_text(yaml.safe_dump({
        'name': f'bench{cases}', 'duration': duration, 'seed': 1,
        'sampling': {'method': 'lhs', 'cases': cases},
        'parameters': {'permanent_magnets.K_y': {'scale': [0.8, 1.2]},
                       'platform.J_z': {'scale': [0.8, 1.2]},
                       'platform.mass': {'scale': [0.8, 1.2]}}}))
    return path


def _one(root: Path, env: dict, cases: int, workers: int, duration: float) -> dict:
    out = root / f'sweep-{cases}-w{workers}'
    if out.exists():
        import shutil
        shutil.rmtree(out)
    res = subprocess.run([sys.executable, '-c', _CHILD, str(_spec(root, cases, duration)),
                          str(out), str(workers)], env=env, capture_output=True, text=True)
    if res.returncode:
        raise RuntimeError(f'the sweep failed: {res.stderr[-1000:]}')
    got = json.loads(res.stdout.strip().splitlines()[-1])
    from maglev_tools.sweep.store import read_results
    runtime = read_results(out).column('runtime_s').to_pylist()
    got['cases_per_s'] = got['cases'] / got['wall_s']
    got['case_runtime_median_s'] = sorted(runtime)[len(runtime) // 2]
    return got


def sweep_scaling(root: Path, env: dict, cases: int = 200, duration: float = 5.0) -> dict:
    """Cases per second (wall, start-up included) with 1 and 2 workers on ``cases`` 5 s
    cases; the parent's peak RSS for ``cases`` and for 4x as many (2 workers)."""
    one = _one(root, env, cases, 1, duration)
    two = _one(root, env, cases, 2, duration)
    many = _one(root, env, 4 * cases, 2, duration)
    return {'cases': cases, 'duration_s': duration,
            'cases_per_s_1_worker': one['cases_per_s'],
            'cases_per_s_2_workers': two['cases_per_s'],
            'scaling': two['cases_per_s'] / one['cases_per_s'],
            'case_runtime_median_s': two['case_runtime_median_s'],
            'peak_rss_mib': two['peak_rss_mib'], 'peak_rss_mib_4x_cases': many['peak_rss_mib'],
            'cases_4x': many['cases'], 'cases_per_s_4x': many['cases_per_s'],
            'runs': {'1': one, '2': two, '4x': many}}
