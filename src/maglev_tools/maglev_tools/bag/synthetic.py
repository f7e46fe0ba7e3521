"""A rig bag written from an offline simulation's result (no ROS): the recorder's own
writer and layout, each topic numbered as its publisher would. For the benchmarks' long
bags and for tests that need a bag with known gaps or foreign messages."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def offline_bag(path: Path, rig, res, n: int, context: dict[str, str],
                drop=None, extra=None) -> int:
    """Write ``n`` samples of the offline result ``res`` (tiled) as a rig bag, each topic's
    messages numbered 1, 2, ... as its publisher would; ``drop(topic, k)`` True: sample k
    of that topic was published but never reached the recorder (its number is skipped);
    ``extra(k)``: more (topic, raw CDR) to write after sample k, as another publisher's."""
    import yaml

    from maglev_msgs_py import contract as c
    from maglev_tools.bag.read import STORE
    from maglev_tools.bag.write import BagWriter
    ctx = {'rig': yaml.safe_dump(rig.to_dict()), **context}
    T = STORE.types
    ser = STORE.serialize_cdr

    def header(st, frame_id=c.FRAME_ID):
        return T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
            sec=st // 10**9, nanosec=st % 10**9), frame_id=frame_id)

    def joint(st, names, values):
        return ser(T['sensor_msgs/msg/JointState'](
            header=header(st), name=list(names), position=np.asarray(values, float),
            velocity=np.zeros(0), effort=np.zeros(0)), 'sensor_msgs/msg/JointState')

    def wrench(st, w):
        V = T['geometry_msgs/msg/Vector3']
        return ser(T['geometry_msgs/msg/WrenchStamped'](
            header=header(st, c.LOAD_FRAME_ID), wrench=T['geometry_msgs/msg/Wrench'](
                force=V(x=0.0, y=float(w[0]), z=0.0), torque=V(x=0.0, y=0.0, z=float(w[1])))),
            'geometry_msgs/msg/WrenchStamped')
    topics = [(c.resolve(t), t.msgtype, t.qos) for t in (c.MEASUREMENT, c.STATE, c.COMMAND,
                                                          c.LOAD, c.TRUTH)]
    others: dict[str, int] = {}
    with BagWriter(path, topics, ctx, 5.0) as w:
        for k in range(n):
            j = k % len(res.t)
            st = k * 1_000_000
            for (topic, _, _), raw in zip(topics, (
                    joint(st, c.MEASUREMENT.channels, res.meas[j]),
                    joint(st, c.STATE.channels, res.z_hat[j]),
                    joint(st, c.COMMAND.channels, res.u[j]),
                    wrench(st, res.load[j]),
                    joint(st, c.TRUTH.channels, np.concatenate(
                        [res.truth[j]] + ([res.motion[j, :2], res.rail[j]]
                                          if res.motion is not None else [np.zeros(6)])))
                    )):
                if drop is None or not drop(topic, k):
                    w.write(topic, st, bytes(raw), seq=k + 1)
            for topic, raw in (extra(k) if extra is not None else ()):
                others[topic] = others.get(topic, 0) + 1       # its own numbers: 1, 2, ...
                w.write(topic, st, bytes(raw), seq=others[topic])
    return n
