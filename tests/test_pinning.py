"""maglev_msgs_py.node.pinning.Pins: which publishers a node takes a topic from (no ROS: the
graph is a function here), and how refused messages are named."""
from __future__ import annotations

import pytest

from maglev_msgs_py.node.pinning import OWNER_UNDISCOVERED, UNKNOWN_NODE, Pins

TOPIC = '/maglev/command'
OWNER, ROGUE, LATE = b'o' * 16, b'r' * 16, b'l' * 16


class Graph:
    """The publishers of TOPIC as discovery knows them, changed by the test."""

    def __init__(self) -> None:
        self.endpoints = [('/maglev', 'controller', OWNER)]
        self.queries = 0

    def __call__(self, topic: str):
        self.queries += 1
        return list(self.endpoints)


@pytest.fixture
def clock():
    now = [0.0]
    return now


@pytest.fixture
def pins(clock):
    graph = Graph()
    p = Pins(graph, clock=lambda: clock[0])
    p.pin(TOPIC, '/maglev', ('controller',))
    p.graph = graph
    return p


def test_the_owner_is_taken_and_a_foreign_node_is_refused_by_name(pins, clock):
    assert pins.accept(TOPIC, OWNER)
    pins.graph.endpoints.append(('/maglev', 'rogue', ROGUE))
    clock[0] += 1.0
    assert not pins.accept(TOPIC, ROGUE)
    assert not pins.accept(TOPIC, ROGUE)             # known now: no second graph query
    assert pins.report() == {'command from /maglev/rogue': 2}
    assert pins.unverified == 0


@pytest.mark.parametrize('namespace, name', [('/other', 'controller'), ('/maglev', 'observer')])
def test_the_owners_name_in_another_namespace_or_another_node_is_foreign(pins, clock,
                                                                         namespace, name):
    pins.graph.endpoints.append((namespace, name, ROGUE))
    clock[0] += 1.0
    assert not pins.accept(TOPIC, ROGUE)
    assert pins.report() == {f'command from {namespace}/{name}': 1}


def test_an_unnamed_publisher_is_refused_then_named_by_settle(pins, clock):
    pins.graph.endpoints.append(('/maglev', UNKNOWN_NODE, LATE))   # discovery: no name yet
    clock[0] += 1.0
    assert not pins.accept(TOPIC, LATE)
    assert not pins.accept(TOPIC, LATE)
    assert pins.unverified == 2 and pins.report() == {}
    assert pins.settle() == []                       # still unnamed: nothing to say
    pins.graph.endpoints[-1] = ('/maglev', 'rogue', LATE)
    assert pins.settle() == [(TOPIC, LATE, '/maglev/rogue', 2)]
    assert pins.unverified == 0 and pins.report() == {'command from /maglev/rogue': 2}


def test_an_owner_refused_before_discovery_knew_it_is_named_so(pins, clock):
    pins.graph.endpoints = []
    clock[0] += 1.0
    assert not pins.accept(TOPIC, OWNER)
    pins.graph.endpoints = [('/maglev', 'controller', OWNER)]
    assert pins.settle() == [(TOPIC, OWNER, OWNER_UNDISCOVERED, 1)]
    assert pins.accept(TOPIC, OWNER)


def test_unknown_publishers_query_the_graph_at_most_every_refresh_interval(pins, clock):
    pins.graph.endpoints.append(('/maglev', UNKNOWN_NODE, LATE))
    clock[0] += 1.0
    before = pins.graph.queries
    for _ in range(100):
        pins.accept(TOPIC, LATE)
    assert pins.graph.queries == before + 1
