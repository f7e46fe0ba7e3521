"""`make bench` (python -m maglev_tools.bench): the benchmarks of docs/benchmarks.md.

Prints a table, writes the figures to ``runs/bench/results.json``. Timing is noisy on a
shared 2-core machine: every figure is a median over repeats, and ratios are measured side
by side in the same run. Nothing here is asserted in `make test`.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from maglev_tools.analysis.completeness import EXIT_INCOMPLETE
from maglev_tools.bench.bags import analysis_scaling, decoding
from maglev_tools.bench.machine import bench_command, machine
from maglev_tools.bench.stalls import param_args, stalls
from maglev_tools.bench.sweep import sweep_scaling
from maglev_tools.bench.timing import median_time, python_loop_ns
from maglev_tools.bench.track import track_step
from maglev_tools.bench.view import viewed

if TYPE_CHECKING:
    from maglev_tools.analysis.pipeline import Analysis


def model_step(repeats: int = 5) -> dict:
    from maglev_controller.design import design, load_poles
    from maglev_controller.gains import gains_of
    from maglev_controller.law import ZeroPowerLaw
    from maglev_controller.observer import StateObserver
    from maglev_plant.rig import load_rig
    from maglev_tools.bench.timing import plant_step_us
    rig = load_rig()
    n = 2000
    step_us = plant_step_us(repeats, n)
    g = gains_of(design(rig, load_poles()))
    obs, law = StateObserver(g), ZeroPowerLaw(g)
    meas = np.array([0.01, -0.01, 1e-5, -1e-5])
    ctl = median_time(lambda: [law.update(obs.update(meas)[0]) for _ in range(n)], repeats) / n
    return {'model_step_us': step_us, 'substeps': rig.simulation.substeps,
            'observer_controller_us': ctl * 1e6}


def offline(repeats: int = 3, seconds: float = 10.0) -> dict:
    from maglev_controller.design import design, load_poles
    from maglev_controller.gains import gains_of
    from maglev_plant.rig import load_rig
    from maglev_plant.scenario import load_scenario
    from maglev_tools.analysis.offline import simulate
    rig = load_rig()
    g = gains_of(design(rig, load_poles()))
    sc = load_scenario('step100', rig)
    simulate(rig, g, sc, duration=0.01)          # numba compiles (or loads its cache) once
    wall = median_time(lambda: simulate(rig, g, sc, duration=seconds), repeats)
    python = median_time(lambda: simulate(rig, g, sc, duration=seconds, compiled=False),
                          repeats)
    return {'offline_sim_s_per_wall_s': seconds / wall,
            'python_loop_sim_s_per_wall_s': seconds / python, 'target': 50, 'aim': 500}


def _run(args: list[str], out: Path, env: dict) -> tuple[float, Analysis]:
    import shutil
    shutil.rmtree(out, ignore_errors=True)       # a rerun replaces the previous run folder
    t = time.perf_counter()
    res = subprocess.run([sys.executable, '-m', 'maglev_tools.cli', 'run', *args, '--out',
                          str(out), '--quiet'], env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if res.returncode not in (0, EXIT_INCOMPLETE):    # an incomplete record is reported below
        raise RuntimeError(f'maglev run failed: {res.stderr[-2000:]}')
    from maglev_tools.analysis.pipeline import analyze_bag
    return wall, analyze_bag(out / 'bag', decode='fast')


class RunFailed(RuntimeError):
    """A benchmark run that failed, with the steal figures of its time."""

    def __init__(self, message: str, steal: dict) -> None:
        super().__init__(message)
        self.steal = steal


class StealMonitor:
    """CPU time the hypervisor took from this VM during a run ("steal" in /proc/stat,
    sampled every 20 ms in a thread): the total [ms] and the largest amount in any 200 ms
    window. Tells a stall of the machine from a stall of the graph."""

    def __enter__(self) -> StealMonitor:
        import threading
        self.samples: list[tuple[float, int]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)
        self._thread.start()
        return self

    @staticmethod
    def _steal() -> int:
        try:
            with open('/proc/stat') as f:
                return int(f.readline().split()[8])      # jiffies, all CPUs
        except (OSError, IndexError, ValueError):
            return 0

    def _sample(self) -> None:
        while not self._stop.wait(0.02):
            self.samples.append((time.monotonic(), self._steal()))

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()

    def figures(self) -> dict:
        if len(self.samples) < 2:
            return {'steal_total_ms': None, 'steal_max_200ms_window_ms': None}
        t = np.array([x[0] for x in self.samples])
        j = np.array([x[1] for x in self.samples], dtype=float)
        jiffy_ms = 1000.0 / os.sysconf('SC_CLK_TCK')
        lo = np.searchsorted(t, t - 0.2)
        return {'steal_total_ms': float((j[-1] - j[0]) * jiffy_ms),
                'steal_max_200ms_window_ms': float(np.max(j - j[lo]) * jiffy_ms)}


def _plant_wall(analysis: Analysis) -> float:
    """Wall time [s] the plant took for its ticks: from sample 0 to the last tick (the
    plant's own figure in its final diagnostics; excludes process start-up and the exit,
    where the plant waits up to 2 s for the acknowledgements of its last samples)."""
    return float(analysis.metrics['timing'].get('plant_stepping_wall_s', float('nan')))


# issue 14's targets, judged against the probe in the same run (bench_table)
QUIET = {'on_time_fraction': 0.995, 'plant_latency_p99_ms': 1.0, 'touchdowns': 0,
         'recorder_lost': 0, 'max_age_over_probe_ms': 2.0}
LOADED = {'on_time_fraction': 0.99, 'touchdowns': 0, 'recorder_lost': 0,
          'max_age_over_probe_ms': 2.0}

# the composition levers, measured side by side with the separate processes
COMPOSED = {'control': 'observer,controller', 'loop': 'plant,observer,controller,injector'}


def lockstep(root: Path, env: dict, seconds: float, repeats: int,
             extra: tuple[str, ...] = ()) -> dict:
    """Separate processes (the row's definition) and, in the same repeats, the composition
    levers: observer + controller in one process, and the whole loop (plant, observer,
    controller, injector) in one process with the recorder outside (``extra``: more
    `maglev run` arguments for every run)."""
    speeds: dict[str, list[float]] = {'separate': [], **{k: [] for k in COMPOSED}}
    for i in range(repeats):
        for tag in speeds:
            compose = ['--compose', COMPOSED[tag]] if tag in COMPOSED else []
            out = root / f'lockstep-{tag}{i}'
            _, res = _run(['--duration', str(seconds), *compose, *extra], out, env)
            speeds[tag].append(seconds / _plant_wall(res))
    return {'lockstep_sim_s_per_wall_s': statistics.median(speeds['separate']),
            'runs': speeds['separate'],
            **{f'composed_{k}_sim_s_per_wall_s': statistics.median(speeds[k]) for k in COMPOSED},
            **{f'composed_{k}_runs': speeds[k] for k in COMPOSED},
            'composed': COMPOSED, 'duration_s': seconds, 'target': 1.5, 'aim': 3.0}


def realtime(root: Path, env: dict, seconds: float, rate: float, tag: str,
             extra: tuple[str, ...] = (), loaded: bool = False) -> dict:
    """One realtime run with the latency probe beside it (and, ``loaded``, the background
    load): our figures and the machine's in the same seconds."""
    import contextlib

    from maglev_tools.bench.probe import BackgroundLoad, LatencyProbe
    out = root / tag
    with contextlib.ExitStack() as stack:
        steal = stack.enter_context(StealMonitor())
        probe = stack.enter_context(LatencyProbe(int(round(1e6 / rate))))
        if loaded:
            stack.enter_context(BackgroundLoad(seconds + 60))
        try:
            _, res = _run(['--mode', 'realtime', '--duration', str(seconds), '--rate',
                           str(rate), *extra], out, env)
        except RuntimeError as exc:        # e.g. a watchdog trip: keep what the VM did
            stack.close()
            raise RunFailed(str(exc), {**steal.figures(), **probe.figures()}) from None
    touchdowns = res.metrics.get('touchdown_events')
    tm = res.metrics['timing']
    lat = tm.get('sensor_to_command_latency_s', {})
    at_plant = tm.get('sensor_to_command_latency_at_plant_s', {})
    return {'rate_hz': rate, 'duration_s': seconds,
            'on_time_fraction': tm.get('on_time_fraction'), 'commands': tm.get('commands'),
            'latency_p50_ms': lat.get('p50', float('nan')) * 1e3,
            'latency_p99_ms': lat.get('p99', float('nan')) * 1e3,
            'latency_max_ms': lat.get('max', float('nan')) * 1e3,
            **{f'plant_latency_{q}_ms': at_plant.get(q, float('nan')) * 1e3
               for q in ('p50', 'p99', 'max')},
            # what the recorder never got, from its publishers' sequence numbers (states
            # and commands skipped on purpose, skipped_stale, were never published)
            'recorder_lost': sum(p['count'] for p in res.metrics['record']['problems']
                                 if p['kind'] in ('lost', 'before_first')),
            'record_complete': res.metrics['record']['complete'],
            'skipped_stale': tm.get('skipped_stale'),
            'levitated': res.metrics['verdict']['levitated'], 'watchdog': tm.get('watchdog'),
            'touchdowns': touchdowns, 'loaded': loaded,
            'on_horizon': (tm.get('commands') or {}).get('on_horizon'),
            'horizon_longest_run': tm.get('horizon_longest_run'),
            'simulator_overruns': tm.get('simulator_overruns', 0),
            'board_overruns': tm.get('board_overruns', 0),
            **_cpu_figures(res.metrics.get('cpu')), **steal.figures(), **probe.figures()}


def _cpu_figures(cpu: dict | None) -> dict:
    """The graph's CPU from its nodes' own reports (analysis.cpu): the realtime processes'
    share against the kernel's realtime budget."""
    if not cpu:
        return {'cpu_realtime_percent': None}
    return {'cpu_realtime_percent': cpu['realtime_percent'],
            'cpu_budget_percent': cpu.get('realtime_budget_percent'),
            'cpu_at_limit': cpu.get('at_limit'),
            'cpu_by_node': {k: v['median_percent'] for k, v in cpu['nodes'].items()}}


def realtime_repeated(root: Path, env: dict, seconds: float, rate: float, tag: str,
                      extra: tuple[str, ...] = (), repeats: int = 3, loaded: bool = False,
                      targets: dict | None = None) -> dict:
    """:func:`realtime` ``repeats`` times: the medians, each run's figures, and the run
    with the median on-time share in full. A run that fails (a watchdog trip) counts as
    0 % on time and not levitated."""
    runs = []
    for i in range(repeats):
        try:
            runs.append(realtime(root, env, seconds, rate, f'{tag}-{i}', extra, loaded))
        except Exception as exc:   # a failed run is a finding, not a crash of the bench
            runs.append({'error': str(exc)[-300:], 'on_time_fraction': 0.0,
                         'levitated': False, **getattr(exc, 'steal', {})})
    order = sorted(range(repeats), key=lambda i: runs[i].get('on_time_fraction') or 0.0)
    med = runs[order[repeats // 2]]
    ok = [r for r in runs if 'error' not in r]

    def median(key):
        vals = [r[key] for r in ok if r.get(key) is not None]
        return statistics.median(vals) if vals else None
    return {**med, 'repeats': repeats,
            'on_time_fraction': statistics.median(r.get('on_time_fraction') or 0.0
                                                  for r in runs),
            **{f'median_{k}': median(k) for k in ('latency_p99_ms', 'plant_latency_p99_ms')},
            'runs': [{k: r.get(k) for k in ('on_time_fraction', 'latency_p99_ms',
                                            'plant_latency_p99_ms', 'latency_max_ms',
                                            'plant_latency_max_ms', 'recorder_lost',
                                            'skipped_stale',
                                            'levitated', 'touchdowns', 'error',
                                            'on_horizon', 'horizon_longest_run',
                                            'simulator_overruns', 'board_overruns',
                                            'steal_total_ms',
                                            'steal_max_200ms_window_ms', 'probe_max_ms',
                                            'probe_within_period_fraction', 'probe_skipped',
                                            'cpu_realtime_percent', 'cpu_budget_percent',
                                            'cpu_at_limit')}
                     for r in runs],
            'targets': targets or {'on_time_fraction': 0.99, 'latency_p99_ms': 1.0,
                                   'recorder_lost': 0}}


def rate_limit(root: Path, env: dict, seconds: float, extra: tuple[str, ...] = (),
               tag: str = 'rate') -> dict:
    """Realtime at several rates; the highest with >= 99 % of commands on time."""
    rows = []
    for r in (250.0, 500.0, 1000.0, 2000.0):
        try:
            rows.append(realtime(root, env, seconds, r, f'{tag}{int(r)}', extra))
        except Exception as exc:
            rows.append({'rate_hz': r, 'error': str(exc)[-300:]})
    ok = [x['rate_hz'] for x in rows if (x.get('on_time_fraction') or 0) >= 0.99
          and x.get('levitated')]
    return {'rates': rows, 'highest_rate_99_on_time_hz': max(ok) if ok else None,
            'compose': ','.join(extra[1:])}


def identify(root: Path, env: dict, seconds: float, repeats: int) -> dict:
    """Issue 18: `maglev identify` on the bag of a ``seconds`` lockstep identification run
    (the shipped scenario, the probe on both axes), the command's wall time, from a cold
    start of the process as a user runs it."""
    out = root / 'identify-run'
    _run(['--scenario', 'identify', '--duration', str(seconds), '--param',
          'controller.probe_axes=ab'], out, env)
    walls = []
    for _ in range(repeats):
        t = time.perf_counter()
        res = subprocess.run([sys.executable, '-m', 'maglev_tools.cli', 'identify', str(out)],
                             env=env, capture_output=True, text=True)
        walls.append(time.perf_counter() - t)
        if res.returncode:
            raise RuntimeError(f'maglev identify failed: {res.stderr[-1000:]}')
    return {'identify_wall_s': statistics.median(walls), 'runs': walls,
            'bag_duration_s': seconds, 'target_s': 10.0}


def startup(root: Path, env: dict, seconds: float, repeats: int) -> dict:
    """Issue 16 item 8: a lockstep `maglev run` of ``seconds``, from the command to its
    first sample (the plant's send time of measurement 0) and from its last sample to the
    command's exit (the stop, the recorder's drain, the analysis and the plot)."""
    first, last, walls = [], [], []
    speed = python_loop_ns()
    for i in range(repeats):
        t0 = time.time_ns()
        out = root / f'startup{i}'
        wall, _ = _run(['--duration', str(seconds)], out, env)
        from maglev_tools.bag.read import read_bag
        m = read_bag(out / 'bag', decode='fast').columns['measurement']
        sent = m.send_ns if m.send_ns is not None else m.receive_ns
        first.append((int(sent[0]) - t0) / 1e9)
        last.append((t0 + wall * 1e9 - int(sent[-1])) / 1e9)
        walls.append(wall)
    return {'command_to_first_sample_s': statistics.median(first),
            'last_sample_to_exit_s': statistics.median(last),
            'wall_s': statistics.median(walls), 'runs_first': first, 'runs_last': last,
            'duration_s': seconds, 'target_first_s': 3.0,
            'python_loop_ns': speed, 'python_loop_ns_after': python_loop_ns()}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog='maglev-bench', description=__doc__.splitlines()[0])
    p.add_argument('--quick', action='store_true', help='short runs (a smoke test)')
    p.add_argument('--out', default='runs/bench')
    p.add_argument('--only', default='', help='comma-separated benchmarks to run, e.g. '
                   'lockstep,realtime (default: all)')
    p.add_argument('--repeats', type=int, default=3, help='runs per lockstep and realtime '
                   'row (the loaded row half as many); issue 14 asks 10 quiet, 5 loaded')
    p.add_argument('--hour', action='store_true',
                   help='also analyse a 60 min bag (writes ~3.6 GB once, ~5 min)')
    p.add_argument('--param', action='append', default=[], metavar='NODE.NAME=VALUE',
                   help='a parameter override for the graphs of the lockstep, realtime '
                   '(quiet, loaded, hardware, composed) and stalls rows, as `maglev run '
                   '--param`; repeatable')
    a = p.parse_args(argv)
    root = Path(a.out).resolve()
    root.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=os.environ.get('ROS_DOMAIN_ID', '42'))
    q = a.quick
    pa = param_args(a.param)      # the lockstep, realtime and stall rows' graphs
    results = {'machine': machine(), 'command': bench_command(sys.argv[1:] if argv is None
                                                             else argv),
               'params': list(a.param)}
    only = set(a.only.split(',')) if a.only else None
    steps = [
        ('model', lambda: model_step()),
        ('offline', lambda: offline(seconds=2.0 if q else 10.0)),
        ('track', lambda: track_step(q)),
        ('lockstep', lambda: lockstep(root, env, 5.0 if q else 60.0, 1 if q else a.repeats,
                                      pa)),
        ('startup', lambda: startup(root, env, 5.0 if q else 30.0, 1 if q else a.repeats)),
        ('identify', lambda: identify(root, env, 10.0 if q else 60.0, 1 if q else 3)),
        ('realtime', lambda: realtime_repeated(root, env, 5.0 if q else 60.0, 1000.0, 'rt1000',
                                               pa, repeats=1 if q else a.repeats,
                                               targets=QUIET)),
        ('realtime_loaded', lambda: realtime_repeated(
            root, env, 5.0 if q else 60.0, 1000.0, 'rt1000-loaded', pa, loaded=True,
            repeats=1 if q else max(1, a.repeats // 2), targets=LOADED)),
        ('realtime_hardware', lambda: realtime_repeated(
            root, env, 5.0 if q else 60.0, 1000.0, 'rt1000-hw',
            ('--plant', 'hardware', '--emulator', *pa), repeats=1 if q else a.repeats,
            targets=QUIET)),
        ('stalls', lambda: stalls(root, env, params=tuple(a.param))),
        *[(f'realtime_composed_{k}', lambda k=k: realtime_repeated(
            root, env, 5.0 if q else 60.0, 1000.0, f'rt1000-{k}',
            ('--compose', COMPOSED[k], *pa), repeats=1 if q else 3)) for k in COMPOSED],
        ('viewer', lambda: viewed(realtime, root, env, 5.0 if q else 30.0,
                                  1 if q else a.repeats)),
        ('rate_limit', lambda: rate_limit(root, env, 5.0 if q else 15.0)),
        ('rate_limit_composed_loop', lambda: rate_limit(
            root, env, 5.0 if q else 15.0, ('--compose', COMPOSED['loop']), 'rate-loop')),
        ('sweep', lambda: sweep_scaling(root, env, 20 if q else 200, 2.0 if q else 5.0)),
        ('decoding', lambda: decoding(root, 1.0 if q else 10.0, 3)),
        ('analysis', lambda: analysis_scaling(root, env, a.hour)),
    ]
    for name, fn in steps:
        if only and name not in only:
            continue
        t = time.perf_counter()
        print(f'[bench] {name} ...', flush=True)
        try:
            results[name] = fn()
        except Exception as exc:   # report and go on: one failing benchmark is a finding
            results[name] = {'error': str(exc)}
        print(f'[bench] {name}: {json.dumps(results[name])[:400]} '
              f'({time.perf_counter() - t:.0f} s)', flush=True)
    name = 'results.json' if not only else f'results-{"-".join(sorted(only))}.json'
    (root / name).write_text(json.dumps(results, indent=2))
    from maglev_tools.bench.table import format_table, rows
    table = format_table(rows(results))
    (root / name).with_suffix('.md').write_text(table + '\n')
    print(f'\n{table}\n\nresults: {root / name} (table: {(root / name).with_suffix(".md")})')
    return 0


if __name__ == '__main__':
    sys.exit(main())


