"""Console entry points of the node executables: the stop handlers are in place before
the node's module is imported (maglev_msgs_py.node.stop)."""
from maglev_msgs_py.node.stop import guarded


def injector() -> int:
    return guarded('maglev_tools.nodes.injector')


def container() -> int:
    return guarded('maglev_tools.run.container')


def recorder() -> int:
    return guarded('maglev_tools.nodes.recorder')


def viewer() -> int:
    return guarded('maglev_tools.nodes.viewer')
