"""The shipped Foxglove layout parses, is the one maglev_tools.view.layout builds, and
every topic and field it names exists: in the contract (a JointState series at the index
of the channel it is labelled with) or among the viewer's channels."""
from __future__ import annotations

import json
import re

import pytest

from maglev_msgs_py import contract as c
from maglev_tools.run.graph import COMPOSABLE
from maglev_tools.view import layout
from maglev_tools.view.channels import PASS_THROUGH, TIMING, TIMING_KEYS, VIEW_CHANNELS

SHIPPED = layout.shipped()
DOC = json.loads(SHIPPED.read_text())
TOPICS = {p.name(): p.topic for p in PASS_THROUGH}
VIEW = {ch.resolved(): ch for ch in VIEW_CHANNELS}
WRENCH_FIELDS = {'wrench.force.y', 'wrench.torque.z'}      # the contract's load channels


def _split(path: str) -> tuple[str, str]:
    """'/maglev/measurement.position[0]' -> ('/maglev/measurement', 'position[0]')."""
    for topic in sorted([*TOPICS, *VIEW], key=len, reverse=True):
        if path.startswith(topic + '.'):
            return topic, path[len(topic) + 1:]
    raise AssertionError(f'{path}: no such topic in the contract or the viewer')


def _series():
    for panel, cfg in DOC['configById'].items():
        for s in cfg.get('paths', []):
            yield panel, s


def test_the_shipped_file_is_the_one_the_code_builds():
    assert SHIPPED.read_text() == layout.text(), \
        'write it again: python -m maglev_tools.view.layout ' \
        'src/maglev_tools/layouts/maglev-rig.json'


def test_every_panel_is_placed_and_every_placed_panel_is_configured():
    placed = []

    def walk(node):
        if isinstance(node, str):
            placed.append(node)
        else:
            assert node['direction'] in ('row', 'column') and 0 < node['splitPercentage'] < 100
            walk(node['first'])
            walk(node['second'])
    walk(DOC['layout'])
    assert sorted(placed) == sorted(DOC['configById'])
    assert {p.split('!')[0] for p in placed} == {'Plot', 'DiagnosticSummary', 'RawMessages'}


@pytest.mark.parametrize('panel, series', list(_series()), ids=lambda x: str(x)[:40])
def test_every_series_names_a_field_that_exists(panel, series):
    topic, field = _split(series['value'])
    if topic in TOPICS:
        t = TOPICS[topic]
        if t.msgtype == 'sensor_msgs/msg/JointState':
            m = re.fullmatch(r'position\[(\d+)\]', field)
            assert m, field
            assert t.channels[int(m[1])] == series['label'], (topic, field, series['label'])
        else:
            assert t is c.LOAD and field in WRENCH_FIELDS
    else:
        ch = VIEW[topic]
        if ch is TIMING:
            node, key = field.split('.')
            assert node in COMPOSABLE and key in TIMING_KEYS, field
        else:
            assert field in ch.field_names(), (topic, field)
    assert series['timestampMethod'] == 'receiveTime'    # a bag's log time, as live


def test_the_other_panels_name_served_topics():
    cfg = DOC['configById']
    assert cfg['DiagnosticSummary!diagnostics']['topicToRender'] in TOPICS
    assert cfg['RawMessages!context']['topicPath'] in VIEW


def test_figure_4_is_there():
    """The paper's panels: both positions with their rest, the four currents, commands
    with the limits."""
    values = {p: [s['value'] for s in cfg.get('paths', [])]
              for p, cfg in DOC['configById'].items()}
    assert '/maglev/view/zero_power.y_a' in values['Plot!positions']
    assert len(values['Plot!currents']) == 4
    assert '/maglev/view/limits.dv_max' in values['Plot!commands']


def test_docs_name_every_viewer_channel_and_field():
    from pathlib import Path
    doc = (Path(__file__).resolve().parent.parent / 'docs' / 'interfaces.md').read_text()
    part = doc.split("## The live viewer's channels", 1)[1]
    for ch in VIEW_CHANNELS:
        assert f'`{ch.resolved()}`' in part, ch.name
        for f in ch.field_names():
            assert f'`{f}`' in part, (ch.name, f)
    for p in PASS_THROUGH:
        assert f'`{p.name()}`' in part, p.name()
