"""Console entry points of the node executables: the stop handlers are in place before
the node's module is imported (maglev_msgs_py.node.stop)."""
from maglev_msgs_py.node.stop import guarded


def plant_sim() -> int:
    return guarded('maglev_plant.sim_node')


def hardware_driver() -> int:
    return guarded('maglev_plant.hardware_node')
