"""The live viewer's core without ROS: its address, the decimation, the records it derives
from the rig's topics, and the Foxglove server and MCAP file it writes them to, read back
by a client speaking the Foxglove protocol."""
from __future__ import annotations

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from maglev_msgs_py import contract as c
from maglev_plant.rig import load_rig
from maglev_plant.statics import RestPredictor
from maglev_tools.bag.columns import STORE
from maglev_tools.view.address import ViewAddressError, parse_address
from maglev_tools.view.channels import (
    LIMITS,
    PASS_THROUGH,
    TIMING,
    VIEW_CHANNELS,
    ZERO_POWER,
    pass_through,
    ros2_schema,
)
from maglev_tools.view.client import FoxgloveClient
from maglev_tools.view.model import Decimator, ViewModel
from maglev_tools.view.sink import ViewChannels

T = STORE.types
MS = 1_000_000


def _header(st: int, frame: str = c.FRAME_ID):
    return T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
        sec=st // 10**9, nanosec=st % 10**9), frame_id=frame)


def joint(topic: c.Topic, st: int, values) -> bytes:
    return bytes(STORE.serialize_cdr(T['sensor_msgs/msg/JointState'](
        header=_header(st), name=list(topic.channels), position=np.asarray(values, float),
        velocity=np.zeros(0), effort=np.zeros(0)), topic.msgtype))


def load(st: int, force_y: float, torque_z: float = 0.0) -> bytes:
    V = T['geometry_msgs/msg/Vector3']
    return bytes(STORE.serialize_cdr(T['geometry_msgs/msg/WrenchStamped'](
        header=_header(st, c.LOAD_FRAME_ID), wrench=T['geometry_msgs/msg/Wrench'](
            force=V(x=0.0, y=force_y, z=0.0), torque=V(x=0.0, y=0.0, z=torque_z))),
        c.LOAD.msgtype))


def diagnostics(st: int, node: str, **values: str) -> bytes:
    KV, S = T['diagnostic_msgs/msg/KeyValue'], T['diagnostic_msgs/msg/DiagnosticStatus']
    return bytes(STORE.serialize_cdr(T['diagnostic_msgs/msg/DiagnosticArray'](
        header=_header(st), status=[S(level=0, name=f'maglev/{node}', message='ok',
                                      hardware_id='maglev_rig',
                                      values=[KV(key=k, value=v) for k, v in values.items()])]),
        c.DIAGNOSTICS.msgtype))


@pytest.mark.parametrize('text, expect', [
    ('127.0.0.1:8765', ('127.0.0.1', 8765)), (':0', ('127.0.0.1', 0)),
    ('9000', ('127.0.0.1', 9000)), ('0.0.0.0:8765', ('0.0.0.0', 8765)),
    ('[::1]:8765', ('::1', 8765))])
def test_addresses(text, expect):
    assert parse_address(text) == expect


@pytest.mark.parametrize('text, says', [('localhost:8765', 'IP address'),
                                        ('127.0.0.1:70000', 'not 0-65535'),
                                        ('127.0.0.1:port', 'HOST:PORT')])
def test_bad_addresses_name_the_value_and_the_fix(text, says):
    with pytest.raises(ViewAddressError, match=says) as e:
        parse_address(text)
    assert repr(text) in str(e.value)


def test_decimation_keeps_the_first_sample_of_each_period_and_starts_over_after_a_restart():
    d = Decimator(20 * MS)                                 # 50 Hz
    kept = [k for k in range(1000) if d(k * MS)]
    assert kept == list(range(0, 1000, 20))
    # a late start keeps the first sample, then the grid (the same samples in every run)
    d2 = Decimator(20 * MS)
    assert [k for k in range(7, 100) if d2(k * MS)] == [7, 20, 40, 60, 80]
    assert d(0) and d(1 * MS) is False                    # the plant started again


def test_the_model_passes_decimated_topics_and_derives_the_rest_and_the_limits():
    rig = load_rig()
    m = ViewModel(rig, rate_hz=100.0, dv_limit=90.0)
    out = []
    for k in range(50):
        st = k * MS
        out += m.take('measurement', joint(c.MEASUREMENT, st, [0, 0, 3, 3, 3, 3]), st)
        out += m.take('load', load(st, 100.0), st)
        out += m.take('command', joint(c.COMMAND, st, [1.0, -1.0]), st)
        out += m.take('command_horizon', b'ignored', st)        # not served
    by = {}
    for r in out:
        by.setdefault(r.channel, []).append(r)
    assert [len(by[n]) for n in ('/maglev/measurement', '/maglev/load', '/maglev/command')] \
        == [5, 5, 5]                                        # every 10 ms of 50 ms
    rests = [r.data for r in by[ZERO_POWER.resolved()]]
    assert rests[0]['model'] == 'linear'                  # the load just came
    assert {r['model'] for r in rests[1:]} == {'nonlinear'}   # it holds: the true rest
    want = RestPredictor(rig)(100.0, 0.0)
    assert_allclose([rests[-1]['y_a'], rests[-1]['y_b'], rests[-1]['y']],
                    [want.y_a, want.y_b, want.y])
    assert rests[-1]['force_y'] == 100.0 and rests[-1]['sample_time'] == pytest.approx(0.04)
    limits = by[LIMITS.resolved()][-1].data
    assert (limits['dv_max'], limits['dv_min']) == (90.0, -90.0)
    assert limits['stop'] == rig.stops.lateral
    assert m.undecodable == 0


def test_timing_carries_every_numeric_diagnostic_by_node_and_bad_bytes_are_counted():
    m = ViewModel(load_rig())
    [passed, timing] = m.take('/diagnostics', diagnostics(
        5 * MS, 'plant_sim', latency_p99_us='812.5', realtime='yes', mode='lockstep'), 7)
    assert passed.channel == '/diagnostics' and passed.log_ns == 7
    assert timing.channel == TIMING.resolved()
    assert timing.data['plant_sim'] == {'level': 0.0, 'latency_p99_us': 812.5, 'realtime': 1.0}
    assert m.take('load', b'\x00\x01\x00\x00garbage', 8) == []
    assert m.take('/diagnostics', b'\x00\x01', 9) == []
    assert m.undecodable == 2


def test_channels_are_named_in_the_namespace_and_schemas_are_the_bags():
    ch = ViewChannels('/lab/rig_2')
    names = set(ch.channels)
    assert '/lab/rig_2/measurement' in names and '/diagnostics' in names
    assert '/lab/rig_2/view/zero_power' in names
    assert len(names) == len(PASS_THROUGH) + len(VIEW_CHANNELS)
    assert ros2_schema('sensor_msgs/msg/JointState').startswith('std_msgs/Header header')


@pytest.mark.parametrize('plant, truth', [(None, True), ('sim', True), ('hardware', False)])
def test_the_truth_is_served_only_where_the_simulator_publishes_it(plant, truth):
    passed = {p.topic.name for p in pass_through(plant)}
    assert (c.TRUTH.name in passed) == truth
    assert {p.topic.name for p in PASS_THROUGH} - passed <= {c.TRUTH.name}   # nothing else
    assert ('/maglev/truth' in ViewChannels(passed=pass_through(plant)).channels) == truth


@pytest.mark.parametrize('plant', ['sim', 'hardware'])
def test_a_replayed_bag_has_the_channels_its_plant_side_published(plant, tmp_path):
    from mcap.reader import make_reader

    from maglev_controller.design import design, load_poles
    from maglev_controller.gains import gains_of
    from maglev_plant.scenario import load_scenario
    from maglev_tools.analysis.offline import simulate
    from maglev_tools.bag.synthetic import offline_bag
    from maglev_tools.view.replay import replay
    rig = load_rig()
    res = simulate(rig, gains_of(design(rig, load_poles())), load_scenario('step100'),
                   duration=0.2)
    bag = tmp_path / 'bag'
    hardware = plant == 'hardware'
    offline_bag(bag, rig, res, len(res.t), {'plant': plant, 'mode': 'realtime',
                                            'duration_s': '0.2', 'rate_hz': '1000.0'})
    done = replay(bag, tmp_path / 'view.mcap')
    with open(done.path, 'rb') as f:
        topics = {ch.topic for ch in make_reader(f).get_summary().channels.values()}
    assert '/maglev/measurement' in topics
    # even with truth messages in it, a bag of the hardware gets no truth channel
    assert ('/maglev/truth' in topics) == (not hardware)
    assert ('/maglev/truth' in done.records) == (not hardware)


def test_a_foxglove_client_gets_the_channels_schemas_and_records():
    channels = ViewChannels()
    server = channels.serve('127.0.0.1', 0)
    try:
        m = ViewModel(load_rig())
        with FoxgloveClient(f'ws://127.0.0.1:{server.port}') as client:
            ads = client.by_topic()
            assert set(ads) == set(channels.channels)
            meas = ads['/maglev/measurement']
            assert (meas['encoding'], meas['schemaEncoding'], meas['schemaName']) == \
                ('cdr', 'ros2msg', 'sensor_msgs/msg/JointState')
            assert meas['schema'] == ros2_schema('sensor_msgs/msg/JointState')
            zp = ads[ZERO_POWER.resolved()]
            assert zp['encoding'] == 'json' and zp['schemaEncoding'] == 'jsonschema'
            assert json.loads(zp['schema']) == ZERO_POWER.json_schema()
            client.subscribe(['/maglev/measurement', ZERO_POWER.resolved()])
            # the server applies a subscription asynchronously: log until one arrives
            got = []
            for k in range(200):
                channels.log(m.take('measurement', joint(c.MEASUREMENT, k * 20 * MS,
                                                         [1e-3, 2e-3, 3, 3, 3, 3]), 1000 + k))
                channels.log(m.take('load', load(k * 20 * MS, 50.0), 1000 + k))
                got += client.messages(lambda ms: len(ms) >= 1, timeout=0.05)
                if len({g.topic for g in got}) == 2:
                    break
            got += client.messages(lambda ms: False, timeout=0.3)
        meas_msgs = [g for g in got if g.topic == '/maglev/measurement']
        assert_allclose(meas_msgs[-1].data.position, [1e-3, 2e-3, 3, 3, 3, 3])
        assert meas_msgs[-1].log_ns >= 1000
        rest = [g.data for g in got if g.topic == ZERO_POWER.resolved()][-1]
        assert rest['force_y'] == 50.0 and rest['model'] == 'nonlinear'
    finally:
        server.stop()


def test_a_client_that_vanishes_leaves_the_server_serving_the_next():
    channels = ViewChannels()
    server = channels.serve('127.0.0.1', 0)
    m = ViewModel(load_rig())
    try:
        gone = FoxgloveClient(f'ws://127.0.0.1:{server.port}').__enter__()
        gone.subscribe(['/maglev/measurement'])
        gone.abort()                              # no closing handshake
        for k in range(50):                       # the server writes into the dead socket
            channels.log(m.take('measurement', joint(c.MEASUREMENT, k * 20 * MS,
                                                     [0, 0, 3, 3, 3, 3]), k))
        with FoxgloveClient(f'ws://127.0.0.1:{server.port}') as client:
            client.subscribe(['/maglev/measurement'])
            got = []
            for k in range(50, 400):
                channels.log(m.take('measurement', joint(c.MEASUREMENT, k * 20 * MS,
                                                         [0, 0, 3, 3, 3, 3]), k))
                got += client.messages(lambda ms: len(ms) >= 1, timeout=0.05)
                if len(got) >= 3:
                    break
        assert len(got) >= 3
    finally:
        server.stop()


def test_a_busy_port_is_a_clear_error():
    first = ViewChannels().serve('127.0.0.1', 0)
    try:
        with pytest.raises(ValueError, match=f'cannot serve the viewer on 127.0.0.1:{first.port}'):
            ViewChannels().serve('127.0.0.1', first.port)
    finally:
        first.stop()
