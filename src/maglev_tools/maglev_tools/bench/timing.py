"""Timing helpers of the benchmarks (no ROS)."""
from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def median_time(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time [s] of ``repeats`` calls of ``fn``."""
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return statistics.median(out)


def python_loop_ns(iterations: int = 200_000, blocks: int = 5) -> float:
    """The machine's speed for plain Python [ns per iteration of ``s += i``], the best of
    ``blocks``: the start-up (imports, node set-up) scales with it, so a start-up figure
    can be compared across hosts (and hours of one noisy host)."""
    best = float('inf')
    for _ in range(blocks):
        t = time.perf_counter_ns()
        s = 0
        for i in range(iterations):
            s += i
        best = min(best, (time.perf_counter_ns() - t) / iterations)
    return best


def plant_step_us(blocks: int = 5, steps: int = 2000, stat: Callable = statistics.median
                  ) -> float:
    """One compiled step of the default rig's plant [us]: ``stat`` (median, or min for the
    machine's speed when it runs us) over ``blocks`` blocks of ``steps`` steps. The figure
    the bench's ``model`` row reports and the realtime tests' host gate (tests/conftest.py)
    uses."""
    from maglev_plant.model import PlantModel
    from maglev_plant.rig import load_rig
    rig = load_rig()
    pm = PlantModel(rig)
    x = pm.equilibrium()
    pm.step(x, rig.period, 1.0, -1.0, 50.0, 0.0)          # compile or load the cache first
    times = []
    for _ in range(blocks):
        t = time.perf_counter()
        for _ in range(steps):
            pm.step(x, rig.period, 1.0, -1.0, 50.0, 0.0)
        times.append((time.perf_counter() - t) / steps)
    return stat(times) * 1e6


def track_step_us(blocks: int = 5, steps: int = 1000, compiled: bool = True,
                  stat: Callable = statistics.median) -> float:
    """One plant step on a track [us] (``PlantModel.step_along``, the shipped
    ``accel_brake`` scenario on the lab track: 64 sines per rail, 20 Gauss nodes per magnet
    line), compiled (:mod:`maglev_plant.track_kernel`) or the Python reference."""
    from maglev_plant.model import PlantModel
    from maglev_plant.rig import load_rig
    from maglev_plant.scenario import load_scenario
    from maglev_plant.track import Drive
    rig = load_rig()
    sc = load_scenario('accel_brake', rig)
    pm = PlantModel(rig, compiled=compiled, track=sc.track)
    drive = Drive(sc.track, rig.platform.mass, sc.motion)
    x, along = pm.equilibrium(), drive.start()
    pm.step_along(x, along, drive, 0.0, rig.period, 1.0, -1.0, 50.0, 0.0)   # compile first
    times = []
    for b in range(blocks):
        t = time.perf_counter()
        for k in range(steps):
            x, along = pm.step_along(x, along, drive, (b * steps + k) * rig.period,
                                     rig.period, 1.0, -1.0, 50.0, 0.0)
        times.append((time.perf_counter() - t) / steps)
    return stat(times) * 1e6
