"""How a run ends, for both bring-ups (`maglev run`, supervisor.py, and the launch file,
launching.py): how long the rest runs on after a node failed and how long a node has to
stop, the watch on a plant side that went silent, and the summary once every process has
exited (the failed nodes named, a bag left without metadata rebuilt, the analysis)."""
from __future__ import annotations

import sys
from pathlib import Path

from maglev_msgs_py.exitcodes import TEARDOWN_HUNG, describe_exit, failed
from maglev_tools.analysis.completeness import EXIT_INCOMPLETE
from maglev_tools.run.graph import WATCHERS, failed_nodes
from maglev_tools.run.plan import RunPlan

FAIL_GRACE = 2.0   # s the rest keeps running after a node died: the plant's watchdog trips
                   # and its safe state is on record before everything stops
STOP_TIMEOUT = 20.0  # s a node has to stop after SIGINT before it is killed: its drain
                     # (maglev_msgs_py.node.runtime.STOP_DRAIN_S, 5 s) and its DDS teardown
                     # (bounded at maglev_msgs_py.node.teardown.TEARDOWN_S, 10 s, once its
                     # work ended well); with 10 s an injector was killed on a busy machine
                     # (tenth session)


def finish_run(plan: RunPlan, codes: dict[str, int | None], logs: dict[str, Path],
               why: dict[str, str] | None = None) -> int:
    """After every process of the run has exited: name the nodes that failed (with the
    end of their logs, and ``why``: what the supervisor saw of a node that hung or went
    silent), recover a bag left without metadata, print the summary and plot.
    Returns the run's exit code: 0 complete, 1 a node failed, EXIT_INCOMPLETE."""
    why = why or {}
    for n in (n for n, c in codes.items() if n in WATCHERS and failed(c)):
        print(f'\nnote: the watcher {n} exited early ({describe_exit(codes[n])}); the loop '
              f'and the bag went on without it: {logs.get(n)}', file=sys.stderr)
    failures = failed_nodes(codes) + list(why)
    for n in dict.fromkeys(failures):
        reason = '; '.join(r for r in (describe_exit(codes[n]) if codes.get(n) else '',
                                       why.get(n, '')) if r)
        print(f'\nnode {n} failed ({reason}); last lines of {logs.get(n)}:\n'
              f'{tail(logs.get(n))}', file=sys.stderr)
    for n in (n for n, c in codes.items() if c == TEARDOWN_HUNG and n not in why):
        print(f'\nnote: node {n}: {describe_exit(TEARDOWN_HUNG)}: {logs.get(n)}',
              file=sys.stderr)
    bag = plan.run_dir / 'bag'
    print(f'\nbag: {bag}')
    _recover(bag)
    complete = False
    if (bag / 'metadata.yaml').exists():
        from maglev_tools.analysis.metrics import format_summary
        from maglev_tools.analysis.pipeline import analyze_bag
        from maglev_tools.analysis.plots import figure4
        try:
            res = analyze_bag(bag, decode='fast')
            complete = res.metrics['record']['complete']
            print(format_summary(res.metrics))
            print(f'plot: {figure4(res, plan.run_dir / "figure4.png")}')
        except ValueError as exc:
            print(f'analysis: {exc}', file=sys.stderr)
    if failures:
        return 1
    if not complete:
        print('the bag is not a complete record of the run (see "record" above): exit code '
              f'{EXIT_INCOMPLETE}', file=sys.stderr)
        return EXIT_INCOMPLETE
    return 0


def tail(log: Path | None, lines: int = 15) -> str:
    """The last ``lines`` lines of a node's log ('' if there is none)."""
    try:
        return '\n'.join(log.read_text(errors='replace').splitlines()[-lines:])
    except (OSError, AttributeError):
        return ''


class ProgressWatch:
    """Notices a plant side that stopped producing samples while its process lives (a
    driver whose board went silent, a simulator stuck): no new sample for ``quiet_s``
    once it has started, or for ``start_s`` before its first second of samples."""

    def __init__(self, quiet_s: float = 15.0, start_s: float = 120.0) -> None:
        self.quiet_s, self.start_s = quiet_s, start_s
        self.sample, self.since = 0, None

    def silent(self, sample: int, now: float) -> str:
        """'' while it produces, else why it is considered stopped."""
        if self.since is None or sample != self.sample:
            self.sample, self.since = sample, now
            return ''
        limit = self.quiet_s if sample else self.start_s
        if now - self.since <= limit:
            return ''
        return (f'published no sample for {now - self.since:.0f} s (the newest: {sample})'
                if sample else f'published no second of samples within {limit:.0f} s')


def _recover(bag: Path) -> None:
    """A bag left without metadata (recorder killed): rebuild it from what was flushed."""
    from maglev_tools.bag.reindex import needs_reindex, reindex
    if not needs_reindex(bag):
        return
    print('the recorder did not finalize the bag: recovering what it flushed',
          file=sys.stderr)
    try:
        print(reindex(bag).summary(), file=sys.stderr)
    except (ValueError, OSError) as exc:
        print(f'recovery failed ({exc}); try `maglev bag reindex {bag}` later',
              file=sys.stderr)
