"""Real-time scheduling of a node process, thread by thread (no rclpy).

Only two kinds of thread run at SCHED_FIFO: the thread that runs the spin loop (the
loop's tick and its messages), and the DDS threads that deliver our data to it
(Fast DDS's shared-memory reception threads ``dds.shm.<port>``, its event thread
``dds.ev.<n>``, and our own helpers named ``maglev.*``: the stall detector). Every
other thread (DDS discovery and its sender, the SHM watchdog, numeric libraries' workers)
stays at normal priority.

Why not the whole process (``chrt -f`` before exec, as this project did until session 6):
a thread that busy-waits at SCHED_FIFO is never preempted by a thread of equal priority,
so on a 2-core machine two such threads can starve everything else. Seen here: a
controller's main thread and its DDS discovery sender spun at 100 % for ten minutes at
start-up, with both cores taken (docs/benchmarks.md, "Stalls").

A process that enters real time also holds the CPU wake-up latency request at 0 us
(``/dev/cpu_dma_latency``, the kernel's PM QoS interface; ``cyclictest`` does the same):
it keeps idle CPUs out of deep sleep states. Measured on this VM, 15 s realtime runs:
64 % of commands on time without it, 98 % with it (docs/benchmarks.md).

The priority comes from the environment (``MAGLEV_RT_PRIORITY``), set by ``maglev run``
and by the launch file for the loop's processes, so a node needs no parameter for it.
"""
from __future__ import annotations

import os
import struct
import threading
from dataclasses import dataclass, field
from pathlib import Path

ENV = 'MAGLEV_RT_PRIORITY'
PM_QOS = Path('/dev/cpu_dma_latency')
# thread-name prefixes promoted with the loop thread: DDS's shared-memory reception (our data),
# its event thread (heartbeats and acknowledgements of the reliable writers: it takes the
# writers' locks, so at normal priority it could hold up the loop behind normal load), and
# our own helper threads, all named maglev.* (the stall detector)
DATA_THREADS = ('dds.shm.', 'dds.ev.', 'maglev.')
SKIP = ('dds.shm.wdog',)       # the SHM watchdog: housekeeping, stays normal


class RealtimeConfigError(ValueError):
    """MAGLEV_RT_PRIORITY is not a SCHED_FIFO priority."""


@dataclass
class RealtimeReport:
    """What :func:`enter_realtime` did: the loop thread's priority and the promoted threads
    by name (empty ``error``: all as asked)."""

    priority: int
    loop_thread: int = 0
    promoted: list[str] = field(default_factory=list)
    error: str = ''
    wakeup_latency: str = ''      # the PM QoS request held, or why not

    def summary(self) -> str:
        if self.error:
            return f'real-time scheduling not applied: {self.error}'
        names = ', '.join(self.promoted) or 'none'
        return (f'SCHED_FIFO {self.priority}: the spin thread (tid {self.loop_thread}) and '
                f'the DDS data threads [{names}]; all other threads at normal priority; '
                f'CPU wake-up latency: {self.wakeup_latency}')


def requested(env: dict[str, str] | None = None) -> int | None:
    """The priority asked for in ``MAGLEV_RT_PRIORITY`` (None: unset or 0, normal)."""
    text = (os.environ if env is None else env).get(ENV, '').strip()
    if not text:
        return None
    try:
        prio = int(text)
    except ValueError:
        raise RealtimeConfigError(f'{ENV}={text!r}: write an integer 1-99 (SCHED_FIFO '
                                  'priority) or 0 for normal scheduling') from None
    if not 0 <= prio <= 99:
        raise RealtimeConfigError(f'{ENV}={prio}: SCHED_FIFO priorities are 1-99 '
                                  '(0: normal scheduling)')
    return prio or None


def permitted() -> bool:
    """True if this process may use SCHED_FIFO (root, CAP_SYS_NICE or an rtprio limit):
    tried on the calling thread and undone."""
    try:
        old = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        os.sched_setscheduler(0, old[0], old[1])
        return True
    except OSError:
        return False


def threads(pid: int | str = 'self') -> dict[int, str]:
    """Thread id -> thread name of process ``pid`` (from /proc)."""
    out = {}
    for task in Path(f'/proc/{pid}/task').iterdir():
        try:
            out[int(task.name)] = (task / 'comm').read_text().strip()
        except OSError:          # the thread ended meanwhile
            continue
    return out


def enter_realtime(priority: int, data_threads: tuple[str, ...] = DATA_THREADS
                   ) -> RealtimeReport:
    """Put the calling thread and this process's DDS data threads at SCHED_FIFO
    ``priority``. Call it from the spin thread once the nodes are built (start-up work such
    as a gain design or a kernel compile stays at normal priority). On Linux,
    ``sched_setscheduler(tid)`` acts on one thread only."""
    rep = RealtimeReport(priority, loop_thread=threading.get_native_id())
    param = os.sched_param(priority)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, param)
    except OSError as exc:
        rep.error = (f'{exc.strerror} (run as root, grant CAP_SYS_NICE, or raise the rtprio '
                     'limit; unset MAGLEV_RT_PRIORITY for normal scheduling)')
        return rep
    rep.wakeup_latency = hold_wakeup_latency(0)
    for tid, name in sorted(threads().items()):
        if tid == rep.loop_thread or name.startswith(SKIP):
            continue
        if name.startswith(data_threads):
            try:
                os.sched_setscheduler(tid, os.SCHED_FIFO, param)
                rep.promoted.append(name)
            except OSError:
                continue        # ended meanwhile
    return rep


_PM_QOS_HELD: list = []     # the open request: the kernel keeps it while the file is open


def hold_wakeup_latency(microseconds: int = 0, path: Path = PM_QOS) -> str:
    """Ask the kernel (PM QoS) to keep every CPU's wake-up latency at most
    ``microseconds`` for as long as this process lives; returns what was done, for the
    log. Without permission or without the device, the run goes on (slower wake-ups)."""
    if _PM_QOS_HELD:
        return f'{microseconds} us requested (held)'
    try:
        fh = open(path, 'wb', buffering=0)
        fh.write(struct.pack('i', microseconds))
    except OSError as exc:
        return f'not requested ({path}: {exc.strerror}); idle CPUs may wake slowly'
    _PM_QOS_HELD.append(fh)
    return f'{microseconds} us requested ({path}, held while the process runs)'


def leave_realtime(report: RealtimeReport) -> None:
    """Back to normal priority, the calling thread and the threads :func:`enter_realtime`
    promoted: a node's shutdown (DDS teardown, waits for other threads) runs at normal
    priority, as its start-up does, so a thread of it that waits at SCHED_FIFO cannot keep
    a normal-priority thread it waits for off both cores."""
    param = os.sched_param(0)
    names = set(report.promoted)
    for tid, name in threads().items():
        if tid == report.loop_thread or name in names:
            try:
                os.sched_setscheduler(tid, os.SCHED_OTHER, param)
            except OSError:
                continue


def name_this_thread(name: str) -> None:
    """Give the calling thread its OS name (``/proc/.../comm``, 15 bytes), e.g. so that
    :func:`enter_realtime` finds it among the data threads."""
    import ctypes
    try:
        ctypes.CDLL(None).prctl(15, name.encode()[:15], 0, 0, 0)   # PR_SET_NAME
    except (OSError, AttributeError):
        pass                    # not Linux: the name is cosmetic there


def policy_of(tid: int) -> tuple[str, int]:
    """('SCHED_FIFO', 50) or ('SCHED_OTHER', 0) of thread ``tid``."""
    pol = os.sched_getscheduler(tid)
    names = {os.SCHED_FIFO: 'SCHED_FIFO', os.SCHED_RR: 'SCHED_RR',
             os.SCHED_OTHER: 'SCHED_OTHER'}
    return names.get(pol, str(pol)), os.sched_getparam(tid).sched_priority
