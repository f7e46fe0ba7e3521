"""`maglev analyze BAG` and `maglev compare BAG...`."""
from __future__ import annotations

import json


def _analyze(args) -> int:
    from .analysis import analyze_bag
    from .metrics import format_summary
    res = analyze_bag(args.bag, progress=not args.json)
    public = {k: v for k, v in res.items() if not k.startswith('_')}
    if args.json:
        print(json.dumps(public, indent=2))
    else:
        ctx = res['context']
        print(f'bag {res["bag"]}: rig {ctx.get("rig_name", "?")}, scenario '
              f'{ctx.get("scenario_name", "?")}, {ctx.get("mode", "?")} at '
              f'{ctx.get("rate_hz", "?")} Hz')
        print(format_summary(res['metrics']))
        for w in res['warnings']:
            print(f'warning: {w}')
    return 0


def add_parsers(sub) -> None:
    a = sub.add_parser('analyze', help='metrics of a recorded bag (no ROS needed)')
    a.add_argument('bag')
    a.add_argument('--json', action='store_true', help='machine-readable output')
    a.set_defaults(func=_analyze)
