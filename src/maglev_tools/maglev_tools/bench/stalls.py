"""`make bench` row ``stalls`` (issue 14's SIGSTOP target): each loop process of a 1 kHz
realtime run stopped for 150 ms (SIGSTOP, then SIGCONT) once the platform has settled
under the step100 load, for the simulator and for the hardware driver with the board
emulator. What the loop did comes from the run's own analysis of its bag: touchdowns,
the watchdog, the simulator's overruns and the stall the analysis put on the stopped
process; from the plant side's record of every tick (``applied.bin``, the board's own
report on the hardware path), how many ticks ran on the command horizon and at zero
voltage (the safe state after a trip) and from when."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from maglev_plant.appliedlog import APPLIED_FILE
from maglev_tools.run.pause import pause_node

STOP_S = 0.15               # the target: a stop of any single loop process <= 150 ms
CASES = (('sim', 'plant_sim'), ('sim', 'observer'), ('sim', 'controller'),
         ('hardware', 'hardware_driver'), ('hardware', 'observer'),
         ('hardware', 'controller'))


def param_args(params) -> tuple[str, ...]:
    """`maglev run` arguments for the overrides ``params`` (NODE.NAME=VALUE each)."""
    return tuple(x for p in params for x in ('--param', p))


def stalled(root: Path, env: dict, plant: str, node: str, seconds: float = STOP_S,
            duration: float = 8.0, params: tuple[str, ...] = ()) -> dict:
    """One realtime run with ``node`` stopped for ``seconds``: the loop's figures
    (``params``: `maglev run --param` overrides, NODE.NAME=VALUE)."""
    from maglev_tools.analysis.pipeline import analyze_bag
    out = root / f'stall-{plant}-{node}'
    shutil.rmtree(out, ignore_errors=True)
    extra = ['--plant', 'hardware', '--emulator'] if plant == 'hardware' else []
    proc = subprocess.Popen([sys.executable, '-m', 'maglev_tools.cli', 'run', '--mode',
                             'realtime', '--duration', str(duration), '--out', str(out),
                             '--quiet', *extra, *param_args(params)],
                            env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        pause_node(out, node, seconds, alive=lambda: proc.poll() is None)
        _, stderr = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    m = analyze_bag(out / 'bag', decode='fast').metrics
    tm = m['timing']
    applied = _applied(out / APPLIED_FILE, duration)
    episodes = [e for e in (m.get('loop_stalls') or {}).get('episodes', [])
                if e['process'] == node]
    return {'plant': plant, 'node': node, 'stop_ms': seconds * 1e3,
            'returncode': proc.returncode, 'levitated': m['verdict']['levitated'],
            'touchdowns': m.get('touchdown_events'), 'watchdog': tm.get('watchdog'),
            **applied,
            'simulator_overruns': tm.get('simulator_overruns', 0),
            'board_overruns': tm.get('board_overruns', 0),
            'longest_stall_ms': max((e['longest_ms'] for e in episodes), default=None),
            **({'stderr': stderr[-300:]} if proc.returncode not in (0, 3) else {})}


def _applied(path: Path, duration: float, period: float = 1e-3) -> dict:
    """What the plant side applied, tick by tick (the simulator's own record, or what the
    board reported): ticks on the horizon, the longest run of them, and when it first
    applied zero voltage (the safe state after a watchdog trip) once the loop had
    answered, if that was before the run's last 50 ms (a board left alone at the end of a
    run trips too)."""
    from maglev_plant.appliedlog import read_applied
    from maglev_plant.watchdog import APPLIED_KINDS
    codes = read_applied(path).codes
    on = np.concatenate([[0], (codes == APPLIED_KINDS.index('horizon')).astype(np.int8), [0]])
    edges = np.flatnonzero(np.diff(on))
    end = max(0, int(round((duration - 0.05) / period)))
    zero = np.flatnonzero(codes[:end] == APPLIED_KINDS.index('zero'))
    answered = np.flatnonzero(codes == APPLIED_KINDS.index('on_time'))
    zero = zero[zero > answered[0]] if answered.size else zero[:0]   # not before the 1st answer
    return {'on_horizon': int(on.sum()),
            'horizon_longest_run': int((edges[1::2] - edges[::2]).max(initial=0)),
            'safe_state_at_s': round(float(zero[0]) * period, 3) if zero.size else None}


def stalls(root: Path, env: dict, seconds: float = STOP_S,
           params: tuple[str, ...] = ()) -> dict:
    """Every case of :data:`CASES` (``params``: as :func:`stalled`); a case that fails is
    a finding, not a crash."""
    cases = []
    for plant, node in CASES:
        try:
            cases.append(stalled(root, env, plant, node, seconds, params=params))
        except Exception as exc:
            cases.append({'plant': plant, 'node': node, 'stop_ms': seconds * 1e3,
                          'error': str(exc)[-300:]})
    return {'cases': cases, 'stop_ms': seconds * 1e3,
            'target': 'no touchdown, no watchdog trip, levitated'}


def ridden_through(case: dict) -> bool:
    """The target for one case: levitated, no touchdown, the watchdog never tripped."""
    return ('error' not in case and bool(case.get('levitated'))
            and not case.get('touchdowns') and case.get('watchdog') in (None, 'ok')
            and case.get('safe_state_at_s') is None)


def rows(r: dict) -> list[tuple[str, str, str, str]]:
    """The table's rows: one per plant side, its cases in one cell."""
    out = []
    for plant in dict.fromkeys(c['plant'] for c in r['cases']):
        cases = [c for c in r['cases'] if c['plant'] == plant]
        cells = []
        for c in cases:
            if 'error' in c:
                cells.append(f'{c["node"]}: error {c["error"].strip()[-60:]}')
                continue
            cells.append(f'{c["node"]}: {"levitated" if c["levitated"] else "NOT levitated"},'
                         f' touchdowns {c["touchdowns"]}, on horizon {c["on_horizon"]} '
                         f'(longest {c["horizon_longest_run"]})'
                         + (f', safe state (tripped) at {c["safe_state_at_s"]:g} s'
                            if c.get('safe_state_at_s') is not None else '')
                         + (f', simulator overruns {c["simulator_overruns"]}'
                            if c.get('simulator_overruns') else ''))
        missed = [c['node'] for c in cases if not ridden_through(c)]
        name = 'SIGSTOP ' + f'{r["stop_ms"]:g} ms, ' + (
            'simulator' if plant == 'sim' else 'hardware driver + emulator')
        out.append((name, '; '.join(cells), 'no touchdown, no trip',
                    'met' if not missed else f'MISSED: {", ".join(missed)}'))
    return out
