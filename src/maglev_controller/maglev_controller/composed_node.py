"""`maglev_controller estimator_controller`: the observer and the controller composed in one
process (one context, one spin loop).

The same two nodes, names, topics and parameters as the separate executables; only the
process boundary goes: the state message from observer to controller is delivered inside
the process (Fast DDS intra-process delivery) instead of crossing to another process. This
takes one inter-process hop and one process wake-up off the sensor-to-command path
(docs/benchmarks.md). Parameters are per node (``/**/observer``, ``/**/controller`` in the
parameters file), so do not remap ``__node`` for this executable.
"""
from __future__ import annotations

from maglev_msgs_py.runtime import run

from .controller_node import ControllerNode
from .observer_node import ObserverNode


def main(args=None) -> int:
    return run((ObserverNode, ControllerNode), args)
