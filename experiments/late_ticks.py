"""Where the late ticks of realtime runs come from: for each sample, the send stamps of its
measurement, state and command in the bag (the writers' source timestamps) and whether
the plant applied its answer on time (applied.bin).

    source env.sh
    python experiments/late_ticks.py RUN_FOLDER [RUN_FOLDER ...]

Prints per run: late samples, those never answered (skipped by the observer or the
controller after a backlog), each hop's median and p99 for all samples and for the late
ones, which hop was 400 µs above its median in the late ones, and the hops by phase
k % 10 (/clock goes out at k % 10 = 0). docs/benchmarks.md, twenty-fourth session.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from maglev_plant.appliedlog import APPLIED_FILE, read_applied
from maglev_tools.bag.read import read_bag

PERIOD_NS = 1_000_000


def first_send(col, n: int) -> np.ndarray:
    """(n,) the first send stamp [ns] of each sample's message, -1 where none."""
    k = np.rint(col.stamp_ns / PERIOD_NS).astype(np.int64)
    out = np.full(max(n, int(k.max()) + 1), -1, np.int64)
    order = np.argsort(col.send_ns)[::-1]          # the first send written last
    out[k[order]] = col.send_ns[order]
    return out[:n]


def report(run: Path) -> None:
    data = read_bag(run / 'bag')
    rec = read_applied(run / APPLIED_FILE)
    n = len(rec.codes) + rec.first - 1
    meas, state, cmd = (first_send(data.columns[t], n) for t in ('measurement', 'state',
                                                                 'command'))
    k = np.arange(n)
    inside = (k > 1000) & (k < n - 10) & (meas > 0)   # after the warm-up, before the end
    late = inside & ~rec.answered_on_time(n)
    answered = late & (cmd > 0)
    print(f'{run.name}: {late.sum()} late of {inside.sum()} samples '
          f'({100 * late.sum() / inside.sum():.2f} %); never answered {(late & (cmd < 0)).sum()}'
          f' (no state {(late & (state < 0)).sum()})')
    ok = inside & (state > 0) & (cmd > 0)
    hops = {'observer': (state - meas) / 1e3, 'controller': (cmd - state) / 1e3}
    for name, x in hops.items():
        med = np.median(x[ok])
        print(f'  {name:10s} hop: median {med:4.0f} us, p99 {np.percentile(x[ok], 99):4.0f};'
              f' late answered: median {np.median(x[answered]):4.0f}, '
              f'+400 us in {(answered & (x - med > 400)).sum()} of {answered.sum()}')
    for ph in range(10):
        m = ok & (k % 10 == ph)
        print(f'  k % 10 = {ph}: ' + ', '.join(
            f'{name} p99 {np.percentile(x[m], 99):4.0f} us' for name, x in hops.items())
            + f', late {late[k % 10 == ph].sum()}')


if __name__ == '__main__':
    for arg in sys.argv[1:]:
        report(Path(arg))
