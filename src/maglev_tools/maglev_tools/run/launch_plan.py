"""What `ros2 launch maglev_tools rig.launch.py` starts, without launch: one launch_ros
``Node`` action's arguments per process of the graph description (maglev_tools.run.graph),
with the environment `maglev run` gives the same process (runenv.py)."""
from __future__ import annotations

from typing import Any

from maglev_tools.run.ending import STOP_TIMEOUT
from maglev_tools.run.env import can_realtime, node_env, realtime_env
from maglev_tools.run.graph import gate_env
from maglev_tools.run.plan import RunPlan


def node_actions(plan: RunPlan, network: bool = False, priority: bool = True,
                 base_env: dict[str, str] | None = None) -> list[dict[str, Any]]:
    """Keyword arguments of ``launch_ros.actions.Node`` for each process of ``plan``, in
    start order. A composed process keeps its nodes' own names (its parameters file names
    each of them); every process is labelled by the node(s) it runs."""
    fifo = priority and can_realtime()
    env = node_env(network, base_env)
    return [dict(package=s.package, executable=s.executable, arguments=list(s.arguments),
                 name=None if s.members else s.name, exec_name=s.name,
                 namespace=plan.namespace, parameters=[str(s.params_file)],
                 additional_env={**env, **realtime_env(s.node_names, fifo, plan.mode),
                                 **gate_env(plan.run_dir, s, plan.nodes)},
                 output='screen', sigterm_timeout=str(STOP_TIMEOUT), sigkill_timeout='5')
            for s in plan.nodes]
