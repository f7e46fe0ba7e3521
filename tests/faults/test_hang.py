"""A node that does not stop when asked is killed, and the run says where it hung: its
Python stack in its log, its threads' states (maglev_tools.run.hang)."""
from __future__ import annotations

import pytest
from rigprocs import start_script

from maglev_msgs_py.node.stop import DUMP_SIGNAL
from maglev_tools.run import hang
from maglev_tools.run.supervisor import stop_processes

# a node that ignores the stop request: stop.install() as every node does, then a loop
# that never checks it (a teardown stuck in a call that does not return)
STUCK = '''
from maglev_msgs_py.node import stop
stop.install()
import threading, time
threading.Thread(target=time.sleep, args=(60,), name='helper', daemon=True).start()
def stuck_in_teardown():
    while True:
        time.sleep(0.01)
print('ready', flush=True)
stuck_in_teardown()
'''


# a node that stops when asked, as every rig node does (its own handler: a process started
# from a non-interactive shell's background job inherits SIGINT ignored)
OBEYS = '''
from maglev_msgs_py.node import stop
stop.install()
import time
print('ready', flush=True)
while not stop.asked():
    time.sleep(0.01)
'''


def start(tmp_path, code: str, name: str):
    log = tmp_path / f'{name}.log'
    return start_script(log, code), log


def test_describe_names_the_main_thread_and_dumps_the_python_stack(tmp_path):
    proc, log = start(tmp_path, STUCK, 'controller')
    try:
        assert hang.catches(proc.pid, DUMP_SIGNAL)     # stop.install() registered it
        where = hang.describe(proc.pid, log)
    finally:
        proc.kill()
        proc.wait()
    assert where.startswith('main thread: python'), where
    assert f'Python stack in {log}' in where
    text = log.read_text()
    assert 'stuck_in_teardown' in text and 'Thread 0x' in text   # every Python thread
    assert proc.returncode == -9                 # the dump did not end it: the kill did


def test_a_node_that_ignores_sigint_is_killed_and_named(tmp_path):
    hung_proc, hung_log = start(tmp_path, STUCK, 'controller')
    ok_proc, ok_log = start(tmp_path, OBEYS, 'observer')
    procs = {'controller': hung_proc, 'observer': ok_proc}
    codes, hung = stop_processes(procs, {'controller': hung_log, 'observer': ok_log},
                                 timeout=5.0)
    assert codes == {'controller': -9, 'observer': 0}   # SIGINT we sent: a clean stop
    assert list(hung) == ['controller']
    assert hung['controller'].startswith('it did not stop within 5 s of SIGINT; main thread')
    assert 'stuck_in_teardown' in hung_log.read_text()


def test_a_process_without_the_dump_handler_is_not_sent_it(tmp_path):
    """The board emulator and the lifecycle helper do not install the handler: SIGUSR1's
    default action would end them, and the summary would blame the wrong signal."""
    proc, log = start(tmp_path, "print('ready', flush=True)\nimport time\ntime.sleep(60)",
                      'board_emulator')
    try:
        assert not hang.catches(proc.pid, DUMP_SIGNAL)
        where = hang.describe(proc.pid, log)
        assert proc.poll() is None                 # still alive: nothing was sent
        assert where.endswith('it wrote no Python stack'), where
    finally:
        proc.kill()
        proc.wait()


@pytest.mark.parametrize('pid', [0x7FFFFFF0])
def test_a_gone_process_has_no_threads_and_no_state(pid):
    assert hang.threads(pid) == [] and hang.state(pid) == ''
