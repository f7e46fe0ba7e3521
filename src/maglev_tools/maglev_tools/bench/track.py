"""The `track` benchmark (issue 21): the plant's step on a track and the offline loop on
it (no ROS)."""
from __future__ import annotations

from maglev_tools.bench.timing import median_time


def track_step(quick: bool = False) -> dict:
    """The plant step on a track (issue 21), compiled and Python, and the offline closed
    loop on it (`cruise`, 5 s); target: the compiled step within a fifth of the rig's
    period, so the simulator's tick keeps its realtime budget."""
    from maglev_controller.design import design, load_poles
    from maglev_controller.gains import gains_of
    from maglev_plant.rig import load_rig
    from maglev_plant.scenario import load_scenario
    from maglev_tools.analysis.offline import simulate
    from maglev_tools.bench.timing import track_step_us
    rig = load_rig()
    step = track_step_us(3 if quick else 5, 200 if quick else 1000)
    python = track_step_us(1, 20 if quick else 100, compiled=False)
    g = gains_of(design(rig, load_poles()))
    sc = load_scenario('cruise', rig)
    seconds = 1.0 if quick else 5.0
    wall = median_time(lambda: simulate(rig, g, sc, duration=seconds), 1 if quick else 3)
    return {'track_step_us': step, 'track_step_python_us': python,
            'track_offline_sim_s_per_wall_s': seconds / wall,
            'target_us': 0.2 * rig.period * 1e6}
