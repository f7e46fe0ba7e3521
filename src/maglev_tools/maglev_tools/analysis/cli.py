"""`maglev analyze BAG` and `maglev compare BAG...` (no ROS needed)."""
from __future__ import annotations

import csv
import json
import os
from pathlib import Path

from maglev_tools.analysis.completeness import EXIT_INCOMPLETE

KEYS = [  # (label, path in the analysis result, scale, unit)
    ('levitated', ('metrics', 'verdict', 'levitated'), None, ''),
    ('zero power', ('metrics', 'verdict', 'zero_power'), None, ''),
    ('zero power after', ('metrics', 'verdict', 'zero_power_after_s'), 1.0, 's'),
    ('offset ok', ('metrics', 'verdict', 'offset_ok'), None, ''),
    ('peak |y_a|', ('metrics', 'axes', 'a', 'peak_position_m'), 1e3, 'mm'),
    ('rms Δv_a', ('metrics', 'axes', 'a', 'rms_command_v'), 1.0, 'V'),
    ('energy a', ('metrics', 'axes', 'a', 'control_energy_j'), 1.0, 'J'),
    ('saturated a', ('metrics', 'axes', 'a', 'saturation_time_s'), 1.0, 's'),
    ('on time', ('metrics', 'timing', 'on_time_fraction'), 100.0, '%'),
    ('latency p99', ('metrics', 'timing', 'sensor_to_command_latency_s', 'p99'), 1e3, 'ms'),
]


def _get(d, path):
    for k in path:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def _fmt(v, scale) -> str:
    if v is None:
        return '-'
    if isinstance(v, bool) or scale is None:
        return 'yes' if v else 'no'
    return f'{v * scale:.4g}'


def _last_segment(res):
    segs = [s for s in res.metrics['segments'] if s['force_y_n'] or s['torque_z_nm']]
    return segs[-1] if segs else None


def check_outputs(plot: str | None, csv_dir: str | None) -> None:
    """Refuse, before any work, a plot path or CSV folder that cannot be written."""
    from maglev_tools.analysis.plots import OutputError
    if plot:
        parent = Path(plot).resolve().parent
        if Path(plot).is_dir():
            raise OutputError(f'--plot {plot} is a folder; give a file name, e.g. '
                              f'{Path(plot) / "figure4.png"}')
        if not parent.is_dir() or not os.access(parent, os.W_OK):
            raise OutputError(f'--plot {plot}: cannot write into {parent} (missing or not '
                              f'writable); choose another path')
    if csv_dir:
        folder = Path(csv_dir)
        if folder.exists() and not folder.is_dir():
            raise OutputError(f'--csv {csv_dir} is an existing file; --csv takes a folder '
                              f'(one CSV per topic), e.g. {folder.with_suffix("")}_csv')
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f'--csv {csv_dir}: cannot create the folder ({exc.strerror}); '
                              f'choose another') from None
        if not os.access(folder, os.W_OK):
            raise OutputError(f'--csv {csv_dir}: the folder is not writable; choose another')


def _analyze(args) -> int:
    from maglev_tools.analysis.metrics import format_summary
    from maglev_tools.analysis.pipeline import analyze_bag
    check_outputs(args.plot, args.csv)
    res = analyze_bag(args.bag, decode='fast', progress=not args.json)
    out = res.report()
    if args.plot:
        from maglev_tools.analysis.plots import figure4
        out['plot'] = str(figure4(res, args.plot))
    if args.csv:
        out['csv'] = export_csv(args.bag, Path(args.csv))
    status = 0 if res.metrics['record']['complete'] else EXIT_INCOMPLETE
    if args.json:
        print(json.dumps(out, indent=2))
        return status
    ctx = res.context
    print(f'bag {res.bag}: rig {ctx.get("rig_name", "?")}, scenario '
          f'{ctx.get("scenario_name", "?")}, {ctx.get("mode", "?")} at '
          f'{ctx.get("rate_hz", "?")} Hz')
    print(format_summary(res.metrics))
    obs = res.metrics.get('observer')
    if obs:
        print(f'  observer error rms: y_a {obs["rms"]["y_a"] * 1e6:.2f} um, vy_a '
              f'{obs["rms"]["vy_a"] * 1e3:.3f} mm/s ({obs["samples"]} samples)')
    tm = res.metrics.get('timing') or {}
    if tm.get('sensor_to_command_latency_s'):
        lat = tm['sensor_to_command_latency_s']
        print(f'  sensor-to-command latency at the recorder: p50 {lat["p50"] * 1e3:.2f} ms, '
              f'p99 {lat["p99"] * 1e3:.2f} ms, max {lat["max"] * 1e3:.2f} ms')
    if tm.get('sensor_to_command_latency_at_plant_s'):
        lat = tm['sensor_to_command_latency_at_plant_s']
        print(f'  sensor-to-command latency at the plant: p50 {lat["p50"] * 1e3:.2f} ms, '
              f'p99 {lat["p99"] * 1e3:.2f} ms, max {lat["max"] * 1e3:.2f} ms')
    if tm.get('commands'):
        print(f'  commands: {tm["commands"]}, lost per topic: {tm["lost_messages"]}')
    for w in res.warnings:
        print(f'warning: {w}')
    if out.get('plot'):
        print(f'plot: {out["plot"]}')
    if out.get('csv'):
        print(f'csv: {", ".join(out["csv"])}')
    return status


def export_csv(bag_path: str | Path, folder: Path) -> list[str]:
    """One CSV per topic: receive_ns, stamp_ns and the named channels (streamed chunk by
    chunk, in the bag's order)."""
    from maglev_tools.bag.read import iter_columns
    folder.mkdir(parents=True, exist_ok=True)
    files: dict[str, tuple] = {}
    _, chunks = iter_columns(bag_path)
    try:
        for cols in chunks:
            for key, col in cols.items():
                if col is None:
                    continue
                if key not in files:
                    path = folder / f'{key.strip("/").replace("/", "_")}.csv'
                    fh = open(path, 'w', newline='')
                    w = csv.writer(fh)
                    w.writerow(['receive_ns', 'stamp_ns', *col.names])
                    files[key] = (path, fh, w)
                w = files[key][2]
                for i in range(len(col.stamp_ns)):
                    w.writerow([int(col.receive_ns[i]), int(col.stamp_ns[i]),
                                *(repr(float(v)) for v in col.values[i])])
    finally:
        for _, fh, _ in files.values():
            fh.close()
    return [str(p) for p, _, _ in files.values()]


def _compare(args) -> int:
    from maglev_tools.analysis.pipeline import analyze_bag
    results = [analyze_bag(b, decode='fast') for b in args.bags]
    rows = [(label, unit, [_fmt(_get(r.report(), path), scale) for r in results])
            for label, path, scale, unit in KEYS]
    segs = [_last_segment(r) for r in results]
    rows.append(('steady y', 'mm', [f'{s["y_steady"] * 1e3:.4f}' if s else '-' for s in segs]))
    rows.append(('predicted y', 'mm', [f'{s["predicted_y_m"] * 1e3:.4f}' if s else '-'
                                       for s in segs]))
    rows.append(('steady Δi_a', 'mA', [f'{s["di_a_steady_a"] * 1e3:.2f}' if s else '-'
                                       for s in segs]))
    if args.json:
        print(json.dumps({'bags': args.bags, 'rows': [
            {'metric': name, 'unit': u, 'values': v} for name, u, v in rows]}, indent=2))
        return 0
    names = [Path(b).parent.name or Path(b).name for b in args.bags]
    w = max(len(n) for n in names + ['x' * 10]) + 2
    print(f'{"metric":<22}{"unit":<6}' + ''.join(f'{n:>{w}}' for n in names))
    for label, unit, vals in rows:
        print(f'{label:<22}{unit:<6}' + ''.join(f'{v:>{w}}' for v in vals))
    return 0


def add_parsers(sub) -> None:
    a = sub.add_parser('analyze', help='metrics of a recorded bag (no ROS needed)')
    a.add_argument('bag')
    a.add_argument('--json', action='store_true', help='machine-readable output '
                   '(schema: docs/analysis.md)')
    a.add_argument('--plot', metavar='FILE', help='write a Figure-4 style PNG')
    a.add_argument('--csv', metavar='DIR', help='export every topic as CSV columns')
    a.set_defaults(func=_analyze)
    c = sub.add_parser('compare', help='key metrics of several bags side by side')
    c.add_argument('bags', nargs='+')
    c.add_argument('--json', action='store_true')
    c.set_defaults(func=_compare)
    from maglev_tools.analysis import response_cli
    response_cli.add_parser(sub)
