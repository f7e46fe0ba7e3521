"""Conversions between the typed samples and ROS messages, with input validation.

``from_msg`` functions raise :class:`InterfaceError` for wrong channel names or lengths and
for NaN/Inf values, so a node can reject a message, count it and keep running.

The nodes publish and take the rig topics in wire form (``*_to_wire``/``*_from_wire``:
serialized bytes, :mod:`maglev_msgs_py.wire`), which skips rclpy's message objects on the
1 kHz path. ``from_wire`` reads bytes off our template with the generic deserializer, so
it accepts and rejects exactly what ``from_msg`` does.
"""
from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from . import contract as c
from . import wire
from .types import (
    Command,
    CommandHorizon,
    Innovation,
    Load,
    Measurement,
    SensorStatus,
    StateEstimate,
    Truth,
)


class InterfaceError(ValueError):
    """A message does not follow the interface contract."""


def stamp_to_ns(t: Time) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def ns_to_stamp(ns: int) -> Time:
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def _joint(stamp_ns: int, names: tuple[str, ...], values) -> JointState:
    msg = JointState()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = c.FRAME_ID
    msg.name = list(names)
    msg.position = [float(v) for v in values]
    return msg


def _values(msg: JointState, names: tuple[str, ...], what: str) -> np.ndarray:
    _frame(msg, c.FRAME_ID, what)
    if len(msg.position) != len(names):
        raise InterfaceError(f'{what}: expected {len(names)} values {names}, got '
                             f'{len(msg.position)}')
    if msg.name and tuple(msg.name) != names:
        raise InterfaceError(f'{what}: channel names {tuple(msg.name)} != {names}')
    return _finite(np.array(msg.position, dtype=float), names, what)


def _all_finite(v: np.ndarray) -> bool:
    """No NaN or infinity in ``v``. A NaN or an infinity makes the sum non-finite; only
    then look value by value (a sum that overflows from finite values passes there). A
    Python sum over a few values is ~10x quicker than numpy's reductions (1 kHz, every hop)."""
    vals = v.ravel().tolist()
    return math.isfinite(sum(vals)) or all(math.isfinite(x) for x in vals)


def _finite(v: np.ndarray, names: tuple[str, ...], what: str) -> np.ndarray:
    if not _all_finite(v):
        bad = [n for n, x in zip(names, v.tolist()) if not math.isfinite(x)]
        raise InterfaceError(f'{what}: non-finite value in {bad}')
    return v


def _frame(msg, frame_id: str, what: str) -> None:
    """The contract's frame id, or InterfaceError."""
    if msg.header.frame_id != frame_id:
        raise InterfaceError(f'{what}: frame_id {msg.header.frame_id!r}; the contract says '
                             f'{frame_id!r}')


def _deserialize(raw: bytes, msg_type, what: str):
    try:
        return deserialize_message(raw, msg_type)
    except Exception as exc:   # rclpy raises several types for bytes it cannot read
        raise InterfaceError(f'{what}: not a valid {msg_type.__name__} message '
                             f'({type(exc).__name__}: {exc})') from None


_JOINT_WIRE = {t.name: wire.joint_state(t.channels, c.FRAME_ID)
               for t in (c.MEASUREMENT, c.STATE, c.INNOVATION, c.COMMAND, c.TRUTH, c.PROBE)}
_LOAD_WIRE = wire.wrench_stamped(c.LOAD_FRAME_ID)
_CLOCK_WIRE = wire.ClockWire()


def _to_wire(topic: c.Topic, stamp_ns: int, values) -> bytes:
    return _JOINT_WIRE[topic.name].encode(stamp_ns, values)


def _from_wire(topic: c.Topic, raw: bytes) -> tuple[int, np.ndarray]:
    what = topic.name
    got = _JOINT_WIRE[topic.name].decode(raw)
    if got is None:                      # another layout: the generic path, same checks
        msg = _deserialize(raw, JointState, what)
        return stamp_to_ns(msg.header.stamp), _values(msg, topic.channels, what)
    return got[0], _finite(got[1], topic.channels, what)


def measurement_to_wire(m: Measurement) -> bytes:
    return _to_wire(c.MEASUREMENT, m.stamp_ns, m.values)


def measurement_from_wire(raw: bytes) -> Measurement:
    return Measurement(*_from_wire(c.MEASUREMENT, raw))


def state_to_wire(s: StateEstimate) -> bytes:
    return _to_wire(c.STATE, s.stamp_ns, s.z)


def state_from_wire(raw: bytes) -> StateEstimate:
    return StateEstimate(*_from_wire(c.STATE, raw))


def innovation_to_wire(i: Innovation) -> bytes:
    return _to_wire(c.INNOVATION, i.stamp_ns, i.values)


def command_to_wire(cmd: Command) -> bytes:
    return _to_wire(c.COMMAND, cmd.stamp_ns, cmd.dv)


def command_from_wire(raw: bytes) -> Command:
    return Command(*_from_wire(c.COMMAND, raw))


def probe_to_wire(probe: Command) -> bytes:
    """The probe's part of a command (contract.PROBE): the same fields as a command."""
    return _to_wire(c.PROBE, probe.stamp_ns, probe.dv)


MAX_HORIZON_POINTS = 10_000


_HORIZON_NAMES = (c.COMMAND_CHANNELS, c.COMMAND_CHANNELS + c.HORIZON_EXPECTED_CHANNELS)


class _HorizonWires:
    """Templates of the command horizon, one per layout: joint names (with or without the
    expected measurements) and point times (the publisher's configuration; a receiver
    learns it from the first message of a layout). A sender that passes the same times
    array every time (the controller) finds its template by identity."""

    def __init__(self) -> None:
        self.by_key: dict[tuple, wire.TrajectoryWire] = {}
        self.last: wire.TrajectoryWire | None = None
        self._last_times: object = None

    def get(self, times_ns, expected: bool) -> wire.TrajectoryWire:
        if times_ns is self._last_times and self.last is not None \
                and _has_expected(self.last) == expected:
            return self.last
        key = (expected, tuple(int(t) for t in times_ns))
        w = self.by_key.get(key)
        if w is None:
            if len(self.by_key) > 16:
                self.by_key.clear()
            w = self.by_key[key] = wire.TrajectoryWire(_HORIZON_NAMES[expected], c.FRAME_ID,
                                                       key[1])
        self.last = w
        # identity is safe only for an array nobody changes in place (the controller's own)
        self._last_times = times_ns if getattr(times_ns, 'flags', None) is not None \
            and not times_ns.flags.writeable else None
        return w


_HORIZON_WIRES = _HorizonWires()


def _has_expected(w: wire.TrajectoryWire) -> bool:
    """The layout carries the expected measurements (six joints, not two)."""
    return w.m == len(_HORIZON_NAMES[1])


def command_horizon_to_wire(h: CommandHorizon) -> bytes:
    expected = h.expected is not None
    w = _HORIZON_WIRES.get(h.offsets_ns, expected)
    return w.encode(h.stamp_ns, np.hstack([h.dv, h.expected]) if expected else h.dv)


def command_horizon_from_wire(raw: bytes) -> CommandHorizon:
    w = _HORIZON_WIRES.last
    got = w.decode(raw) if w is not None else None
    if got is None:
        from trajectory_msgs.msg import JointTrajectory
        h = command_horizon_from_msg(_deserialize(raw, JointTrajectory, 'command_horizon'))
        _HORIZON_WIRES.get(h.offsets_ns, h.expected is not None)   # this layout, for next time
        return h
    what = 'command_horizon'
    if not _all_finite(got[1]):
        raise InterfaceError(f'{what}: non-finite value in the points')
    if w.n and not w.times_increase:            # the layout's times, checked once
        raise InterfaceError(f'{what}: {_TIMES_RULE}')
    pos = got[1]
    if _has_expected(w):
        return CommandHorizon(got[0], w.times_array, pos[:, :2].copy(), pos[:, 2:].copy())
    return CommandHorizon(got[0], w.times_array, pos)


def command_horizon_to_msg(h: CommandHorizon):
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    msg = JointTrajectory()
    msg.header.stamp = ns_to_stamp(h.stamp_ns)
    msg.header.frame_id = c.FRAME_ID
    expected = h.expected is not None
    msg.joint_names = list(_HORIZON_NAMES[expected])
    rows = np.hstack([h.dv, h.expected]) if expected else h.dv
    for t, row in zip(h.offsets_ns, rows):
        sec, nsec = divmod(int(t), 1_000_000_000)
        msg.points.append(JointTrajectoryPoint(positions=[float(v) for v in row],
                                               time_from_start=Duration(sec=sec, nanosec=nsec)))
    return msg


def command_horizon_from_msg(msg) -> CommandHorizon:
    what = 'command_horizon'
    _frame(msg, c.FRAME_ID, what)
    names = tuple(msg.joint_names)
    if names not in _HORIZON_NAMES:
        raise InterfaceError(f'{what}: joint_names {names} are neither {_HORIZON_NAMES[0]} '
                             f'nor {_HORIZON_NAMES[1]}')
    m = len(names)
    if len(msg.points) > MAX_HORIZON_POINTS:
        raise InterfaceError(f'{what}: {len(msg.points)} points; at most '
                             f'{MAX_HORIZON_POINTS}')
    pos = np.zeros((len(msg.points), m))
    times = np.zeros(len(msg.points), dtype=np.int64)
    for j, p in enumerate(msg.points):
        if len(p.positions) != m:
            raise InterfaceError(f'{what}: point {j} has {len(p.positions)} positions, '
                                 f'expected {m} ({", ".join(names)})')
        pos[j] = p.positions
        times[j] = int(p.time_from_start.sec) * 1_000_000_000 + int(p.time_from_start.nanosec)
    return _horizon(stamp_to_ns(msg.header.stamp), times, pos[:, :2],
                    pos[:, 2:] if m > 2 else None)


def _horizon(stamp_ns: int, times_ns: np.ndarray, dv: np.ndarray,
             expected: np.ndarray | None = None) -> CommandHorizon:
    what = 'command_horizon'
    if not _all_finite(dv) or (expected is not None and not _all_finite(expected)):
        raise InterfaceError(f'{what}: non-finite value in the points')
    if len(times_ns) and (times_ns[0] <= 0 or np.any(np.diff(times_ns) <= 0)):
        raise InterfaceError(f'{what}: {_TIMES_RULE}')
    return CommandHorizon(stamp_ns, times_ns, dv, expected)


_TIMES_RULE = 'time_from_start must be positive and increase from point to point'


def truth_to_wire(t: Truth) -> bytes:
    return _to_wire(c.TRUTH, t.stamp_ns, t.x)


def load_to_wire(w: Load) -> bytes:
    return _LOAD_WIRE.encode(w.stamp_ns, (0.0, w.force_y, 0.0, 0.0, 0.0, w.torque_z))


def load_from_wire(raw: bytes) -> Load:
    got = _LOAD_WIRE.decode(raw)
    if got is None:
        return load_from_msg(_deserialize(raw, WrenchStamped, 'load'))
    return _load(got[0], got[1])


def clock_to_wire(stamp_ns: int) -> bytes:
    return _CLOCK_WIRE.encode(stamp_ns)


def clock_from_wire(raw: bytes) -> int:
    """/clock time [ns]."""
    got = _CLOCK_WIRE.decode(raw)
    return got if got is not None else stamp_to_ns(_deserialize(raw, Clock, '/clock').clock)


def measurement_to_msg(m: Measurement) -> JointState:
    return _joint(m.stamp_ns, c.MEASUREMENT_CHANNELS, m.values)


def measurement_from_msg(msg: JointState) -> Measurement:
    return Measurement(stamp_to_ns(msg.header.stamp),
                       _values(msg, c.MEASUREMENT_CHANNELS, 'measurement'))


def state_to_msg(s: StateEstimate) -> JointState:
    return _joint(s.stamp_ns, c.STATE_CHANNELS, s.z)


def state_from_msg(msg: JointState) -> StateEstimate:
    return StateEstimate(stamp_to_ns(msg.header.stamp), _values(msg, c.STATE_CHANNELS, 'state'))


def innovation_to_msg(i: Innovation) -> JointState:
    return _joint(i.stamp_ns, c.INNOVATION_CHANNELS, i.values)


def innovation_from_msg(msg: JointState) -> Innovation:
    return Innovation(stamp_to_ns(msg.header.stamp),
                      _values(msg, c.INNOVATION_CHANNELS, 'innovation'))


def command_to_msg(cmd: Command) -> JointState:
    return _joint(cmd.stamp_ns, c.COMMAND_CHANNELS, cmd.dv)


def command_from_msg(msg: JointState) -> Command:
    return Command(stamp_to_ns(msg.header.stamp), _values(msg, c.COMMAND_CHANNELS, 'command'))


def truth_to_msg(t: Truth) -> JointState:
    return _joint(t.stamp_ns, c.TRUTH_CHANNELS, t.x)


def truth_from_msg(msg: JointState) -> Truth:
    return Truth(stamp_to_ns(msg.header.stamp), _values(msg, c.TRUTH_CHANNELS, 'truth'))


def sensor_status_to_msg(st: SensorStatus) -> JointState:
    return _joint(st.stamp_ns, c.SENSOR_STATUS_CHANNELS,
                  [float(st.invalid[0]), float(st.invalid[1]), float(st.fault)])


def sensor_status_from_msg(msg: JointState) -> SensorStatus:
    v = _values(msg, c.SENSOR_STATUS_CHANNELS, 'sensor_status')
    return SensorStatus(stamp_to_ns(msg.header.stamp), v[:2] != 0, bool(v[2]))


def load_to_msg(w: Load) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.stamp = ns_to_stamp(w.stamp_ns)
    msg.header.frame_id = c.LOAD_FRAME_ID
    msg.wrench.force.y = float(w.force_y)
    msg.wrench.torque.z = float(w.torque_z)
    return msg


def load_from_msg(msg: WrenchStamped) -> Load:
    _frame(msg, c.LOAD_FRAME_ID, 'load')
    f, t = msg.wrench.force, msg.wrench.torque
    return _load(stamp_to_ns(msg.header.stamp), (f.x, f.y, f.z, t.x, t.y, t.z))


def _load(stamp_ns: int, vals) -> Load:
    """Load from the six wrench components (force x, y, z, torque x, y, z)."""
    fx, fy, fz, tx, ty, tz = (float(v) for v in vals)
    if not all(math.isfinite(v) for v in (fx, fy, fz, tx, ty, tz)):
        raise InterfaceError('load: non-finite wrench component')
    if fx or fz or tx or ty:
        raise InterfaceError('load: only force.y and torque.z are applied; the other '
                             'components must be zero')
    return Load(stamp_ns, fy, tz)
