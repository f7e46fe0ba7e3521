"""The one topic decoder of the bag reader (maglev_tools.bag.topics): the wire templates
for what matches them, rosbags for the rest, the same result either way."""
from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from maglev_msgs_py import wire
from maglev_msgs_py.contract import COMMAND_CHANNELS
from maglev_tools.bag.columns import STORE
from maglev_tools.bag.mcapfile import ChannelMessages
from maglev_tools.bag.topics import OTHER_CHANNELS, TopicDecoder


def _joint_state(stamp_s: int, names, position, frame_id='maglev_rig', velocity=()) -> bytes:
    T = STORE.types
    m = T['sensor_msgs/msg/JointState'](
        header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
            sec=stamp_s, nanosec=7), frame_id=frame_id),
        name=list(names), position=np.array(position, dtype=float),
        velocity=np.array(velocity, dtype=float), effort=np.array([], dtype=float))
    return bytes(STORE.serialize_cdr(m, 'sensor_msgs/msg/JointState'))


def test_off_layout_messages_take_the_generic_path_with_the_same_result():
    """Only messages of the topic's exact template are decoded in one numpy operation; the
    others (another frame id, a velocity, other names) go through rosbags one by one, with
    the same result as all of them going that way, in receive order."""
    raws = [_joint_state(i, COMMAND_CHANNELS, [i * 1.5, -i * 0.5],
                         frame_id='maglev_xyz' if i == 4 else 'maglev_rig',
                         velocity=[0.5, 0.5] if i == 6 else ())
            for i in range(10)]
    raws.append(_joint_state(10, ['other', 'names'], [1.0, 2.0]))
    tpl = wire.for_topic('command')
    same = [len(r) == tpl.size for r in raws]
    rows = np.array([np.frombuffer(r, np.uint8) for r, ok in zip(raws, same) if ok])
    assert tpl.decode_rows(rows)[2].sum() == 8          # 4, 6 and the other names: not
    batch = ChannelMessages.of(list(range(1000, 1011)), raws)
    fast = TopicDecoder('command', 'sensor_msgs/msg/JointState')
    slow = TopicDecoder('command', 'sensor_msgs/msg/JointState', vectorised=False)
    a, b = fast.batch(batch, []), slow.batch(batch, [])
    assert list(a.receive_ns) == list(range(1000, 1010)) == list(b.receive_ns)
    assert_allclose(a.values, [[i * 1.5, -i * 0.5] for i in range(10)], rtol=0, atol=0)
    assert_allclose(b.values, a.values, rtol=0, atol=0)
    assert list(a.stamp_ns) == [i * 10**9 + 7 for i in range(10)] == list(b.stamp_ns)
    assert fast.warnings() == slow.warnings() == ['command: 1 messages with other channels '
                                                  'skipped'] and fast.skipped[OTHER_CHANNELS]


def test_a_bag_with_another_frame_id_is_still_decoded_at_once(monkeypatch):
    """Another recorder's frame id: the template with that frame id (no message one by
    one through rosbags), the values as rosbags reads them."""
    raws = [_joint_state(i, COMMAND_CHANNELS, [i, -i], frame_id='their_rig') for i in range(50)]
    batch = ChannelMessages.of(list(range(50)), raws)
    fast = TopicDecoder('command', 'sensor_msgs/msg/JointState')
    calls = []
    monkeypatch.setattr(fast, 'deserialize', lambda raw: calls.append(raw))
    a = fast.batch(batch, [])
    assert calls == [] and wire.frame_id(raws[0]) == 'their_rig'
    b = TopicDecoder('command', 'sensor_msgs/msg/JointState', vectorised=False).batch(batch, [])
    assert_allclose(a.values, b.values, rtol=0, atol=0)
    assert list(a.stamp_ns) == list(b.stamp_ns)
