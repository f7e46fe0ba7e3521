"""Conversions between the typed samples and ROS messages, with input validation.

``from_msg`` functions raise :class:`InterfaceError` for wrong channel names or lengths and
for NaN/Inf values, so a node can reject a message, count it and keep running.
"""
from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState

from . import contract as c
from .types import (Command, Innovation, Load, Measurement, SensorStatus, StateEstimate,
                    Truth)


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
    if len(msg.position) != len(names):
        raise InterfaceError(f'{what}: expected {len(names)} values {names}, got '
                             f'{len(msg.position)}')
    if msg.name and tuple(msg.name) != names:
        raise InterfaceError(f'{what}: channel names {tuple(msg.name)} != {names}')
    v = np.array(msg.position, dtype=float)
    if not np.all(np.isfinite(v)):
        bad = [n for n, x in zip(names, v) if not math.isfinite(x)]
        raise InterfaceError(f'{what}: non-finite value in {bad}')
    return v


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
    f, t = msg.wrench.force, msg.wrench.torque
    vals = (f.x, f.y, f.z, t.x, t.y, t.z)
    if not all(math.isfinite(v) for v in vals):
        raise InterfaceError('load: non-finite wrench component')
    if f.x or f.z or t.x or t.y:
        raise InterfaceError('load: only force.y and torque.z are applied; the other '
                             'components must be zero')
    return Load(stamp_to_ns(msg.header.stamp), float(f.y), float(t.z))
