"""What a sweep found, for a designer: pass rates, the region that passes, the spread of
the judged figures and the worst cases, each with the command that reruns it as a recorded
graph run (the case's rig as the plant, the nominal rig for the controller)."""
from __future__ import annotations

import math
import shlex
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from .spec import CRITERIA, SweepSpec

SPREAD = ('delay_margin_s', 'phase_margin_deg', 'gain_margin_upper', 'zero_power_after_s',
          'offset_error', 'peak_command_v', 'peak_current_a', 'spectral_radius')
QUANTILES = (0.0, 0.05, 0.5, 0.95, 1.0)


def _col(table: pa.Table, name: str) -> np.ndarray:
    """A numeric column as floats (a missing value as NaN)."""
    return np.array([math.nan if v is None else v for v in table.column(name).to_pylist()],
                    dtype=float)


def unit_coordinates(spec: SweepSpec, table: pa.Table) -> np.ndarray:
    """(n, d) values as offsets from the nominal in half-widths of the intervals (±1 is the
    edge of the interval on that side)."""
    out = np.empty((table.num_rows, len(spec.parameters)))
    for j, p in enumerate(spec.parameters):
        v = np.asarray(table.column(p.name).to_pylist(), dtype=float)
        half = np.where(v >= p.nominal, p.high - p.nominal, p.nominal - p.low)
        out[:, j] = (v - p.nominal) / np.where(half > 0, half, 1.0)
    return out


def summary(spec: SweepSpec, table: pa.Table) -> dict[str, Any]:
    """The report as a JSON-able dict."""
    n = table.num_rows
    passed = np.array(table.column('passed').to_pylist(), dtype=bool)
    stable = np.array([bool(v) for v in table.column('stable').to_pylist()])
    nominal = np.array(table.column('nominal').to_pylist(), dtype=bool)
    failed = table.column('failed').to_pylist()
    errors = [e for e in table.column('error').to_pylist() if e]
    missed = {c: sum(c in (f or '').split(',') for f in failed)
              for c in (*CRITERIA, 'peak_command', 'delay_margin', 'error')}
    u = unit_coordinates(spec, table)
    region = {}
    for p in spec.parameters:
        v = np.asarray(table.column(p.name).to_pylist(), dtype=float)
        region[p.name] = {'interval': [p.low, p.high], 'nominal': p.nominal,
                          'passed_range': [float(v[passed].min()), float(v[passed].max())]
                          if passed.any() else None,
                          'stable_range': [float(v[stable].min()), float(v[stable].max())]
                          if stable.any() else None}
    # the largest box about the nominal (in half-widths) that holds no failing case
    dist = np.abs(u).max(axis=1)
    radius = float(dist[~passed].min()) if (~passed).any() else None
    spread = {}
    for name in SPREAD:
        v = _col(table, name)
        v = v[np.isfinite(v)]
        spread[name] = ({f'p{int(100 * q)}': float(np.quantile(v, q)) for q in QUANTILES}
                        if v.size else None)
    return {'name': spec.name, 'cases': n, 'passed': int(passed.sum()),
            'stable': int(stable.sum()), 'errors': len(errors),
            'nominal_passed': bool(passed[nominal].all()) if nominal.any() else None,
            'missed': {k: v for k, v in missed.items() if v},
            'pass_radius': radius, 'region': region, 'spread': spread,
            'by_choice': by_choice(spec, table),
            'first_errors': sorted(set(errors))[:3]}


def by_choice(spec: SweepSpec, table: pa.Table) -> list[dict[str, Any]]:
    """Pass counts per combination of the choices that have more than one option (empty
    when nothing is chosen among): which horizon, which stall, which scenario fails."""
    keys = [k for k, options in spec.choices if len(options) > 1]
    if not keys:
        return []
    groups: dict[tuple, dict[str, Any]] = {}
    for row in table.select(['nominal', 'passed', *keys]).to_pylist():
        g = groups.setdefault(tuple(row[k] for k in keys),
                              {'choice': {k: row[k] for k in keys}, 'cases': 0,
                               'passed': 0, 'nominal_passed': None})
        g['cases'] += 1
        g['passed'] += bool(row['passed'])
        if row['nominal']:
            g['nominal_passed'] = bool(row['passed'])
    return list(groups.values())


def worst(spec: SweepSpec, table: pa.Table, k: int | None = None) -> list[dict[str, Any]]:
    """The ``k`` worst cases: failing ones first (unstable before the rest), then by the
    smallest delay margin."""
    k = spec.worst if k is None else k
    rows = table.to_pylist()

    def badness(r):
        dm = r.get('delay_margin_s')
        return (bool(r['passed']), bool(r.get('stable')),
                math.inf if dm is None or math.isnan(dm) else dm)
    return sorted(rows, key=badness)[:k]


def rerun(spec: SweepSpec, row: dict[str, Any], folder: Path) -> str:
    """Write the case's rig file into ``folder/cases`` and return the command that runs the
    case as a recorded graph run (lockstep)."""
    from maglev_plant.files import write_rig_file
    from maglev_plant.rig import default_rig_path, load_rig, perturbed
    nominal_path = spec.rig or str(default_rig_path())
    values = {p.name: row[p.name] for p in spec.parameters}
    rig = perturbed(load_rig(spec.rig), values, name=f'{spec.name}-case-{row["case"]}')
    cases = folder / 'cases'
    cases.mkdir(parents=True, exist_ok=True)
    path = write_rig_file(rig, cases / f'case-{row["case"]:06d}.rig.yaml',
                          f'# case {row["case"]} of sweep {spec.name!r}: {values}\n')
    cmd = ['maglev', 'run', '--mode', 'lockstep', '--duration', f'{spec.duration:g}',
           '--seed', str(row['seed'] % 2 ** 31)]
    scenario = row.get('scenario')
    if scenario and scenario != 'default':
        cmd += ['--scenario', scenario]
    poles = row.get('poles')
    if poles and poles != 'default':
        cmd += ['--poles', poles]
    if spec.gains:
        cmd += ['--gains', spec.gains]
    if spec.controller == 'fixed':      # the plant is the case; the controller knows the file
        cmd += ['--rig', nominal_path, '--param', f'plant_sim.rig_file={path}',
                '--param', f'plant_sim.calibration_file={nominal_path}']
    else:
        cmd += ['--rig', str(path)]
    for key, param in (('sensor_faults', 'plant_sim.sensor_faults'),
                       ('command_drops', 'plant_sim.command_faults')):
        value = row.get(key)
        if value and value not in ('default', 'none'):
            cmd += ['--param', f'{param}=[{", ".join(value.split(";"))}]']
    if row.get('horizon') not in (None, 'default'):
        cmd += ['--param', f'controller.horizon_samples={row["horizon"]}']
    if row.get('horizon_feedback') == 'off':     # the graph's plant side has it on
        cmd.append('--no-horizon-feedback')
    return shlex.join(cmd)


def format_report(doc: dict[str, Any], spec: SweepSpec) -> str:
    """The report as text."""
    lines = [f'sweep {doc["name"]!r}: {doc["cases"]} cases, {doc["passed"]} passed, '
             f'{doc["stable"]} stable (linear), {doc["errors"]} errors; the nominal rig: '
             f'{"passed" if doc["nominal_passed"] else "FAILED"}']
    if doc['missed']:
        lines.append('  missed: ' + ', '.join(f'{k} {v}' for k, v in doc['missed'].items()))
    r = doc['pass_radius']
    lines.append('  every case passed' if r is None else
                 f'  every case within {100 * r:.0f} % of the intervals\' half-widths about '
                 f'the nominal passed (the nearest failing case is there)')
    lines.append(f'  {"parameter":<28} {"interval":>25} {"passed over":>25}')
    for name, g in doc['region'].items():
        lo, hi = g['interval']
        got = g['passed_range']
        lines.append(f'  {name:<28} {lo:>12.5g}..{hi:<12.5g} '
                     + (f'{got[0]:>12.5g}..{got[1]:<12.5g}' if got else f'{"none":>25}'))
    lines.append(f'  {"figure":<22}' + ''.join(f'{q:>11}' for q in
                                              ('min', 'p5', 'median', 'p95', 'max')))
    for name, q in doc['spread'].items():
        if q:
            lines.append(f'  {name:<22}' + ''.join(f'{v:>11.4g}' for v in q.values()))
    if doc.get('by_choice'):
        lines.append('  by choice:')
    for g in doc.get('by_choice', []):
        nominal = {True: ', the nominal rig passed', False: ', the nominal rig FAILED',
                   None: ''}[g['nominal_passed']]
        lines.append('    ' + ', '.join(f'{k} {v}' for k, v in g['choice'].items())
                     + f': {g["passed"]} of {g["cases"]} passed{nominal}')
    for e in doc['first_errors']:
        lines.append(f'  error: {e}')
    return '\n'.join(lines)


def format_worst(rows: list[dict[str, Any]], commands: list[str], spec: SweepSpec) -> str:
    lines = ['worst cases (rerun each as a recorded graph run):']
    for row, cmd in zip(rows, commands):
        vals = ', '.join(f'{p.name.split(".")[-1]} {row[p.name]:.5g}' for p in spec.parameters)
        dm = row.get('delay_margin_s')
        verdict = 'passed' if row['passed'] else f'FAILED ({row["failed"]})'
        lines.append(f'  case {row["case"]}: {vals}: {verdict}'
                     + (f', delay margin {1e3 * dm:.2f} ms' if dm is not None and
                        not math.isnan(dm) else ''))
        lines.append(f'    {cmd}')
    return '\n'.join(lines)
