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
