"""`maglev sim`: the closed loop in one process (no ROS), summarised."""
from __future__ import annotations

import argparse
import json

import numpy as np

from maglev_controller.design import design, load_poles
from maglev_controller.gains import gains_of, load_gains
from maglev_msgs_py import contract as c
from maglev_plant.model import PlantModel
from maglev_plant.rig import load_rig
from maglev_plant.scenario import load_scenario
from maglev_tools.analysis.metrics import Series, format_summary, summarize
from maglev_tools.analysis.offline import SimResult, simulate


def series_of(res: SimResult, rig=None) -> Series:
    """Metrics input from an offline result (measured signals, like a bag); a missing
    sample (sensor fault) holds the previous one."""
    m = res.meas.copy()
    for k in range(1, len(m)):
        if not np.isfinite(m[k]).all():
            m[k] = m[k - 1]
    m = dict(zip(c.MEASUREMENT_CHANNELS, m.T))
    return Series(res.t, m['y_a'], m['y_b'], m['i_1'] - m['i_2'], m['i_3'] - m['i_4'], res.u,
                  res.load, touch_y=None if rig is None else
                  np.column_stack(PlantModel(rig).sensor_positions(res.truth.T)))


def run_offline(args: argparse.Namespace) -> int:
    rig = load_rig(args.rig)
    gains = (load_gains(args.gains, rig) if args.gains
             else gains_of(design(rig, load_poles(args.poles))))
    sc = load_scenario(args.scenario, rig)
    res = simulate(rig, gains, sc, seed=args.seed, duration=args.duration, progress=True,
                   sensor_faults=tuple(getattr(args, 'sensor_fault', ())))
    m = summarize(series_of(res, rig), rig)
    hit = np.flatnonzero(res.fault)
    m['faults'] = {'sensor_fault_at_s': float(res.t[hit[0]]) if hit.size else None,
                   'coasted_samples': int((~res.valid).any(axis=1).sum()), 'events': []}
    print(json.dumps(m, indent=2) if args.json else
          f'offline simulation of {sc.name!r} on rig {rig.name!r}\n' + format_summary(m))
    return 0 if m['verdict']['levitated'] else 1
