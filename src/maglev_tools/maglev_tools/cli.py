"""The `maglev` command: design, offline simulation, bring-up and bag analysis.

Each subcommand lives in its own module; this one only parses and dispatches.
"""
from __future__ import annotations

import argparse
import sys


def _design(args: argparse.Namespace) -> int:
    from maglev_controller.design import design, load_poles
    from maglev_controller.gains import write_gains
    from maglev_controller.report import format_report
    from maglev_plant.rig import load_rig
    d = design(load_rig(args.rig), load_poles(args.poles), args.rate)
    print(format_report(d))
    if args.out:
        write_gains(d, args.out)
        print(f'\ngains written to {args.out}')
    return 0


def _sim(args: argparse.Namespace) -> int:
    from maglev_tools.analysis.offline_cli import run_offline
    return run_offline(args)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='maglev', description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest='cmd', required=True)
    d = sub.add_parser('design', help='design the zero-power controller and observer')
    d.add_argument('--rig', help='rig parameter file (default: the shipped rig.yaml)')
    d.add_argument('--poles', help='pole set file (default: the shipped poles.yaml)')
    d.add_argument('--rate', type=float, help='loop rate [Hz] (default: the rig loop rate)')
    d.add_argument('--out', help='write the gains file here')
    d.set_defaults(func=_design)
    s = sub.add_parser('sim', help='closed-loop offline simulation (one process, no ROS)')
    s.add_argument('--rig')
    s.add_argument('--poles')
    s.add_argument('--gains', help='gains file (default: design from --rig/--poles)')
    s.add_argument('--scenario', default='step100', help='scenario name or file')
    s.add_argument('--duration', type=float, help='[s] (default: the scenario duration)')
    s.add_argument('--seed', type=int, default=0)
    s.add_argument('--json', action='store_true', help='print the summary as JSON')
    s.add_argument('--sensor-fault', action='append', default=[], metavar='SPEC',
                   help='inject a sensor fault, KIND:CHANNEL:START:DURATION[:MAGNITUDE]')
    s.add_argument('--probe', metavar='AXES:VOLTS',
                   help='add multisines of peak VOLTS to the commands of AXES (a, b or ab) at the '
                        'plant input and print the measured loop beside the design '
                        '(docs/analysis.md, "Loop frequency response")')
    s.add_argument('--probe-periods', type=int, default=12,
                   help='probe periods of 2 s averaged (after 2 left out; default 12)')
    s.add_argument('--response-plot', metavar='PNG', help='with --probe: a Bode plot here')
    s.set_defaults(func=_sim)
    from maglev_tools.analysis import cli as analysis_cli
    from maglev_tools.bag import cli as bag_cli
    from maglev_tools.run import command
    command.add_parser(sub)
    analysis_cli.add_parsers(sub)
    bag_cli.add_parser(sub)
    from maglev_tools.identify import cli as identify_cli
    identify_cli.add_parser(sub)
    from maglev_tools.sweep import cli as sweep_cli
    sweep_cli.add_parser(sub)
    from maglev_tools.analysis import track as track_cli
    track_cli.add_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ValueError as exc:  # all domain errors derive from ValueError
        print(f'maglev {args.cmd}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


def rig_main() -> int:
    """`ros2 run maglev_tools rig ...` is `maglev run ...`."""
    return main(['run', *sys.argv[1:]])


if __name__ == '__main__':
    sys.exit(main())
