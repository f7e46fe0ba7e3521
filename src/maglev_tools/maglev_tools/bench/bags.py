"""The bag rows of `make bench` (no ROS): decoding speed and the analysis's time and
memory on long bags written from the offline simulation."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from maglev_tools.bench.timing import median_time


def decoding(root: Path, minutes: float, repeats: int) -> dict:
    from maglev_tools.bag.read import read_bag
    bag = root / f'synthetic-{minutes:g}min'
    if not (bag / 'metadata.yaml').exists():
        synthetic_bag(bag, minutes)
    fast = median_time(lambda: read_bag(bag, 'fast'), repeats)
    generic = median_time(lambda: read_bag(bag, 'generic'), repeats)
    return {'bag_minutes': minutes, 'fast_s': fast, 'generic_s': generic,
            'speedup': generic / fast, 'target_speedup': 5.0}


def analysis_scaling(root: Path, env: dict, hour: bool = False) -> dict:
    """`maglev analyze`'s streaming path on 1 and 10 min (and with ``hour`` 60 min) bags:
    wall time and the analysing process's own peak memory."""
    out = {}
    for minutes in (1.0, 10.0) + ((60.0,) if hour else ()):
        bag = root / f'synthetic-{minutes:g}min'
        if not (bag / 'metadata.yaml').exists():
            synthetic_bag(bag, minutes)
        # VmHWM of the child itself: ru_maxrss would inherit the parent's high-water mark
        code = ('import time; t = time.perf_counter(); '
                'from maglev_tools.analysis.pipeline import analyze_bag; '
                f'analyze_bag({str(bag)!r}, decode="fast"); '
                'hwm = [l for l in open("/proc/self/status") if l.startswith("VmHWM")][0]; '
                'print(time.perf_counter() - t, hwm.split()[1])')
        res = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                             text=True, check=True)
        wall, rss_kb = res.stdout.split()
        out[f'{minutes:g}min'] = {'wall_s': float(wall), 'peak_rss_mb': int(rss_kb) / 1024}
    out['time_ratio_10_to_1'] = out['10min']['wall_s'] / out['1min']['wall_s']
    out['memory_ratio_10_to_1'] = out['10min']['peak_rss_mb'] / out['1min']['peak_rss_mb']
    return out


def synthetic_bag(path: Path, minutes: float) -> int:
    """A rig bag of ``minutes`` at 1 kHz: 10 s of offline simulation tiled in time, written
    with the recorder's own writer (raw CDR from rclpy serialisation)."""
    from maglev_controller.design import design, load_poles
    from maglev_controller.gains import gains_of
    from maglev_plant.rig import load_rig
    from maglev_plant.scenario import load_scenario
    from maglev_tools.analysis.offline import simulate
    from maglev_tools.bag.synthetic import offline_bag
    rig = load_rig()
    sc = load_scenario('step100', rig)
    res = simulate(rig, gains_of(design(rig, load_poles())), sc, duration=10.0)
    return offline_bag(path, rig, res, int(minutes * 60_000),
                       {'scenario_name': 'synthetic', 'mode': 'bench'})
