"""Issue 20's benchmark: does the loop pay for the live viewer? Realtime 1 kHz runs with
the viewer serving a connected Foxglove client (subscribed to every channel), interleaved
with the same runs without a viewer, so both see the same machine. "Unchanged within
noise": each median with the viewer lies within the range of the runs without it."""
from __future__ import annotations

import shutil
import statistics
import threading
import time
from pathlib import Path

from maglev_tools.run.graph import VIEW_ADDRESS


class WatchingClient:
    """A Foxglove client that joins the run in ``run_dir`` once its viewer listens,
    subscribes to every channel and counts what it receives until the server closes."""

    def __init__(self, run_dir: Path, timeout: float = 300.0) -> None:
        self.run_dir, self.timeout = run_dir, timeout
        self.received = 0
        self.error = ''

    def __enter__(self) -> WatchingClient:
        shutil.rmtree(self.run_dir, ignore_errors=True)     # no address of an older run
        self._thread = threading.Thread(target=self._watch, daemon=True)
        self._thread.start()
        return self

    def _watch(self) -> None:
        from maglev_tools.view.client import FoxgloveClient
        file = self.run_dir / VIEW_ADDRESS
        deadline = time.monotonic() + self.timeout
        while not (file.exists() and file.read_text().strip()):
            if time.monotonic() > deadline:
                self.error = 'the viewer never listened'
                return
            time.sleep(0.05)
        try:
            with FoxgloveClient(file.read_text().strip(), timeout=30) as client:
                client.subscribe(sorted(client.by_topic()))
                self.received = len(client.messages(lambda ms: False, self.timeout))
        except Exception as exc:       # reported in the row, not a crash of the bench
            self.error = f'{type(exc).__name__}: {exc}'

    def __exit__(self, *exc) -> None:
        self._thread.join(self.timeout)


KEYS = ('on_time_fraction', 'plant_latency_p99_ms', 'latency_p99_ms')
# 1 kHz is the rig's rate; 250 Hz one this project's 2-core machine holds in realtime
# (at 1 kHz it trips the watchdog there with or without a viewer: docs/benchmarks.md)
RATES = (1000.0, 250.0)


def viewed(realtime, root: Path, env: dict, seconds: float, repeats: int,
           rates: tuple[float, ...] = RATES) -> dict:
    """At each of ``rates``: ``repeats`` pairs of realtime runs (``realtime``:
    bench.runs.realtime), one without a viewer and one with the viewer and a client."""
    return {'repeats': repeats, 'duration_s': seconds,
            'rates': {f'{rate:g}': _pairs(realtime, root, env, seconds, repeats, rate)
                      for rate in rates}}


def _pairs(realtime, root: Path, env: dict, seconds: float, repeats: int,
           rate: float) -> dict:
    runs: dict[str, list[dict]] = {'without': [], 'with': []}
    clients = []
    for i in range(repeats):
        for tag in ('without', 'with'):
            out = f'rt{rate:g}-view-{tag}-{i}'
            try:
                if tag == 'with':
                    with WatchingClient(root / out) as client:
                        try:
                            r = realtime(root, env, seconds, rate, out,
                                         ('--view', '127.0.0.1:0'))
                        finally:
                            clients.append({'messages': client.received,
                                            'error': client.error})
                else:
                    r = realtime(root, env, seconds, rate, out)
            except Exception as exc:    # a failed run (a watchdog trip) is a finding
                r = {'error': str(exc)[-300:], 'on_time_fraction': 0.0}
            runs[tag].append(r)

    def median(tag, key):
        vals = [r[key] for r in runs[tag] if r.get(key) is not None]
        return statistics.median(vals) if vals else None

    def span(key):
        vals = [r[key] for r in runs['without'] if r.get(key) is not None]
        return (min(vals), max(vals)) if vals else (None, None)
    return {'rate_hz': rate, 'clients': clients,
            **{f'{tag}_median_{k}': median(tag, k) for tag in runs for k in KEYS},
            **{f'without_range_{k}': span(k) for k in KEYS},
            'runs': {tag: [{k: r.get(k) for k in (*KEYS, 'levitated', 'recorder_lost',
                                                   'touchdowns', 'error', 'probe_max_ms',
                                                   'cpu_realtime_percent', 'cpu_by_node')}
                           for r in rs] for tag, rs in runs.items()}}


def rows(r: dict) -> list[tuple[str, str, str, str]]:
    """One table row per rate: the medians with and without, the verdict against the
    noise (the runs without the viewer)."""
    if 'rates' not in r:
        return [('realtime, viewer + Foxglove client', f'error: {r.get("error", "?")[:80]}',
                 'unchanged within noise', 'MISSED')]
    return [_row(x) for x in r['rates'].values()]


def _row(r: dict) -> tuple[str, str, str, str]:
    name = f'realtime {r["rate_hz"]:g} Hz, viewer + Foxglove client'
    on_w, on_o = r['with_median_on_time_fraction'], r['without_median_on_time_fraction']
    p_w, p_o = (r['with_median_plant_latency_p99_ms'],
                r['without_median_plant_latency_p99_ms'])
    lo_on, _ = r['without_range_on_time_fraction']
    _, hi_p = r['without_range_plant_latency_p99_ms']
    got = [c['messages'] for c in r['clients']]
    failed = {tag: sum(1 for x in r['runs'][tag] if x.get('error')) for tag in r['runs']}
    measured = (f'on time {100 * (on_w or 0):.2f} % with vs {100 * (on_o or 0):.2f} % '
                f'without; p99 (plant) {_ms(p_w)} vs {_ms(p_o)}; client received '
                f'{min(got) if got else 0}-{max(got) if got else 0} messages per run')
    if any(failed.values()):
        measured += (f'; runs that failed (watchdog): {failed["with"]} with, '
                     f'{failed["without"]} without')
    ok = bool(on_w is not None and lo_on is not None and on_w >= lo_on
              and p_w is not None and hi_p is not None and p_w <= hi_p and got and min(got) > 0)
    return (name, measured, 'medians within the range of the runs without',
            'met' if ok else 'MISSED')


def _ms(v) -> str:
    return f'{v:.2f} ms' if v is not None else '?'
