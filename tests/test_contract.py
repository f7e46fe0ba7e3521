"""Interface contract: conversions round-trip, bad messages are refused, docs list it all."""
import math
from pathlib import Path

import numpy as np
import pytest
from badmsg import mutate
from numpy.testing import assert_array_equal

from maglev_msgs_py import contract as c
from maglev_msgs_py.convert import (
    InterfaceError,
    command_from_msg,
    command_to_msg,
    innovation_from_msg,
    innovation_to_msg,
    load_from_msg,
    load_to_msg,
    measurement_from_msg,
    measurement_to_msg,
    ns_to_stamp,
    stamp_to_ns,
    state_from_msg,
    state_to_msg,
    truth_from_msg,
    truth_to_msg,
)
from maglev_msgs_py.types import Command, Innovation, Load, Measurement, StateEstimate, Truth

CASES = [
    (Measurement, measurement_to_msg, measurement_from_msg, 'values', 6),
    (StateEstimate, state_to_msg, state_from_msg, 'z', 8),
    (Innovation, innovation_to_msg, innovation_from_msg, 'values', 2),
    (Command, command_to_msg, command_from_msg, 'dv', 2),
    (Truth, truth_to_msg, truth_from_msg, 'x', 20),
]


@pytest.mark.parametrize('cls, to_msg, from_msg, field, n', CASES)
def test_round_trip(cls, to_msg, from_msg, field, n):
    rng = np.random.default_rng(n)
    sample = cls(1_234_567_891_011, rng.normal(size=n))
    back = from_msg(to_msg(sample))
    assert back.stamp_ns == sample.stamp_ns
    assert_array_equal(getattr(back, field), getattr(sample, field))


@pytest.mark.parametrize('cls, to_msg, from_msg, field, n', CASES)
def test_channel_names_are_in_the_message(cls, to_msg, from_msg, field, n):
    msg = to_msg(cls(0, np.zeros(n)))
    assert len(msg.name) == n and msg.header.frame_id == c.FRAME_ID


@pytest.mark.parametrize('cls, to_msg, from_msg, field, n', CASES)
@pytest.mark.parametrize('bad', ['nan', 'inf', 'short', 'names'])
def test_bad_messages_are_refused(cls, to_msg, from_msg, field, n, bad):
    msg = to_msg(cls(0, np.zeros(n)))
    mutate(msg, bad)
    with pytest.raises(InterfaceError):
        from_msg(msg)


def test_load_round_trip_and_refusals():
    msg = load_to_msg(Load(5_000_000, 100.0, -3.5))
    assert msg.header.frame_id == c.LOAD_FRAME_ID
    back = load_from_msg(msg)
    assert (back.stamp_ns, back.force_y, back.torque_z) == (5_000_000, 100.0, -3.5)
    msg.wrench.force.x = 1.0
    with pytest.raises(InterfaceError, match='only force.y and torque.z'):
        load_from_msg(msg)
    msg.wrench.force.x = 0.0
    msg.wrench.torque.z = math.nan
    with pytest.raises(InterfaceError, match='non-finite'):
        load_from_msg(msg)


def test_stamp_conversion_is_exact():
    for ns in (0, 1, 999_999_999, 1_000_000_000, 1_797_143_612_735_236_643):
        assert stamp_to_ns(ns_to_stamp(ns)) == ns


def test_resolve_names():
    assert c.resolve(c.MEASUREMENT) == '/maglev/measurement'
    assert c.resolve(c.MEASUREMENT, '/rig2') == '/rig2/measurement'
    assert c.resolve(c.CLOCK, '/rig2') == '/clock'


def test_docs_list_every_topic_of_the_contract():
    doc = (Path(__file__).resolve().parent.parent / 'docs' / 'interfaces.md').read_text()
    for t in c.ALL_TOPICS:
        assert f'`{c.resolve(t)}`' in doc, t.name
        assert f'`{t.msgtype}`' in doc, t.msgtype
        for ch in t.channels:
            assert f'`{ch}`' in doc or ch.startswith('i') or ch in ('force_y', 'torque_z'), ch


def test_every_topic_owner_is_a_node_of_the_graph(tmp_path):
    """Endpoint pinning takes each topic from contract.OWNERS: those must be the names the
    graph description gives its nodes (sim and hardware)."""
    from maglev_msgs_py import contract as c
    from maglev_tools.run.graph import RunOptions
    from maglev_tools.run.plan import prepare_run
    names = set()
    for plant, mode in (('sim', 'lockstep'), ('hardware', 'realtime')):
        plan = prepare_run(RunOptions(plant=plant, mode=mode, out=str(tmp_path / plant)))
        names |= {n for spec in plan.nodes for n in spec.node_names}
    owners = {n for names_ in c.OWNERS.values() for n in names_}
    assert owners <= names, owners - names
    assert set(c.OWNERS) == {t.name for t in c.RIG_TOPICS} | {c.CLOCK.name}


@pytest.mark.parametrize('stamps, taken', [
    ([0, 1, 2, 3], [True] * 4),
    ([0, 1, 10**12, 2, 3], [True, True, False, True, True]),       # one far ahead: refused
    ([0, 1, -5, 2], [True, True, False, True]),                    # negative
    ([0, 1, 5000, 5001, 5002, 5003], [True, True, False, False, True, True]),   # moved on
])
def test_a_stamp_far_ahead_is_refused_unless_the_stream_moved_on(stamps, taken):
    from maglev_msgs_py.stamps import AheadLimit
    lim = AheadLimit(period_ns=1, limit_ns=2000, resync=3)
    last, got = None, []
    for st in stamps:
        ok = lim.ok(last, st)
        got.append(ok)
        if ok:
            last = st if last is None else max(last, st)
    assert got == taken
    assert lim.refused == taken.count(False)


def test_a_hardware_run_publishes_no_truth_and_a_simulated_one_every_topic():
    assert c.only_other_plants('hardware') == {c.TRUTH.name}
    assert c.only_other_plants('sim') == frozenset()
    assert c.only_other_plants('unknown') == frozenset()
    assert set(c.PLANT_NODE.values()) == set(c.PLANT_NODES)
