"""The plant side's ``horizon_feedback_gain`` parameter, declared alike by the simulator
and the hardware driver (maglev_plant.horizon_feedback)."""
from __future__ import annotations

from maglev_msgs_py.node.params import declare


def declare_feedback_gain(node) -> list[float]:
    """Declare ``horizon_feedback_gain`` on ``node`` and return its 12 values."""
    return list(declare(
        node, 'horizon_feedback_gain', [0.0] * 12, 'plant-side feedback while the plant '
        'runs on the command horizon: 12 gains, rows dv_a, dv_b over the deviation of the '
        'measurement from what the horizon expected, [di_a, di_b, vy_a, vy_b, y_a, y_b] '
        '[V/A, V*s/m, V/m] (the law\'s own: plant_side_gain of its K); all 0: the horizon '
        'as sent; `maglev run` and the launch file: the run\'s gains',
        why='the run\'s gains file decides it'))
