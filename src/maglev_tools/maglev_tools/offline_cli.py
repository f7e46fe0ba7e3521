"""`maglev sim`: the closed loop in one process (no ROS), summarised."""
from __future__ import annotations

import argparse
import json

from maglev_controller.design import design, load_poles
from maglev_controller.gains import gains_of, load_gains
from maglev_plant.rig import load_rig

from .metrics import Series, format_summary, summarize
from .offline import SimResult, simulate
from .scenario import load_scenario


def series_of(res: SimResult) -> Series:
    """Metrics input from an offline result (measured signals, like a bag)."""
    m = res.meas
    return Series(res.t, m[:, 0], m[:, 1], m[:, 2] - m[:, 3], m[:, 4] - m[:, 5], res.u, res.load)


def run_offline(args: argparse.Namespace) -> int:
    rig = load_rig(args.rig)
    gains = (load_gains(args.gains, rig) if args.gains
             else gains_of(design(rig, load_poles(args.poles))))
    sc = load_scenario(args.scenario, rig)
    res = simulate(rig, gains, sc, seed=args.seed, duration=args.duration, progress=True)
    m = summarize(series_of(res), rig)
    print(json.dumps(m, indent=2) if args.json else
          f'offline simulation of {sc.name!r} on rig {rig.name!r}\n' + format_summary(m))
    return 0 if m['verdict']['levitated'] else 1
