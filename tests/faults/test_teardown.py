"""A node whose DDS teardown does not return (seen three times: ``destroy_node()`` running
in Fast DDS for good after the node's work was done) ends by its own deadline, with its
Python stacks in its log; the bring-up counts it as done, not failed. A node that failed
keeps its exit code: no deadline is armed for it (maglev_msgs_py.node.teardown)."""
from __future__ import annotations

import signal
import subprocess
from types import SimpleNamespace

import pytest
from rigprocs import fresh_env, start_script

from maglev_msgs_py.exitcodes import TEARDOWN_HUNG, NodeExit, describe_exit, failed
from maglev_tools.analysis.completeness import EXIT_INCOMPLETE
from maglev_tools.run.ending import finish_run
from maglev_tools.run.supervisor import stop_processes

DEADLINE_S = 2.0

# a rig-style node (runtime.run) whose destroy_node() blocks in native code with the GIL
# held, as the hung Fast DDS call did: nothing in Python can run meanwhile
STUCK_NODE = '''
import ctypes, sys
from maglev_msgs_py.node import stop, teardown
stop.install()
teardown.TEARDOWN_S = {deadline}
from rclpy.node import Node
from maglev_msgs_py.node.runtime import StopNode, run

class Stuck(Node):
    def __init__(self):
        super().__init__('stuck')
        self.create_timer(0.05, self.tick)
        print('ready', flush=True)

    def tick(self):
        if {fail}:
            raise StopNode(4)

    def destroy_node(self):
        ctypes.PyDLL(None).sleep(60)
        super().destroy_node()

sys.exit(run(Stuck))
'''


def start(tmp_path, fail: bool):
    log = tmp_path / 'stuck.log'
    code = STUCK_NODE.format(deadline=DEADLINE_S, fail=fail)
    return start_script(log, code, env=fresh_env()), log


def test_a_teardown_that_does_not_return_ends_by_its_deadline_with_the_stacks(tmp_path):
    proc, log = start(tmp_path, fail=False)
    codes, hung = stop_processes({'injector': proc}, {'injector': log}, timeout=60.0)
    assert codes == {'injector': TEARDOWN_HUNG} and not hung   # not killed by the bring-up
    text = log.read_text()
    assert 'Timeout (' in text and 'in destroy_node' in text, text   # where it hung


def test_a_node_that_failed_keeps_its_exit_code_no_deadline(tmp_path):
    proc, log = start(tmp_path, fail=True)
    try:
        with pytest.raises(subprocess.TimeoutExpired):
            proc.wait(DEADLINE_S + 3.0)          # stuck: no deadline was armed
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert 'Timeout (' not in log.read_text()


def test_teardown_hung_is_no_failure_and_is_named(tmp_path, capsys):
    assert TEARDOWN_HUNG == -signal.SIGALRM
    assert not failed(TEARDOWN_HUNG) and not failed(0) and not failed(None)
    assert failed(NodeExit.WATCHDOG) and failed(-signal.SIGKILL) and failed(1)
    assert describe_exit(TEARDOWN_HUNG).startswith('its work was done and delivered')
    plan = SimpleNamespace(run_dir=tmp_path)          # no bag here: the record is incomplete
    logs = {'injector': tmp_path / 'injector.log'}
    assert finish_run(plan, {'injector': TEARDOWN_HUNG, 'plant_sim': 0}, logs) == EXIT_INCOMPLETE
    err = capsys.readouterr().err
    assert 'note: node injector: its work was done and delivered' in err
    assert 'failed' not in err.split('note:')[0]
    assert finish_run(plan, {'injector': 1, 'plant_sim': 0}, logs) == 1
    assert 'node injector failed (exit code 1)' in capsys.readouterr().err
