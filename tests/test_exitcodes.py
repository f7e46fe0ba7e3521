"""The node exit codes: one table, each code but 0 with its reason."""
import pytest

from maglev_msgs_py.exitcodes import REASONS, NodeExit, describe_exit


def test_every_failure_has_a_reason():
    assert set(REASONS) == set(NodeExit) - {NodeExit.OK}


@pytest.mark.parametrize('code, text', [
    (4, 'exit code 4: watchdog tripped: no command within watchdog_periods'),
    (NodeExit.ANOTHER_GRAPH, "exit code 7: another graph is on this run's topics"),
    (1, 'exit code 1'),
    (-9, 'killed by SIGKILL'),
    (-200, 'killed by signal 200'),
])
def test_describe_exit(code, text):
    assert describe_exit(code).startswith(text)
