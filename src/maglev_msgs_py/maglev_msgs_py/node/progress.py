"""The plant side's progress, for the bring-up (a small file; no ROS, no log parsing).

The plant simulator and the hardware driver write the number of the newest sample they
published to ``progress_file`` once a second of samples; `maglev run` reads it for its
progress bar and to notice a plant side that stopped producing while its process lives.

The file holds one line of fixed width, overwritten in place by one ``pwrite`` on a file
kept open: the writer is the plant's loop thread. Writing a new file and renaming it over
the old one (atomic, but on ext4 a rename over a file starts its write-back) cost
0.6-1.9 ms there once a second in a 1 kHz realtime run (docs/benchmarks.md, twenty-second
session); the in-place write costs a few µs. A reader that overlaps a write could see a
mix of two numbers, so :func:`read_progress` reads until two reads agree.
"""
from __future__ import annotations

import os
from pathlib import Path

WIDTH = 20          # digits of the line (an int64 fits), right-aligned, then a newline


class ProgressWriter:
    """Keeps ``path`` open and overwrites its line with each :meth:`write`."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._fd: int | None = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC,
                                       0o644)
        self.write(0)

    def write(self, sample: int) -> None:
        """The newest sample published (after :meth:`close`: nothing)."""
        if self._fd is not None:
            os.pwrite(self._fd, f'{int(sample):>{WIDTH}}\n'.encode(), 0)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def read_progress(path: str | Path, tries: int = 5) -> int:
    """The sample last written to ``path``; 0 if there is none yet (or no two of
    ``tries`` reads agreed, each overlapping a write)."""
    before = None
    for _ in range(tries):
        try:
            now = Path(path).read_text()
        except OSError:
            return 0
        if now == before:
            try:
                return int(now.strip() or 0)
            except ValueError:
                return 0
        before = now
    return 0
