"""`maglev identify BAG... [--out rig.yaml] [--report DIR]`: the rig's physical parameters
from the bags of identification runs (no ROS; docs/identification.md)."""
from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from maglev_plant.files import write_rig_file
from maglev_plant.rig import Rig
from maglev_tools.identify.fit import Estimate, fit
from maglev_tools.identify.model import NOT_IDENTIFIED, PARAMETERS, rig_with
from maglev_tools.identify.record import SKIP, signals, spectra
from maglev_tools.identify.spectra import IdentifyError, Spectra

if TYPE_CHECKING:      # annotations only: the reader (rosbags) loads when a bag is read
    from maglev_tools.bag.read import BagData


def digest(bag: BagData) -> str:
    """sha256 of the bag's storage files (their names in order), hex."""
    h = hashlib.sha256()
    for f in sorted(Path(bag.path).glob('*.mcap')):
        h.update(f.name.encode())
        with open(f, 'rb') as fh:
            for block in iter(lambda: fh.read(1 << 20), b''):
                h.update(block)
    return h.hexdigest()


def identify(paths: list[str], skip: int = SKIP) -> tuple[Rig, Estimate, Spectra, list[dict]]:
    """(the bags' rig, the estimate, the spectra, one provenance entry per bag)."""
    from maglev_tools.analysis.pipeline import rig_of
    from maglev_tools.bag.read import bag_folder, read_bag
    parts, sources, rig = [], [], None
    for p in paths:
        bag = read_bag(bag_folder(p), decode='fast')
        r = rig_of(bag)
        if rig is not None and r.digest() != rig.digest():
            raise IdentifyError(f'{p}: recorded with rig {r.name!r} ({r.digest()[:12]}), the '
                                f'first bag with {rig.name!r} ({rig.digest()[:12]}); identify '
                                'runs of one rig file together')
        rig = r
        s = signals(bag, r)
        sp = spectra(s, skip)
        parts.append(sp)
        sources.append({'bag': str(Path(bag.path).resolve()), 'sha256': digest(bag),
                        'periods': sp.periods, 'left_out_periods': sp.left_out,
                        'bins': int(len(sp.freq_hz))})
    sp = Spectra.combine(parts)
    return rig, fit(rig, sp, rig.period), sp, sources


def derived(values: np.ndarray, rig: Rig) -> dict[str, float]:
    """L, k_i and k_b of the identified Γ and gap (bias current of the rig)."""
    v = dict(zip((p.name for p in PARAMETERS), values))
    i0 = rig.electromagnets.bias_current
    L = v['gamma'] / v['gap']
    return {'inductance_H': L, 'k_i_N_per_A': L * i0 / v['gap'],
            'k_b_N_per_m': L * i0 ** 2 / v['gap'] ** 2}


def report(rig: Rig, est: Estimate, sources: list[dict]) -> dict[str, Any]:
    return {'input_rig': {'name': rig.name, 'digest': rig.digest()},
            'parameters': est.as_dict(), 'derived': derived(est.values, rig),
            'derived_input': derived(est.start, rig),
            'fit': {'chi2_reduced': est.chi2_reduced, 'relative_error_rms': est.fit_error,
                    'bins': est.bins, 'periods': est.periods},
            'bags': sources, 'not_identified': NOT_IDENTIFIED}


def format_report(doc: dict[str, Any]) -> str:
    lines = [f'identified from {len(doc["bags"])} bag(s), {doc["fit"]["periods"]} periods, '
             f'{doc["fit"]["bins"]} frequencies; fit: reduced chi-square '
             f'{doc["fit"]["chi2_reduced"]:.2f}', '',
             f'  {"parameter":<12} {"input":>12} {"identified":>12} {"95 % CI":>11} '
             f'{"change":>8}  unit']
    for name, p in doc['parameters'].items():
        ci = f'±{p["ci95"]:.2g}'
        lines.append(f'  {name:<12} {p["input"]:>12.5g} {p["value"]:>12.5g} {ci:>11} '
                     f'{100 * p["change"]:>+7.1f}%  {p["unit"]}')
    lines.append('')
    for key, v in doc['derived'].items():
        lines.append(f'  {key:<14} {doc["derived_input"][key]:>12.5g} -> {v:.5g}')
    lines += ['', 'not identified (kept from the input rig):']
    lines += [f'  {k}: {why}' for k, why in doc['not_identified'].items()]
    return '\n'.join(lines)


def write_rig(rig: Rig, est: Estimate, doc: dict[str, Any], path: Path) -> Path:
    """The input rig with the identified values, its provenance as a comment header."""
    out = rig_with(rig, est.values, name=f'{rig.name}-identified')
    head = ['# Identified by `maglev identify` (docs/identification.md) from:']
    for b in doc['bags']:
        head.append(f'#   {b["bag"]} (sha256 {b["sha256"]}, {b["periods"]} periods)')
    head.append(f'# input rig {rig.name!r} ({rig.digest()}); fit: reduced chi-square '
                f'{est.chi2_reduced:.3g} over {est.bins} frequencies')
    for name, p in doc['parameters'].items():
        head.append(f'#   {name}: {p["value"]:.6g} +- {p["ci95"]:.2g} {p["unit"]} (95 %), '
                    f'measured; was {p["input"]:.6g}')
    head.append('# Everything else is the input rig\'s (not identifiable from these signals).')
    try:      # as every rig file written: one that stands alone (a PM map goes beside it)
        write_rig_file(out, path, '\n'.join(head) + '\n')
    except OSError as exc:
        raise IdentifyError(f'cannot write the rig file {path}: {exc.strerror or exc}; choose '
                            'another --out') from None
    return path


def _plot(rig: Rig, est: Estimate, sp: Spectra, path: Path) -> Path:
    """Measured outputs and the identified model's at every bin (|DFT| over one period:
    the period's length times half the amplitude of a sine there)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from maglev_tools.analysis.plots import save_figure
    from maglev_tools.identify.model import response
    G = response(rig_with(rig, est.values), sp.freq_hz, rig.period, rig.sensors.position_gain)
    model = np.einsum('mij,mj->mi', G, sp.inputs)
    fig, ax = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for k, (name, a) in enumerate(zip(('Δi_a [A]', 'Δi_b [A]', 'y_a [m]', 'y_b [m]'),
                                      ax.ravel())):
        order = np.argsort(sp.freq_hz)
        f = sp.freq_hz[order]
        a.loglog(f, np.abs(sp.outputs[order, k]), 'o', ms=3, label='measured (mean)')
        a.loglog(f, np.abs(model[order, k]), 'k.', ms=3, label='identified model')
        a.loglog(f, np.sqrt(sp.variance[order, k]), '-', color='0.7', lw=0.8,
                 label='noise of the mean')
        a.set_title(f'{name}: |DFT| over a period')
        a.grid(True, which='both', alpha=0.3)
    ax[0, 0].legend(fontsize=8)
    for a in ax[1]:
        a.set_xlabel('frequency [Hz]')
    return save_figure(fig, path, '--report')


def run_identify(args: argparse.Namespace) -> int:
    rig, est, sp, sources = identify(args.bags, args.skip)
    doc = report(rig, est, sources)
    print(format_report(doc))
    if args.out:
        print(f'\nrig file: {write_rig(rig, est, doc, Path(args.out))} (`maglev design --rig '
              f'{args.out}`)')
    if args.report:
        folder = Path(args.report)
        try:
            folder.mkdir(parents=True, exist_ok=True)
            (folder / 'identification.json').write_text(json.dumps(doc, indent=2))
        except OSError as exc:
            raise IdentifyError(f'cannot write the report to {folder}: '
                                f'{exc.strerror or exc}; choose another --report') from None
        plot = _plot(rig, est, sp, folder / 'fit.png')
        print(f'report: {folder / "identification.json"}, {plot}')
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser('identify', help='the rig\'s physical parameters from identification '
                       'runs\' bags (no ROS needed)')
    p.add_argument('bags', nargs='+', metavar='BAG')
    p.add_argument('--out', metavar='RIG.yaml', help='write the identified rig file here')
    p.add_argument('--report', metavar='DIR', help='identification.json and fit.png here')
    p.add_argument('--skip', type=int, default=SKIP, help='probe periods left out at the '
                   f'start (default {SKIP})')
    p.set_defaults(func=run_identify)
