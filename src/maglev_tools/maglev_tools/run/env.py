"""The environment and the scheduling of the run's processes (no rclpy): what every node's
environment gets (localhost discovery, the domain, the discovery profile, dying with the
bring-up) and which processes run at SCHED_FIFO, at what priority."""
from __future__ import annotations

import os

from maglev_msgs_py import discovery
from maglev_msgs_py.node import parent, rtsched


def node_env(network: bool = False, base: dict[str, str] | None = None) -> dict[str, str]:
    """What every node's environment gets on top of ``base`` (default: ours): localhost-only
    discovery unless ``network``, the domain, the discovery timing (maglev_msgs_py.discovery),
    unbuffered output, and our pid to die with."""
    base = os.environ if base is None else base
    env = {'ROS_DOMAIN_ID': base.get('ROS_DOMAIN_ID', '42'), 'PYTHONUNBUFFERED': '1',
           'PYTHONFAULTHANDLER': base.get('PYTHONFAULTHANDLER', '1'),  # a crash leaves its stack
           parent.ENV: str(os.getpid())}   # each node dies with us (maglev_msgs_py.node.parent)
    env.update(discovery.profile_env(base))   # discovery in < 1 s, not ~3 s
    if not network:
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    elif base.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST') in ('', 'LOCALHOST'):
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'   # env.sh's default would undo it
    return env


def child_env(network: bool = False) -> dict[str, str]:
    """Environment of every node: ours with :func:`node_env`."""
    return {**os.environ, **node_env(network)}


RT_PRIORITY = 50        # SCHED_FIFO priority of the loop's processes


RECORDER_PRIORITY = 10  # realtime: below the loop, above everything else


# the processes of the loop. In lockstep the plant waits for the injector's load too, so it
# is on the critical path; at one priority, no loop process preempts another when it wakes
# it with a message (docs/benchmarks.md: lockstep 1.0x -> 1.5x)
LOOP_NODES = frozenset({'plant_sim', 'hardware_driver', 'observer', 'controller', 'injector'})

# The board emulator stands in for the board, another computer on a rig. At SCHED_FIFO its
# ~30 % of a CPU came on top of the graph's realtime processes (145-180 %) and passed the
# kernel's realtime budget (190 % of 2 CPUs, cpu.realtime_share_limit): the kernel then
# held every realtime task, the latency probe too, for up to 50 ms of each second (the
# probe's max 43-52 ms in 10 of 10 hardware runs; 1.5 and 8.2 ms in 2 of 2 with the
# emulator at the normal policy; docs/benchmarks.md, twenty-second session). So it runs
# at the normal policy, niced ahead of the machine's other normal processes.
EMULATOR_NICE = -10


def emulator_preexec():
    """For the board emulator's child before exec: niceness :data:`EMULATOR_NICE` where
    we may (normal policy, never SCHED_FIFO)."""
    def lower_niceness() -> None:
        try:
            os.setpriority(os.PRIO_PROCESS, 0, EMULATOR_NICE)
        except (PermissionError, OSError):
            pass   # not root: the emulator runs at the default niceness
    return lower_niceness


def emulator_prefix() -> str:
    """The same for a process launch starts (GNU ``nice`` runs the command anyway, with
    a warning, where it may not lower the niceness)."""
    return f'nice -n {EMULATOR_NICE}'


def realtime_env(names: tuple[str, ...], priority: bool = True,
                 mode: str = 'realtime') -> dict[str, str]:
    """Environment of the ROS process that runs the nodes ``names`` in a run of ``mode``:
    MAGLEV_RT_PRIORITY for the loop's processes and the recorder. The node then puts only
    its spin thread and its DDS data threads at SCHED_FIFO once it is built
    (:mod:`maglev_msgs_py.node.rtsched`), not the whole process: a busy-waiting DDS thread
    at SCHED_FIFO starved this 2-core machine."""
    prio = fifo_priority(names, mode) if priority else None
    return {rtsched.ENV: str(prio)} if prio else {}


def fifo_priority(names: tuple[str, ...], mode: str = 'realtime') -> int | None:
    """SCHED_FIFO priority of the process that runs the nodes ``names`` (None: normal).

    In realtime the recorder runs below the loop: the loop has deadlines, the recorder
    catches up from the writers' history. In lockstep nothing has a deadline and the plant
    does not wait for the recorder, so the recorder runs at the loop's priority: below it, a
    loop busy on both cores of a loaded machine left the recorder 5.5 s behind, past the
    writers' history (contract.SAMPLE_HISTORY), and the record lost samples."""
    if set(names) & LOOP_NODES:
        return RT_PRIORITY
    if 'recorder' not in names:
        return None
    return RT_PRIORITY if mode == 'lockstep' else RECORDER_PRIORITY


def can_realtime() -> bool:
    """True if this process may use SCHED_FIFO (see :func:`rtsched.permitted`)."""
    return rtsched.permitted()
