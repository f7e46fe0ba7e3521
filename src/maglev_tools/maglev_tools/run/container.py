"""`maglev_tools container NODE [NODE ...]`: rig nodes composed in one process.

The Python counterpart of a ROS 2 component container: the same node classes, names,
topics and parameters as their own executables, in one context and one spin loop
(:func:`maglev_msgs_py.node.runtime.run`). Messages between them are delivered inside the
process (Fast DDS intra-process delivery) instead of crossing to another process: on a
2-core machine every woken reader process costs the publisher ~0.1 ms
(docs/benchmarks.md). Parameters are per node (``/**/observer: ros__parameters: ...`` in
the params file); do not remap ``__node``. For example::

    ros2 run maglev_tools container observer controller --ros-args -r __ns:=/maglev \\
        --params-file runs/<run>/params/observer+controller.yaml
"""
from __future__ import annotations

import importlib
import sys

from maglev_msgs_py.exitcodes import NodeExit
from maglev_msgs_py.node.runtime import run
from maglev_plant import jit
from maglev_tools.run.graph import COMPOSABLE


def node_classes(names: list[str]) -> list[type]:
    """The node classes of ``names`` (ValueError for a name that cannot be composed)."""
    bad = [n for n in names if n not in COMPOSABLE]
    if bad or not names:
        raise ValueError(f'container: cannot compose {", ".join(bad) or "nothing"}; '
                         f'composable nodes: {", ".join(COMPOSABLE)}')
    out = []
    for n in names:
        module, cls = COMPOSABLE[n].split(':')
        out.append(getattr(importlib.import_module(module), cls))
    return out


def main(args: list[str] | None = None) -> int:
    argv = sys.argv[1:] if args is None else args
    names = argv[:argv.index('--ros-args')] if '--ros-args' in argv else list(argv)
    names = [n for n in names if n not in ('-h', '--help')]   # run() prints the help
    try:
        classes = node_classes(names)
    except ValueError as exc:
        print(f'[FATAL] {exc}', file=sys.stderr, flush=True)
        return NodeExit.START_UP
    return run(classes, args, warm=jit.warm)


if __name__ == '__main__':
    sys.exit(main())
