"""The machine's own limit beside a benchmark run (no ROS): a cyclictest latency probe and
a bounded background load.

:class:`LatencyProbe` runs ``cyclictest`` (Debian's rt-tests: one SCHED_FIFO 90 thread
waking every period) for as long as a run lasts, and reports the share of its wake-ups
within one period and its worst wake-up, so our on-time share and our worst command age
can be judged against what this machine gives any realtime thread in the same seconds.
:class:`BackgroundLoad` is the "loaded" variant: busy processes at normal priority and a
disk writer, which stop by themselves.
"""
from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

HIST_US = 100_000         # histogram range of the probe [us]; later wake-ups are overflows


class LatencyProbe:
    """cyclictest while the ``with`` block runs; :meth:`figures` afterwards."""

    def __init__(self, period_us: int = 1000, priority: int = 90) -> None:
        self.period_us = period_us
        self.priority = priority
        self.skipped = ''
        self._proc: subprocess.Popen | None = None
        self._dir = Path(tempfile.mkdtemp(prefix='maglev-probe-'))

    def __enter__(self) -> LatencyProbe:
        exe = shutil.which('cyclictest')
        if exe is None:
            self.skipped = ('cyclictest not found: install Debian\'s rt-tests (make bench '
                            'does, as root) to measure the machine\'s own latency')
            return self
        self._proc = subprocess.Popen(
            [exe, '-m', '-p', str(self.priority), '-i', str(self.period_us), '-t', '1', '-q',
             '-h', str(HIST_US), f'--histfile={self._dir / "hist"}'],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        return self

    def __exit__(self, *exc) -> None:
        if self._proc is None:
            return
        self._proc.send_signal(signal.SIGINT)
        try:
            _, err = self._proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            _, err = self._proc.communicate()
        if not (self._dir / 'hist').exists():
            self.skipped = f'cyclictest gave no histogram (exit {self._proc.returncode}): ' \
                           f'{(err or "").strip()[-200:]}'

    def figures(self) -> dict:
        """``probe_within_period_fraction``, ``probe_max_ms``, ``probe_wakeups`` (or
        ``probe_skipped`` with the reason)."""
        if self.skipped:
            return {'probe_skipped': self.skipped}
        return parse_histogram((self._dir / 'hist').read_text(), self.period_us)


def parse_histogram(text: str, period_us: int) -> dict:
    """cyclictest's ``--histfile`` text -> the probe figures."""
    counts: dict[int, int] = {}
    total = overflows = 0
    max_us = 0
    for line in text.splitlines():
        if line.startswith('# Total:'):
            total = int(line.split(':')[1])
        elif line.startswith('# Max Latencies:'):
            max_us = int(line.split(':')[1].split()[0])
        elif line.startswith('# Histogram Overflows:'):
            overflows = int(line.split(':')[1].split()[0])
        elif line and not line.startswith('#'):
            us, n = line.split()[:2]
            counts[int(us)] = int(n)
    within = sum(n for us, n in counts.items() if us < period_us)
    n = total or sum(counts.values()) + overflows
    return {'probe_wakeups': n, 'probe_max_ms': max_us / 1e3,
            'probe_within_period_fraction': within / n if n else None}


class BackgroundLoad:
    """``busy`` processes spinning at normal priority and one disk writer (``disk_mb`` MiB
    written and fsynced in a loop, in a temp folder) for at most ``seconds``: they stop by
    themselves, and at the end of the ``with`` block at the latest."""

    BUSY = 'import time\nend = time.monotonic() + {s}\nwhile time.monotonic() < end: pass\n'
    DISK = ('import os, time\nend = time.monotonic() + {s}\nblock = os.urandom(1 << 20)\n'
            'while time.monotonic() < end:\n'
            '    with open({f!r}, "wb") as fh:\n'
            '        for _ in range({mb}):\n'
            '            fh.write(block); fh.flush(); os.fsync(fh.fileno())\n'
            '            if time.monotonic() >= end: break\n'
            'os.remove({f!r})\n')

    def __init__(self, seconds: float, busy: int = 2, disk_mb: int = 64) -> None:
        self.seconds, self.busy, self.disk_mb = seconds, busy, disk_mb
        self._procs: list[subprocess.Popen] = []
        self._dir = Path(tempfile.mkdtemp(prefix='maglev-load-'))

    def __enter__(self) -> BackgroundLoad:
        code = [self.BUSY.format(s=self.seconds)] * self.busy + [
            self.DISK.format(s=self.seconds, f=str(self._dir / 'disk'), mb=self.disk_mb)]
        self._procs = [subprocess.Popen([sys.executable, '-c', c]) for c in code]
        return self

    def wait(self, timeout: float) -> list[int]:
        """Wait for the load to stop by itself; its processes' exit codes."""
        return [p.wait(timeout=timeout) for p in self._procs]

    def __exit__(self, *exc) -> None:
        for p in self._procs:
            if p.poll() is None:
                p.kill()
            p.wait()
        shutil.rmtree(self._dir, ignore_errors=True)
