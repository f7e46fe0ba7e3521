"""Stall detector (no ROS): when a realtime tick is late by more than a threshold, record
where every thread of the process is (its Python stack), so a stall of our own can be
found instead of guessed.

A small daemon thread looks at the tick's deadline when it would be over the threshold (a
tick due at t is looked at t + threshold + 1 ms; every millisecond while none is due), so
it wakes ~4 times less often than a 1 ms poll at 1 kHz. It needs the GIL to
look, so it sees a stall where the spin thread waits in native code (a blocking call that
released the GIL) or runs Python; a native call that holds the GIL for the whole stall
shows as the stack it was called from, once the thread gets the GIL back. Reports go to
``path``, one JSON object per line and stall (at most ``limit``); :func:`read_stalls` reads
them back and :func:`summarize` says where the spin thread was.
"""
from __future__ import annotations

import json
import sys
import threading
import time
import traceback
from collections.abc import Callable
from pathlib import Path

from . import rtsched

THREAD_NAME = 'maglev.stalls'


STALLS_FILE = 'stalls.jsonl'   # its name in a run folder (beside the bag)
POLL_S = 0.001                 # the poll while no deadline is pending or one was reported
# the spin loop's wait, as its source line reads (spinloop._lean_loop's select; before the
# ninth session a WaitSet's wait, still in older run folders)
WAIT_CALLS = ('select.select(', '.wait(')


class StallDetector:
    def __init__(self, deadline: Callable[[], int | None], path: str | Path,
                 threshold_ms: float = 3.0, limit: int = 50) -> None:
        self.deadline = deadline          # the tick's deadline [perf_counter_ns] or None
        self.path = Path(path)
        self.threshold_ns = int(threshold_ms * 1e6)
        self.limit = limit
        self.count = 0
        self._seen: int | None = None     # the deadline already reported
        self._stop = threading.Event()
        self._main = threading.main_thread().ident
        self._thread = threading.Thread(target=self._run, name=THREAD_NAME, daemon=True)

    def start(self) -> StallDetector:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()

    def _run(self) -> None:
        # named so that rtsched promotes it with the spin thread: at normal priority,
        # preempted while it holds the GIL, it would hold up the loop it watches
        rtsched.name_this_thread(THREAD_NAME)
        wait_s = POLL_S
        while not self._stop.wait(wait_s):
            wait_s = POLL_S
            due = self.deadline()
            if due is None or due == self._seen:
                continue
            late = time.perf_counter_ns() - due
            if late > self.threshold_ns:
                self._seen = due
                self._report(late)
            else:        # nothing to see before this deadline is over the threshold
                wait_s = max(POLL_S, (self.threshold_ns - late) * 1e-9 + POLL_S)

    def _report(self, late_ns: int) -> None:
        if self.count >= self.limit:
            return
        self.count += 1
        names = {t.ident: t.name for t in threading.enumerate()}
        threads = {}
        where = code = ''
        for ident, frame in sys._current_frames().items():
            if ident == threading.get_ident():
                continue
            # no source lookups while the loop may want the GIL (lookup_lines: os.stat per
            # file); only the spin thread's innermost line is read, from linecache's cache
            stack = traceback.StackSummary.extract(traceback.walk_stack(frame), limit=12,
                                                   lookup_lines=False)[::-1]
            name = 'main' if ident == self._main else str(names.get(ident, ident))
            threads[name] = [f'{f.filename}:{f.lineno} in {f.name}' for f in stack]
            if ident == self._main and stack:
                where = f'{stack[-1].name} ({Path(stack[-1].filename).name}:{stack[-1].lineno})'
                code = (stack[-1].line or '').strip()
        rec = {'stall': self.count, 'late_ms': round(late_ns / 1e6, 3),
               'wall_time': round(time.time(), 3), 'spin_thread_in': where,
               'spin_thread_code': code,
               'threads': threads}
        with open(self.path, 'a') as fh:
            fh.write(json.dumps(rec) + '\n')


def read_stalls(path: str | Path) -> list[dict]:
    """The reports of a stalls file, in order (empty if there is none)."""
    p = Path(path)
    if not p.exists():
        return []
    return [json.loads(line) for line in p.read_text().splitlines() if line.strip()]


def summarize(stalls: list[dict]) -> dict:
    """How many stalls, the worst, and where the spin thread was: ``in_wait`` counts the
    stalls that found it in the spin loop's wait (native code, GIL released: the
    process was not woken in time, the machine's limit); ``elsewhere`` maps the other
    places (our own code) to their counts."""
    in_wait = 0
    elsewhere: dict[str, int] = {}
    for s in stalls:
        where = s.get('spin_thread_in', '')
        if any(w in s.get('spin_thread_code', '') for w in WAIT_CALLS):
            in_wait += 1
        else:
            elsewhere[where or '?'] = elsewhere.get(where or '?', 0) + 1
    return {'count': len(stalls),
            'worst_ms': max((s['late_ms'] for s in stalls), default=0.0),
            'in_wait': in_wait, 'elsewhere': dict(sorted(elsewhere.items(),
                                                         key=lambda kv: -kv[1]))}
