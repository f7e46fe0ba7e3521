"""The exit codes of the rig's node processes (no ROS): one table for the nodes that end
with them and for `maglev run` and the launch file, which name them in their summary."""
from __future__ import annotations

import signal
from enum import IntEnum


class NodeExit(IntEnum):
    """Why a node process ended."""

    OK = 0
    START_UP = 2            # a bad parameter, file or argument: nothing ran
    NO_GRAPH = 3            # the plant side's peers did not come up within start_timeout
    WATCHDOG = 4            # stop_after_trip after a watchdog trip
    RECORDING_FAILED = 5    # the recorder could not write (disk or I/O)
    TICK_FAILED = 6         # the simulator's realtime tick raised (traceback in its log)
    ANOTHER_GRAPH = 7       # another graph on this run's topics


REASONS = {
    NodeExit.START_UP: 'start-up error',
    NodeExit.NO_GRAPH: 'the graph did not come up',
    NodeExit.WATCHDOG: 'watchdog tripped: no command within watchdog_periods',
    NodeExit.RECORDING_FAILED: 'recording failed (disk or I/O)',
    NodeExit.TICK_FAILED: "the simulator's realtime tick failed (traceback in its log)",
    NodeExit.ANOTHER_GRAPH: "another graph is on this run's topics (named in its log)",
}


# a node whose work ended well and was delivered, but whose DDS teardown did not return:
# its own deadline ended it (maglev_msgs_py.node.teardown). Not a failure of the run
TEARDOWN_SIGNAL = signal.SIGALRM
TEARDOWN_HUNG = -TEARDOWN_SIGNAL


def failed(code: int | None) -> bool:
    """True for an exit code that says the node failed (not for a process still running,
    ``None``, nor for :data:`TEARDOWN_HUNG`: that node's work was done)."""
    return code not in (None, 0, TEARDOWN_HUNG)


def describe_exit(code: int) -> str:
    """'exit code 4: watchdog tripped ...' or 'killed by SIGKILL'."""
    if code == TEARDOWN_HUNG:
        return ('its work was done and delivered, but its DDS teardown did not return: '
                f'its teardown deadline ended it ({TEARDOWN_SIGNAL.name}; the Python stacks '
                'are at the end of its log)')
    if code < 0:
        try:
            return f'killed by {signal.Signals(-code).name}'
        except ValueError:
            return f'killed by signal {-code}'
    reason = REASONS.get(code)
    return f'exit code {code}' + (f': {reason}' if reason else '')
