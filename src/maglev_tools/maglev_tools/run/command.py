"""`maglev run` (and `ros2 run maglev_tools rig`): its parser, and the first thing it does.

The graph check (run.occupied) is on the start-up's critical path: every node waits at its
start gate for its answer, which takes its own start and 1.5 s of looking. So the command
starts it before it imports the rest of the bring-up (the supervisor, the run folder's
design with numpy): this module and what it imports are light.
"""
from __future__ import annotations

from maglev_tools.run.env import child_env
from maglev_tools.run.occupied import start_occupancy_check
from maglev_tools.run.options import add_arguments, choose


def add_parser(sub) -> None:
    p = sub.add_parser('run', help='start the whole graph, record a bag, print a summary')
    add_arguments(p)
    p.add_argument('--quiet', action='store_true', help='no progress bar')

    def _run(a) -> int:
        choice = choose(vars(a))
        check = start_occupancy_check(child_env(choice.network), choice.options.namespace)
        try:
            from maglev_tools.run.supervisor import run
        except BaseException:
            check.kill()
            check.wait()
            raise
        return run(choice.options, choice.network, a.quiet, choice.priority, check=check)
    p.set_defaults(func=_run)
