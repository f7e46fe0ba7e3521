"""Wire form: our template bytes are the standard serialization (rclpy reads them as the
message ``*_to_msg`` builds), and reading bytes gives what ``*_from_msg`` gives, on the
template fast path and on the generic path alike (other publishers' bytes)."""
import math

import numpy as np
import pytest
from badmsg import mutate
from geometry_msgs.msg import WrenchStamped
from numpy.testing import assert_array_equal
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from maglev_msgs_py import contract as c
from maglev_msgs_py import convert as cv
from maglev_msgs_py import wire
from maglev_msgs_py.types import Command, Innovation, Load, Measurement, StateEstimate, Truth

CASES = [
    (c.MEASUREMENT, Measurement, cv.measurement_to_msg, cv.measurement_to_wire, 'values'),
    (c.STATE, StateEstimate, cv.state_to_msg, cv.state_to_wire, 'z'),
    (c.INNOVATION, Innovation, cv.innovation_to_msg, cv.innovation_to_wire, 'values'),
    (c.COMMAND, Command, cv.command_to_msg, cv.command_to_wire, 'dv'),
    (c.TRUTH, Truth, cv.truth_to_msg, cv.truth_to_wire, 'x'),
]
STAMPS = [0, 1, 999_999_999, 1_797_143_612_735_236_643]


def _sample(topic, cls, seed=0, stamp=1_234_567_891_011):
    return cls(stamp, np.random.default_rng(seed).normal(size=len(topic.channels)))


def _same_joint(a: JointState, b: JointState) -> None:
    assert a.header == b.header
    assert list(a.name) == list(b.name)
    assert_array_equal(a.position, b.position)
    assert len(a.velocity) == len(b.velocity) == 0 and len(a.effort) == len(b.effort) == 0


@pytest.mark.parametrize('topic, cls, to_msg, to_wire, field', CASES)
@pytest.mark.parametrize('stamp', STAMPS)
def test_wire_bytes_are_the_message_rclpy_reads(topic, cls, to_msg, to_wire, field, stamp):
    sample = _sample(topic, cls, stamp=stamp)
    _same_joint(deserialize_message(to_wire(sample), JointState), to_msg(sample))


@pytest.mark.parametrize('topic, cls, to_msg, to_wire, field', CASES)
def test_wire_round_trip_takes_the_fast_path(topic, cls, to_msg, to_wire, field):
    sample = _sample(topic, cls, seed=3)
    raw = to_wire(sample)
    assert cv._JOINT_WIRE[topic.name].decode(raw) is not None     # the template matched
    stamp, values = cv._from_wire(topic, raw)
    assert stamp == sample.stamp_ns
    assert_array_equal(values, getattr(sample, field))


@pytest.mark.parametrize('topic, cls, to_msg, to_wire, field', CASES)
@pytest.mark.parametrize('how', ['none', 'nan', 'inf', 'short', 'names', 'no_names',
                                 'velocity', 'frame'])
def test_other_publishers_bytes_read_as_from_msg(topic, cls, to_msg, to_wire, field, how):
    """rclpy's serialization of any message: the same value or the same refusal."""
    msg = to_msg(_sample(topic, cls, seed=5))
    mutate(msg, how)
    from_msg = {c.MEASUREMENT.name: cv.measurement_from_msg, c.STATE.name: cv.state_from_msg,
                c.INNOVATION.name: cv.innovation_from_msg, c.COMMAND.name: cv.command_from_msg,
                c.TRUTH.name: cv.truth_from_msg}[topic.name]
    raw = serialize_message(msg)
    try:
        want = from_msg(msg)
    except cv.InterfaceError as exc:
        with pytest.raises(cv.InterfaceError) as got:
            cv._from_wire(topic, raw)
        assert str(got.value) == str(exc)
        return
    stamp, values = cv._from_wire(topic, raw)
    assert stamp == want.stamp_ns
    assert_array_equal(values, getattr(want, field))


@pytest.mark.parametrize('bad', [math.nan, math.inf])
def test_non_finite_values_on_the_fast_path_are_refused(bad):
    v = np.zeros(6)
    v[2] = bad
    with pytest.raises(cv.InterfaceError, match=r"non-finite value in \['i_1'\]"):
        cv.measurement_from_wire(cv.measurement_to_wire(Measurement(0, v)))


@pytest.mark.parametrize('raw', [b'', b'\x00\x01\x00\x00', b'\x00\x01\x00\x00' + b'\xff' * 9])
def test_unreadable_bytes_are_an_interface_error(raw):
    with pytest.raises(cv.InterfaceError, match='command: not a valid JointState'):
        cv.command_from_wire(raw)


def test_wrong_length_for_the_template_is_refused():
    with pytest.raises(ValueError, match='expected 2 values'):
        cv.command_to_wire(Command(0, np.zeros(3)))


def test_load_wire():
    w = Load(5_000_000, 100.0, -3.5)
    raw = cv.load_to_wire(w)
    msg = deserialize_message(raw, WrenchStamped)
    assert msg == cv.load_to_msg(w)
    assert cv._LOAD_WIRE.decode(raw) is not None
    assert cv.load_from_wire(raw) == w
    assert cv.load_from_wire(serialize_message(msg)) == w
    msg.wrench.force.x = 1.0
    with pytest.raises(cv.InterfaceError, match='only force.y and torque.z'):
        cv.load_from_wire(serialize_message(msg))
    with pytest.raises(cv.InterfaceError, match='non-finite'):
        cv.load_from_wire(cv.load_to_wire(Load(0, math.nan, 0.0)))


@pytest.mark.parametrize('stamp', STAMPS)
def test_clock_wire(stamp):
    raw = cv.clock_to_wire(stamp)
    assert deserialize_message(raw, Clock).clock == cv.ns_to_stamp(stamp)
    assert cv.clock_from_wire(raw) == stamp
    assert cv.clock_from_wire(serialize_message(Clock(clock=cv.ns_to_stamp(stamp)))) == stamp


def test_many_messages_decode_at_once_with_the_same_template():
    """What the bag reader does (maglev_tools.bag.topics): one numpy operation over many
    messages of a topic, with the template the node published them with."""
    samples = [_sample(c.TRUTH, Truth, seed=k, stamp=k * 1_000_000) for k in range(5)]
    rows = np.array([np.frombuffer(cv.truth_to_wire(s), np.uint8) for s in samples])
    st, pos, match = wire.for_topic(c.TRUTH.name).decode_rows(rows)
    assert match.all()
    assert_array_equal(st, [s.stamp_ns for s in samples])
    assert_array_equal(pos, np.array([s.x for s in samples]))
