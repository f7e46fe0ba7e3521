"""`maglev sweep SPEC`: every case of a sweep on a process pool or a Dask cluster, streamed
to Parquet (resumable), then the report (docs/sweeps.md)."""
from __future__ import annotations

import argparse
import itertools
import json
import signal
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:                # the command's parser is built by every `maglev` command:
    from .spec import SweepSpec  # numpy, pyarrow and the rest load when a sweep runs


def run_sweep(spec: SweepSpec, folder: Path, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True,
              limit: int | None = None) -> int:
    """Run the cases that ``folder`` does not hold yet; returns how many ran. ``limit``:
    stop after that many (a partial sweep, resumed by the next call)."""
    from .case import CaseRunner
    from .cases import cases, count
    from .engine import engine
    from .store import ResultStore
    store = ResultStore(folder, spec)
    done = store.done()
    todo = (c for c in cases(spec) if c.case not in done)
    total = count(spec) - len(done)
    if limit is not None:
        total = min(total, limit)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=total, unit='case', desc=f'sweep {spec.name}',
                   initial=0, leave=False)
    ran = 0
    stop = _Interrupt()
    try:
        if total <= 0:
            return 0
        runner = CaseRunner(spec)      # the rig, the scenarios and the nominal designs
        with engine(workers, scheduler) as eng, stop:
            if bar is not None:
                bar.write(f'{total} of {count(spec)} cases to run on {eng.describe()}')
            for row in eng.rows(runner, itertools.islice(todo, total), stop):
                store.add(row)
                ran += 1
                if bar is not None:
                    bar.update()
    finally:
        store.flush()          # an interrupted sweep keeps every finished case
        if bar is not None:
            bar.close()
    if stop():
        raise KeyboardInterrupt
    return ran


class _Interrupt:
    """While a sweep runs, the first Ctrl-C (SIGINT) asks the engine to start no new batch
    and finish the running ones (then :func:`run_sweep` raises KeyboardInterrupt); a second
    one stops at once, as usual. Outside the main thread it does nothing."""

    def __init__(self) -> None:
        self.asked = False
        self._old = None

    def __call__(self) -> bool:
        return self.asked

    def _handle(self, signum, frame) -> None:
        self.asked = True
        signal.signal(signal.SIGINT, self._old or signal.default_int_handler)

    def __enter__(self) -> _Interrupt:
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)


def write_report(spec: SweepSpec, folder: Path) -> tuple[dict[str, Any], str]:
    """``report.json``, ``pass_map.png``, ``figures.png`` and the worst cases' rig files
    in ``folder``; returns the report and its text."""
    from . import plots
    from .report import format_report, format_worst, rerun, summary, worst
    from .store import read_results
    table = read_results(folder)
    doc = summary(spec, table)
    bad = worst(spec, table)
    commands = [rerun(spec, r, folder) for r in bad]
    doc['worst'] = [{'case': r['case'], 'passed': r['passed'], 'failed': r['failed'],
                     'values': {p.name: r[p.name] for p in spec.parameters},
                     'rerun': cmd} for r, cmd in zip(bad, commands)]
    files = {'figures': str(plots.distributions(table, folder / 'figures.png'))}
    if spec.plot_map:
        files['pass_map'] = str(plots.pass_map(spec, table, folder / 'pass_map.png'))
    doc['files'] = files
    (folder / 'report.json').write_text(json.dumps(doc, indent=2))
    text = format_report(doc, spec)
    if bad:
        text += '\n' + format_worst(bad, commands, spec)
    text += (f'\nresults: {folder / "results"} (Parquet), report: {folder / "report.json"}, '
             f'plots: {", ".join(files.values())}')
    return doc, text


def run_sweep_cli(args: argparse.Namespace) -> int:
    from .cases import count
    from .spec import load_spec
    spec = load_spec(args.spec)
    folder = Path(args.out or Path('runs') / f'sweep-{spec.name}')
    try:
        run_sweep(spec, folder, args.workers, args.scheduler, not args.quiet)
    except KeyboardInterrupt:
        print(f'\ninterrupted; the finished cases are kept in {folder}: run the same command '
              'again to resume')
        return 130
    doc, text = write_report(spec, folder)
    print(text)
    return 0 if doc['cases'] == count(spec) else 1


def add_parser(sub) -> None:
    p = sub.add_parser('sweep', help='the offline closed loop over the rig\'s uncertainty: '
                       'grid, Latin hypercube or Monte Carlo; a process pool or a Dask '
                       'cluster (no ROS needed)')
    p.add_argument('spec', metavar='SPEC.yaml', help='the sweep spec (docs/sweeps.md)')
    p.add_argument('--workers', type=int, help='worker processes (default: one per core; '
                   'with --scheduler local: the LocalCluster\'s)')
    p.add_argument('--scheduler', metavar='ADDRESS', help='run on the dask.distributed '
                   'scheduler at ADDRESS (tcp://host:8786), or "local" for a LocalCluster '
                   'on 127.0.0.1')
    p.add_argument('--out', metavar='DIR', help='sweep folder (default: runs/sweep-<name>); '
                   'the same command resumes an interrupted sweep there')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.set_defaults(func=run_sweep_cli)
