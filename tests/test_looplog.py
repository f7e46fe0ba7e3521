"""runtime.LoopLog: the tick path's log lines reach rcutils without rclpy's caller lookup
(inspect.getframeinfo reads source files: ms per call on a busy machine)."""
import os
import subprocess
import sys

CHILD = r'''
import inspect
import rclpy
from rclpy.node import Node
from maglev_msgs_py.node.looplog import LoopLog

rclpy.init()
node = Node('looplog_test')
log = LoopLog(node)
def no_lookup(*a, **k):
    raise AssertionError('inspect.getframeinfo called')
inspect.getframeinfo = no_lookup          # rclpy's logger would call it
log.info('progress 1000/2000')
log.warn('simulator overrun at tick 5')
log.error('watchdog tripped at tick 7')
node.destroy_node()
rclpy.shutdown()
'''


def test_loop_log_lines_reach_the_console_without_a_caller_lookup():
    env = {**os.environ, 'RCUTILS_CONSOLE_OUTPUT_FORMAT': '[{severity}] [{name}]: {message}',
           'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    out = subprocess.run([sys.executable, '-c', CHILD], capture_output=True, text=True,
                         env=env, timeout=60)
    assert out.returncode == 0, out.stderr
    text = out.stdout + out.stderr
    assert '[INFO] [looplog_test]: progress 1000/2000' in text
    assert '[WARN] [looplog_test]: simulator overrun at tick 5' in text
    assert '[ERROR] [looplog_test]: watchdog tripped at tick 7' in text
