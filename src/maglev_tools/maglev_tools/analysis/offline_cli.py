"""`maglev sim`: the closed loop in one process (no ROS), summarised."""
from __future__ import annotations

import argparse
import json

import numpy as np

from maglev_controller.design import design, load_poles
from maglev_controller.gains import gains_of, load_gains
from maglev_controller.probe import Probe, ProbeError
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
    if not np.isfinite(m).all():
        for k in range(1, len(m)):
            if not np.isfinite(m[k]).all():
                m[k] = m[k - 1]
    m = dict(zip(c.MEASUREMENT_CHANNELS, m.T))
    return Series(res.t, m['y_a'], m['y_b'], m['i_1'] - m['i_2'], m['i_3'] - m['i_4'], res.u,
                  res.load, touch_y=None if rig is None else
                  np.column_stack(PlantModel(rig).sensor_positions(res.truth.T)))


PROBE_PERIOD_S = 2.0     # s per multisine period: 0.5 Hz apart
PROBE_SKIP = 2           # periods left out: the start and a load step's settling


def probe_of(spec: str, rate_period: float, seed: int = 0, limit: float | None = None
             ) -> Probe:
    """``AXES:VOLTS`` (e.g. ``a:5``, ``ab:5``): multisines of ~40 log-spaced frequencies per
    axis from 0.5 Hz to 0.9 times the Nyquist frequency, peak VOLTS, on those axes."""
    axes, _, volts = spec.partition(':')
    try:
        amplitude = float(volts)
    except ValueError:
        raise ProbeError(f'--probe {spec!r}: write AXES:VOLTS, e.g. a:5') from None
    return Probe.make(axes, amplitude, rate_period, PROBE_PERIOD_S, seed=seed, limit=limit)


def run_offline(args: argparse.Namespace) -> int:
    rig = load_rig(args.rig)
    d = None if args.gains else design(rig, load_poles(args.poles))
    gains = load_gains(args.gains, rig) if args.gains else gains_of(d)
    sc = load_scenario(args.scenario, rig)
    probe = probe_of(args.probe, gains.period, args.seed, gains.dv_limit) if args.probe else None
    duration = args.duration
    if probe is not None and duration is None:
        duration = (PROBE_SKIP + args.probe_periods) * PROBE_PERIOD_S
    res = simulate(rig, gains, sc, seed=args.seed, duration=duration, progress=True,
                   sensor_faults=tuple(getattr(args, 'sensor_fault', ())), probe=probe)
    if probe is not None:
        print(_response(res, d, gains.period, args.response_plot))
    m = summarize(series_of(res, rig), rig)
    hit = np.flatnonzero(res.fault)
    m['faults'] = {'sensor_fault_at_s': float(res.t[hit[0]]) if hit.size else None,
                   'coasted_samples': int((~res.valid).any(axis=1).sum()), 'events': []}
    print(json.dumps(m, indent=2) if args.json else
          f'offline simulation of {sc.name!r} on rig {rig.name!r}\n' + format_summary(m))
    return 0 if m['verdict']['levitated'] else 1


def _response(res: SimResult, d, period: float, plot: str | None) -> str:
    """The probe run's loop response, beside the design's where it was designed here."""
    from maglev_controller.verify import loop_margins, loop_response
    from maglev_tools.analysis.response import format_response, measure_record
    measured = measure_record(res.u, res.probe, period, skip=PROBE_SKIP)
    texts, plotted = [], {}
    for axis, r in measured.items():
        ch = 'ab'.index(axis)
        predicted = loop_response(d, ch, r.freq_hz) if d is not None else None
        texts.append(format_response(r, axis, predicted,
                                     loop_margins(d, ch) if d is not None else None))
        plotted[axis] = (r, predicted)
    if plot:
        from maglev_tools.analysis.plots import bode
        texts.append(f'response plot: {bode(plotted, plot)}')
    return '\n'.join(texts)
