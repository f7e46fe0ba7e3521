"""Console entry points of the node executables: the stop handlers are in place before
the node's module is imported (maglev_msgs_py.node.stop)."""
from maglev_msgs_py.node.stop import guarded


def observer() -> int:
    return guarded('maglev_controller.observer_node')


def controller() -> int:
    return guarded('maglev_controller.controller_node')
