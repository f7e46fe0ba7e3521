"""Where a process that did not stop is stuck, before it is killed: its Python stack
(written to its log on :data:`maglev_msgs_py.node.stop.DUMP_SIGNAL`) and each thread's name,
state and kernel wait channel (``/proc``, Linux; elsewhere only the stack). No ROS here."""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

from maglev_msgs_py.node.stop import DUMP_SIGNAL


@dataclass(frozen=True)
class ThreadState:
    """One thread of a process, as /proc shows it."""

    tid: int
    name: str
    state: str      # R running, S sleeping, D disk, T stopped, ...
    wchan: str      # the kernel function it waits in ('' when running)

    def __str__(self) -> str:
        return f'{self.name} {self.state}' + (f' in {self.wchan}' if self.wchan else '')


def state(pid: int, proc: Path = Path('/proc')) -> str:
    """Process ``pid``'s state letter (T: stopped, by SIGSTOP or a debugger); '' if
    unknown."""
    try:
        return (proc / str(pid) / 'stat').read_text().rsplit(')', 1)[1].split()[0]
    except (OSError, IndexError):
        return ''


def threads(pid: int, proc: Path = Path('/proc')) -> list[ThreadState]:
    """The threads of process ``pid`` (empty if it is gone or /proc is absent)."""
    out = []
    try:
        tids = sorted(int(t) for t in os.listdir(proc / str(pid) / 'task'))
    except (OSError, ValueError):
        return out
    for tid in tids:
        task = proc / str(pid) / 'task' / str(tid)
        try:
            name = (task / 'comm').read_text().strip()
            wchan = (task / 'wchan').read_text().strip()
        except OSError:
            continue
        out.append(ThreadState(tid, name, state(tid, proc / str(pid) / 'task'),
                               '' if wchan == '0' else wchan))
    return out


def catches(pid: int, signum: int, proc: Path = Path('/proc')) -> bool:
    """True if process ``pid`` has a handler for signal ``signum`` (``SigCgt`` in its
    /proc status): sending it then does not end the process by the default action."""
    try:
        for line in (proc / str(pid) / 'status').read_text().splitlines():
            if line.startswith('SigCgt:'):
                return bool(int(line.split()[1], 16) >> (signum - 1) & 1)
    except (OSError, ValueError, IndexError):
        pass
    return False


def dump_stacks(pid: int, log: Path | None, timeout: float = 5.0, quiet: float = 0.3) -> bool:
    """Ask process ``pid`` to write its Python stacks to its ``log`` and wait (up to
    ``timeout`` [s]) until the log has grown and then not changed for ``quiet`` [s] (a
    busy machine can pause the writer between lines); True if it grew. Nothing is sent to
    a process without a handler (the board emulator, the lifecycle helper): the signal's
    default action would end it."""
    if not catches(pid, DUMP_SIGNAL):
        return False
    size = _size(log)
    try:
        os.kill(pid, DUMP_SIGNAL)
    except OSError:
        return False
    start = time.monotonic()
    grown_at = None
    while time.monotonic() - start < timeout:
        time.sleep(0.05)
        now = _size(log)
        if now != size:
            size, grown_at = now, time.monotonic()
        elif grown_at is not None and time.monotonic() - grown_at >= quiet:
            return True
    return grown_at is not None


def describe(pid: int, log: Path | None) -> str:
    """One line for a hung node: its main thread (where Python runs) and its threads that
    are neither sleeping nor waiting, and where the Python stack was written."""
    dumped = dump_stacks(pid, log)
    ts = threads(pid)
    main = [t for t in ts if t.tid == pid]
    busy = [t for t in ts if t.tid != pid and t.state not in ('S', 'I')]
    parts = [f'main thread: {main[0]}' if main else 'no thread state (/proc)']
    if busy:
        parts.append('not sleeping: ' + ', '.join(map(str, busy)))
    parts.append(f'Python stack in {log}' if dumped else 'it wrote no Python stack')
    return '; '.join(parts)


def why_killed(pid: int, log: Path | None, timeout: float) -> str:
    """The summary's reason for a node about to be killed: it did not stop within
    ``timeout`` [s] of our SIGINT, and where it hung (:func:`describe`)."""
    return f'it did not stop within {timeout:g} s of SIGINT; {describe(pid, log)}'


def _size(log: Path | None) -> int:
    try:
        return log.stat().st_size if log is not None else 0
    except OSError:
        return 0
