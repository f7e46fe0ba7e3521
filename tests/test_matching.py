"""The nodes' reports of their matched peers (maglev_msgs_py.node.matching): the plant side
of a bring-up starts only once every writer has matched every reader the reports hold on
its topic, and every reader every writer."""
from __future__ import annotations

import pytest

from maglev_msgs_py.node import matching
from maglev_msgs_py.node.matching import Endpoint, RunPeers

W, R = 'writer', 'reader'


def _graph(plant_cmd_reader: int = 1, ctl_cmd_writer: int = 2) -> dict[str, list[Endpoint]]:
    return {
        'plant_sim': [Endpoint('/maglev/measurement', W, 2),
                      Endpoint('/maglev/command', R, plant_cmd_reader)],
        'observer': [Endpoint('/maglev/measurement', R, 1)],
        'controller': [Endpoint('/maglev/command', W, ctl_cmd_writer)],
        'recorder': [Endpoint('/maglev/measurement', R, 1), Endpoint('/maglev/command', R, 1)],
    }


def test_a_graph_matched_on_both_sides_of_every_link_has_nothing_unmatched():
    assert matching.unmatched(_graph()) == []


@pytest.mark.parametrize('graph, missing', [
    # the plant's reader has the controller's writer, not yet the other way round
    (_graph(ctl_cmd_writer=1), 'controller: writer of /maglev/command: matched 1 of 2'),
    (_graph(plant_cmd_reader=0), 'plant_sim: reader of /maglev/command: matched 0 of 1'),
])
def test_either_side_of_a_link_not_matched_is_named(graph, missing):
    assert matching.unmatched(graph) == [missing]


def test_more_peers_than_the_reports_hold_is_matched():
    """A reader the run does not know (`ros2 topic echo`) adds to a writer's count."""
    graph = _graph()
    graph['plant_sim'][0] = Endpoint('/maglev/measurement', W, 3)
    assert matching.unmatched(graph) == []


def test_the_plant_waits_for_every_named_node_then_starts_them(tmp_path):
    peers = RunPeers.from_env({matching.ENV_DIR: str(tmp_path),
                               matching.ENV_NODES: 'plant_sim,observer,controller,recorder'})
    graph = _graph(ctl_cmd_writer=1)
    for node in ('plant_sim', 'observer', 'controller'):
        matching.write_report(tmp_path, node, graph[node])
    assert peers.pending() == ['recorder: no report yet']
    matching.write_report(tmp_path, 'recorder', graph['recorder'])
    assert peers.pending() == ['controller: writer of /maglev/command: matched 1 of 2']
    matching.write_report(tmp_path, 'controller', _graph()['controller'])   # a new report
    assert peers.pending() == []
    assert not matching.started(tmp_path)
    peers.start()
    assert matching.started(tmp_path)


def test_without_a_bring_up_there_is_nothing_to_wait_for():
    assert RunPeers.from_env({}) is None
    assert RunPeers.from_env({matching.ENV_DIR: '/tmp/x'}) is None
