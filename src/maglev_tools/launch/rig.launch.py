"""`ros2 launch maglev_tools rig.launch.py [NAME:=VALUE ...]`: the run `maglev run` makes.

The arguments are `maglev run`'s options (`ros2 launch maglev_tools rig.launch.py
--show-args` lists them with their descriptions), e.g.
    ros2 launch maglev_tools rig.launch.py scenario:=step100 mode:=lockstep duration:=6
Everything else lives in maglev_tools.run.launching.
"""
from maglev_tools.run.launching import generate_launch_description  # noqa: F401
