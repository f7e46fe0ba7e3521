"""Stall detector (no ROS): when a realtime tick is late by more than a threshold, record
where every thread of the process is (its Python stack), so a stall of our own can be
found instead of guessed.

A small daemon thread polls the tick's deadline every millisecond. It needs the GIL to
look, so it sees a stall where the spin thread waits in native code (a blocking call that
released the GIL) or runs Python; a native call that holds the GIL for the whole stall
shows as the stack it was called from, once the thread gets the GIL back. Reports go to
``path`` (one block per stall, at most ``limit``); :func:`read_stalls` reads them back.
"""
from __future__ import annotations

import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Callable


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
        self._thread = threading.Thread(target=self._run, name='stall-detector', daemon=True)

    def start(self) -> 'StallDetector':
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()

    def _run(self) -> None:
        while not self._stop.wait(0.001):
            due = self.deadline()
            if due is None or due == self._seen:
                continue
            late = time.perf_counter_ns() - due
            if late > self.threshold_ns:
                self._seen = due
                self._report(late)

    def _report(self, late_ns: int) -> None:
        if self.count >= self.limit:
            return
        self.count += 1
        names = {t.ident: t.name for t in threading.enumerate()}
        lines = [f'=== stall {self.count}: tick {late_ns / 1e6:.1f} ms late at '
                 f'{time.time():.3f}']
        for ident, frame in sys._current_frames().items():
            if ident == threading.get_ident():
                continue
            lines.append(f'--- thread {names.get(ident, ident)}'
                         f'{" (main)" if ident == self._main else ""}')
            lines += [ln.rstrip() for ln in traceback.format_stack(frame)[-12:]]
        with open(self.path, 'a') as fh:
            fh.write('\n'.join(lines) + '\n')


def read_stalls(path: str | Path) -> list[dict]:
    """The reports of a stalls file: ``[{'late_ms': float, 'text': str}, ...]``."""
    p = Path(path)
    if not p.exists():
        return []
    out = []
    for block in p.read_text().split('=== stall ')[1:]:
        head = block.split('\n', 1)[0]
        late = float(head.split('tick ')[1].split(' ms')[0])
        out.append({'late_ms': late, 'text': '=== stall ' + block})
    return out
