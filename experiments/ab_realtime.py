"""Interleaved A/B realtime runs: each variant is an environment and extra `maglev run`
arguments; the runs alternate (A B, B A, ...) so that the host's slow and fast minutes fall
on both. Each run is the bench's realtime row (the latency probe beside it).

    source env.sh
    python experiments/ab_realtime.py PAIRS SECONDS 'A:' 'B:VAR=1;OTHER=2' \
        'H:|--plant hardware --emulator'

A variant is ``TAG:ENV|ARGS``: ``ENV`` is ``NAME=VALUE`` items separated by ``;``, ``ARGS``
extra `maglev run` arguments. One JSON line per run on stdout and in ab.jsonl of the out
folder (``AB_OUT``, default runs/ab). docs/benchmarks.md, twenty-fourth session.
"""
from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

from maglev_tools.bench.runs import realtime

KEEP = ('on_time_fraction', 'plant_latency_p99_ms', 'plant_latency_max_ms', 'touchdowns',
        'probe_max_ms', 'probe_within_period_fraction', 'steal_total_ms',
        'cpu_realtime_percent', 'cpu_by_node', 'skipped_stale', 'board_overruns', 'error')


def parse(spec: str) -> tuple[str, dict[str, str], tuple[str, ...]]:
    tag, rest = spec.split(':', 1)
    env, _, args = rest.partition('|')
    return tag, dict(e.split('=', 1) for e in env.split(';') if e), tuple(args.split())


def main(argv: list[str]) -> int:
    pairs, seconds = int(argv[0]), float(argv[1])
    variants = [parse(s) for s in argv[2:]]
    root = Path(os.environ.get('AB_OUT', 'runs/ab')).resolve()
    root.mkdir(parents=True, exist_ok=True)
    with open(root / 'ab.jsonl', 'a') as log:
        for i in range(pairs):
            for tag, extra_env, args in (variants if i % 2 == 0 else variants[::-1]):
                env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                           ROS_DOMAIN_ID=os.environ.get('ROS_DOMAIN_ID', '103'), **extra_env)
                try:
                    r = realtime(root, env, seconds, 1000.0, f'{tag}{i}', args)
                except Exception as exc:      # a failed run is a finding
                    r = {'error': str(exc)[-300:]}
                row = {k: r.get(k) for k in KEEP} | {'tag': tag, 'i': i, 'env': extra_env,
                                                     'args': list(args),
                                                     't': time.strftime('%H:%M:%S')}
                print(json.dumps(row), flush=True)
                log.write(json.dumps(row) + '\n')
                log.flush()
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
