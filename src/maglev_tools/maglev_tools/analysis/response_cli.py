"""`maglev response BAG`: the loop's frequency response measured in a probing run, beside
the design's (no ROS).

The run's controller added a probe to its commands (``probe_axes``) and published what it
added on the probe topic (contract.PROBE); the plant got the command. Per sample (from the
stamps) the controller's own command is the command minus the probe, and
:func:`maglev_tools.analysis.response.measure_record` reads the loop from both. The design
it is compared with is made again from the bag's rig and the poles in its gains (the
gains' K must be that design's, else the comparison is left out and said so).
"""
from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING, Any

import numpy as np

# the bag reader (rosbags) only when the command runs: every `maglev` command builds this
# parser, `maglev run` too, which is sooner ready for it
if TYPE_CHECKING:
    from maglev_tools.analysis.probe_record import ProbeRecord
    from maglev_tools.analysis.response import LoopResponse
    from maglev_tools.bag.read import BagData

SKIP = 1            # probe periods left out at its start (the transient)


def design_of(bag: BagData, warnings: list[str]):
    """The design the run's gains came from (its rig and poles), or None (said why)."""
    import yaml

    from maglev_controller.design import design, pole_set_from_dict
    from maglev_tools.analysis.pipeline import rig_of
    try:
        gains = yaml.safe_load(bag.context.get('gains', '')) or {}
        d = design(rig_of(bag), pole_set_from_dict(gains['poles_rad_s'], 'the bag\'s gains'),
                   float(gains['rate_hz']))
    except (ValueError, KeyError, TypeError) as exc:
        warnings.append(f'no design to compare with: {exc}')
        return None
    if not np.allclose(d.K, np.asarray(gains.get('K'), dtype=float), rtol=1e-6, atol=1e-9):
        warnings.append('the run\'s gains are not the design of its rig and poles (edited by '
                        'hand?): no design to compare with')
        return None
    return d


def responses(bag: BagData, skip: int = SKIP
              ) -> tuple[dict[str, LoopResponse], Any, ProbeRecord]:
    """Every probed axis's measured loop, the design (or None) and the record."""
    from maglev_tools.analysis.probe_record import probe_record
    from maglev_tools.analysis.response import measure_record
    rec = probe_record(bag)
    measured = measure_record(rec.own, rec.probe, rec.sample_s, skip, rec.applied)
    return measured, design_of(bag, rec.warnings), rec


def predicted(d, axis: str, r: LoopResponse) -> np.ndarray | None:
    from maglev_controller.verify import loop_response
    return None if d is None else loop_response(d, 'ab'.index(axis), r.freq_hz)


def as_dict(measured: dict[str, LoopResponse], d, rec: ProbeRecord) -> dict[str, Any]:
    """The JSON form: per axis the measured and designed margins and the bins."""
    from maglev_controller.verify import loop_margins
    from maglev_tools.analysis.response import margins
    out: dict[str, Any] = {'sample_s': rec.sample_s, 'applied_from': rec.source,
                           'warnings': rec.warnings, 'axes': {}}
    for axis, r in measured.items():
        p = predicted(d, axis, r)
        out['axes'][axis] = {
            'periods': r.periods, 'left_out_periods': r.left_out,
            'measured': margins(r.freq_hz, r.loop),
            'designed': None if d is None else loop_margins(d, 'ab'.index(axis)),
            'freq_hz': r.freq_hz.tolist(), 'loop_db': (20 * np.log10(np.abs(r.loop))).tolist(),
            'loop_deg': np.degrees(np.angle(r.loop)).tolist(),
            'coherence': r.coherence.tolist(),
            'design_loop_db': None if p is None else (20 * np.log10(np.abs(p))).tolist(),
            'design_loop_deg': None if p is None else np.degrees(np.angle(p)).tolist()}
    return out


def run_response(args: argparse.Namespace) -> int:
    from maglev_controller.verify import loop_margins
    from maglev_tools.analysis.response import format_response
    from maglev_tools.bag.read import bag_folder, read_bag
    bag = read_bag(bag_folder(args.bag), decode='fast')
    measured, d, rec = responses(bag, args.skip)
    if args.json:
        print(json.dumps(as_dict(measured, d, rec), indent=2))
    else:
        for axis, r in measured.items():
            print(format_response(r, axis, predicted(d, axis, r),
                                  None if d is None else loop_margins(d, 'ab'.index(axis))))
        for w in bag.warnings + rec.warnings:
            print(f'warning: {w}')
    if args.plot:
        from maglev_tools.analysis.plots import bode
        path = bode({a: (r, predicted(d, a, r)) for a, r in measured.items()}, args.plot,
                    '--plot')
        print(f'response plot: {path}')
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser('response', help='the loop\'s measured frequency response from a '
                       'probing run\'s bag, beside the design (no ROS needed)')
    p.add_argument('bag')
    p.add_argument('--plot', metavar='PNG', help='Bode plots of L, S and T with coherence')
    p.add_argument('--skip', type=int, default=SKIP, help='probe periods left out at its '
                   f'start (default {SKIP})')
    p.add_argument('--json', action='store_true', help='machine-readable output')
    p.set_defaults(func=run_response)
