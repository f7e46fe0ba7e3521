"""The board emulator's scheduling (maglev_tools.run.env; no ROS): the normal policy,
niced, never SCHED_FIFO: it stands in for another computer, and at SCHED_FIFO it pushed
the realtime processes past the kernel's realtime budget."""
import os
import subprocess
import sys

from maglev_tools.run.env import EMULATOR_NICE, LOOP_NODES, emulator_preexec, emulator_prefix


def test_the_emulator_is_not_a_loop_process():
    assert 'board_emulator' not in LOOP_NODES
    assert emulator_prefix().split() == ['nice', '-n', str(EMULATOR_NICE)]


def test_the_emulator_child_runs_at_the_normal_policy_niced_where_we_may():
    out = subprocess.run([sys.executable, '-c', 'import os; print(os.sched_getscheduler(0), '
                          'os.getpriority(os.PRIO_PROCESS, 0))'], preexec_fn=emulator_preexec(),
                         capture_output=True, text=True, check=True).stdout.split()
    policy, nice = int(out[0]), int(out[1])
    assert policy == os.SCHED_OTHER
    ours = os.getpriority(os.PRIO_PROCESS, 0)
    assert nice == (EMULATOR_NICE if os.geteuid() == 0 else ours)
