"""`ros2 launch maglev_tools rig.launch.py` on a full ROS install.

A thin reader of maglev_tools.graph: the same run preparation (run folder, gains,
parameter files) and the same node list as `maglev run`. Arguments mirror its flags:
    ros2 launch maglev_tools rig.launch.py scenario:=step100 mode:=lockstep duration:=6
compose:=observer,controller runs those nodes in one `maglev_tools container` process.
priority:=true (default) gives the loop's processes MAGLEV_RT_PRIORITY=50 and the recorder 10
where this user may (as `maglev run` does): each puts its spin thread and its DDS data
threads at SCHED_FIFO once built (maglev_msgs_py.rtsched; docs/benchmarks.md).
"""
import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from maglev_msgs_py import parent
from maglev_tools.bringup import can_realtime, prepare_run, realtime_env
from maglev_tools.graph import RunOptions

ARGUMENTS = {'plant': 'sim', 'mode': 'lockstep', 'rig': '', 'scenario': 'step100', 'rate': '',
             'duration': '', 'out': '', 'seed': '0', 'gains': '', 'poles': '',
             'compose': '', 'priority': 'true'}


def _number(text: str) -> float | None:
    """A launch argument as a number; '' (not given) is None."""
    return float(text) if text.strip() else None


def _nodes(context, *args, **kwargs):
    v = {k: LaunchConfiguration(k).perform(context) for k in ARGUMENTS}
    plan = prepare_run(RunOptions(plant=v['plant'], mode=v['mode'], rig=v['rig'],
                                  scenario=v['scenario'], rate=_number(v['rate']),
                                  duration=_number(v['duration']), out=v['out'],
                                  seed=int(v['seed']), gains=v['gains'], poles=v['poles'],
                                  compose=tuple(n for n in v['compose'].split(',') if n)))
    fifo = v['priority'].lower() in ('true', '1', 'yes') and can_realtime()
    # a composed process keeps its nodes' own names (its parameters file names them)
    return [Node(package=s.package, executable=s.executable, arguments=s.arguments,
                 name=None if s.members else s.name,
                 additional_env={**realtime_env(s.node_names, fifo),
                                 parent.ENV: str(os.getpid())},   # die with the launch
                 namespace=plan.namespace, parameters=[str(s.params_file)], output='screen')
            for s in plan.nodes]


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(k, default_value=d) for k, d in ARGUMENTS.items()]
        + [OpaqueFunction(function=_nodes)])
