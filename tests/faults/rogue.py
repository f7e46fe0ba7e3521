"""A rogue node for the bad-input test: publishes messages that break the interface
contract (NaN, Inf, wrong lengths, wrong channel names) on every subscribed rig topic."""
from __future__ import annotations

import math
import sys
import time

import rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.duration import Duration
from sensor_msgs.msg import JointState

from maglev_msgs_py import contract as c
from maglev_msgs_py.qos import profile

N_PER_TOPIC = 5


def bad_joint(names: tuple[str, ...], i: int) -> JointState:
    m = JointState()
    m.header.stamp.sec = 1
    m.header.frame_id = c.FRAME_ID
    vals = [0.0] * len(names)
    m.name = list(names)
    if i == 0:
        vals[0] = math.nan
    elif i == 1:
        vals[-1] = math.inf
    elif i == 2:
        vals = vals[:-1]
        m.name = list(names[:-1])
    elif i == 3:
        m.name = list(reversed(names))
    else:
        vals[0] = -math.inf
    m.position = vals
    return m


def bad_load(i: int) -> WrenchStamped:
    m = WrenchStamped()
    m.header.stamp.sec = 1
    m.header.frame_id = c.LOAD_FRAME_ID
    if i == 0:
        m.wrench.force.y = math.nan
    elif i == 1:
        m.wrench.torque.z = math.inf
    elif i == 2:
        m.wrench.force.x = 10.0         # a component the rig cannot apply
    elif i == 3:
        m.wrench.force.y = -math.inf
    else:
        m.wrench.torque.x = math.nan
    return m


def valid_joint(topic, i: int) -> JointState:
    """A message that keeps the contract but would hurt if taken: an absurd stamp, the
    sensor-fault flag, a full-scale command."""
    m = JointState()
    m.header.stamp.sec = (2 ** 31 - 1, 1, -7, 1, 1)[i % 5]
    m.header.frame_id = c.FRAME_ID
    m.name = list(topic.channels)
    vals = [0.0] * len(topic.channels)
    if topic is c.SENSOR_STATUS:
        vals[topic.channels.index('fault')] = 1.0
    elif topic is c.COMMAND:
        vals = [100.0, -100.0]
    m.position = vals
    return m


def valid_load(i: int) -> WrenchStamped:
    m = WrenchStamped()
    m.header.stamp.sec = 1                                    # a sample long past
    m.header.frame_id = c.LOAD_FRAME_ID
    m.wrench.force.y = (1e6, 1e5, -1e6, 5e3, 1e9)[i % 5]     # far beyond the rig's maximum
    return m


def main(argv: list[str]) -> int:
    """rogue.py [--valid] [TOPIC,TOPIC... [MIN_SUBSCRIBERS]]: default every topic, 2
    subscribers each (the node and the recorder). ``--valid``: messages that keep the
    contract (absurd stamps, the fault flag, huge loads) instead of broken ones."""
    valid = '--valid' in argv
    argv = [a for a in argv if a != '--valid']
    rclpy.init()
    node = rclpy.create_node('rogue', namespace=c.DEFAULT_NAMESPACE)
    targets = [(c.COMMAND, JointState), (c.LOAD, WrenchStamped), (c.MEASUREMENT, JointState),
               (c.STATE, JointState), (c.SENSOR_STATUS, JointState)]
    if argv:
        targets = [(t, mt) for t, mt in targets if t.name in argv[0].split(',')]
    need = int(argv[1]) if len(argv) > 1 else 2
    pubs = [(t, node.create_publisher(mt, t.name, profile(t))) for t, mt in targets]
    deadline = time.monotonic() + 30
    while any(p.get_subscription_count() < need for _, p in pubs):
        rclpy.spin_once(node, timeout_sec=0.05)
        if time.monotonic() > deadline:
            print('rogue: subscribers not matched', flush=True)
            return 1
    for t, pub in pubs:
        for i in range(N_PER_TOPIC):
            if valid:
                pub.publish(valid_load(i) if t is c.LOAD else valid_joint(t, i))
            else:
                pub.publish(bad_load(i) if t is c.LOAD else bad_joint(t.channels, i))
    for _, pub in pubs:
        pub.wait_for_all_acked(Duration(seconds=5))
    print('rogue: sent', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
