"""The Foxglove layout shipped with the project, built from the contract and the viewer's
channels (so a series can only name a channel that exists, at the index it has).

The shipped file is ``maglev_tools/layouts/maglev-rig.json`` (installed to
share/maglev_tools/layouts); after a change here write it again with
``python -m maglev_tools.view.layout src/maglev_tools/layouts/maglev-rig.json``
(tests/test_view_layout.py checks the two agree). Panels: the paper's Figure 4 (positions
with their zero-power rest, coil currents, commands against their limits), the load, the
observer innovation, the loop timing, the diagnostics and the run context. Everything but
the viewer's own channels (the zero-power rest, the limits, the timing, the context) is a
rig topic, so those panels show a recorded bag as they show the rig live; ``maglev bag
view BAG`` writes the viewer's channels for a bag too.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from maglev_msgs_py import contract as c
from maglev_plant.paths import share_path
from maglev_tools.view.channels import CONTEXT, LIMITS, TIMING, ZERO_POWER

NAME = 'maglev-rig.json'


def _joint(topic: c.Topic, channel: str) -> dict:
    """A series of one JointState channel: its index in the contract's order."""
    return _series(f'{c.resolve(topic)}.position[{topic.channels.index(channel)}]', channel)


def _series(path: str, label: str) -> dict:
    return {'value': path, 'enabled': True, 'timestampMethod': 'receiveTime', 'label': label}


def _view(channel, field: str, label: str) -> dict:
    return _series(f'{channel.resolved()}.{field}', label)


def _plot(title: str, paths: list[dict]) -> dict:
    return {'paths': paths, 'foxglovePanelTitle': title, 'showLegend': True,
            'legendDisplay': 'floating', 'showXAxisLabels': True, 'showYAxisLabels': True,
            'isSynced': True, 'xAxisVal': 'timestamp', 'followingViewWidth': 10}


def panels() -> dict[str, dict]:
    """The panels by Foxglove panel id ('Type!name')."""
    m, cmd = c.MEASUREMENT, c.COMMAND
    return {
        'Plot!positions': _plot('Positions [m] and the zero-power rest', [
            _joint(m, 'y_a'), _joint(m, 'y_b'),
            _view(ZERO_POWER, 'y_a', 'rest y_a'), _view(ZERO_POWER, 'y_b', 'rest y_b')]),
        'Plot!currents': _plot('Coil currents [A]', [_joint(m, f'i_{k}') for k in range(1, 5)]),
        'Plot!commands': _plot('Commands [V] and their limits', [
            _joint(cmd, 'dv_a'), _joint(cmd, 'dv_b'),
            _view(LIMITS, 'dv_max', 'dv_max'), _view(LIMITS, 'dv_min', 'dv_min')]),
        'Plot!load': _plot('Load at the centre of gravity [N, N*m]', [
            _series(f'{c.resolve(c.LOAD)}.wrench.force.y', 'force_y'),
            _series(f'{c.resolve(c.LOAD)}.wrench.torque.z', 'torque_z')]),
        'Plot!innovation': _plot('Observer innovation [m]', [
            _joint(c.INNOVATION, 'y_a'), _joint(c.INNOVATION, 'y_b')]),
        'Plot!timing': _plot('Loop timing: sensor to command [us]', [
            _view(TIMING, f'{node}.{key}', f'{node} {key}')
            for node in c.PLANT_NODES for key in ('latency_p50_us', 'latency_p99_us')]),
        'DiagnosticSummary!diagnostics': {'topicToRender': c.DIAGNOSTICS.name, 'minLevel': 0,
                                          'pinnedIds': [], 'hardwareIdFilter': '',
                                          'sortByLevel': True},
        'RawMessages!context': {'topicPath': CONTEXT.resolved(), 'diffEnabled': False,
                                'diffMethod': 'custom', 'diffTopicPath': '',
                                'showFullMessageForDiff': False, 'expansion': 'all'},
    }


def _split(direction: str, first, second, percent: float = 50.0) -> dict:
    return {'direction': direction, 'first': first, 'second': second,
            'splitPercentage': percent}


def build() -> dict:
    """The layout document (Foxglove's exported-layout format)."""
    figure4 = _split('column', 'Plot!positions',
                     _split('column', 'Plot!currents', 'Plot!commands'), 100 / 3)
    side = _split('column', _split('column', 'Plot!load', 'Plot!innovation'),
                  _split('column', 'Plot!timing',
                         _split('row', 'DiagnosticSummary!diagnostics', 'RawMessages!context',
                                60)), 50)
    return {'configById': panels(), 'globalVariables': {}, 'userNodes': {},
            'playbackConfig': {'speed': 1.0}, 'layout': _split('row', figure4, side, 60)}


def text() -> str:
    return json.dumps(build(), indent=2) + '\n'


def shipped() -> Path:
    """The installed layout file (share/maglev_tools/layouts), else the source tree's."""
    return share_path('maglev_tools', 'layouts', NAME)


if __name__ == '__main__':
    if len(sys.argv) > 1:
        Path(sys.argv[1]).write_text(text())
    else:
        sys.stdout.write(text())
