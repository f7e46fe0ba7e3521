"""Side experiment of docs/benchmarks.md (fourth session): building a JointState message and
publishing it, against publishing the same message as prebuilt CDR bytes. Usage (in
`source env.sh`): python experiments/publish_bytes.py pub N   (N reader processes)."""
import os
import subprocess
import sys
import time

import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from maglev_msgs_py.convert import measurement_to_msg, measurement_to_wire
from maglev_msgs_py.types import Measurement

role = sys.argv[1]
qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                 history=HistoryPolicy.KEEP_LAST)
rclpy.init()
n = Node(f'x{os.getpid()}')
if role == 'sub':
    s = n.create_subscription(JointState, '/t', lambda m: None, qos, raw=True)
    end = time.time() + float(sys.argv[2])
    while time.time() < end:
        rclpy.spin_once(n, timeout_sec=0.1)
    sys.exit(0)
nsub = int(sys.argv[2])
subs = [subprocess.Popen([sys.executable, __file__, 'sub', '25']) for _ in range(nsub)]
p = n.create_publisher(JointState, '/t', qos)
while p.get_subscription_count() < nsub:
    time.sleep(0.05)
time.sleep(1.5)
vals = np.arange(6) * 0.1
N = 3000


def bench(label, build):
    tb, tp = [], []
    for k in range(N):
        t0 = time.perf_counter()
        m = build(k)
        t1 = time.perf_counter()
        p.publish(m)
        tb.append(t1 - t0)
        tp.append(time.perf_counter() - t1)
        time.sleep(0.001)
    tb.sort()
    tp.sort()
    print(f'{label}: build median {tb[N // 2] * 1e6:.1f} us, publish median '
          f'{tp[N // 2] * 1e6:.1f} us, p90 {tp[int(N * .9)] * 1e6:.0f} us', flush=True)


raw = serialize_message(measurement_to_msg(Measurement(5, vals)))
for _ in range(2):
    bench('message', lambda k: measurement_to_msg(Measurement(k * 1_000_000, vals)))
    bench('wire bytes', lambda k: measurement_to_wire(Measurement(k * 1_000_000, vals)))
    bench('prebuilt bytes', lambda k: raw)
for s in subs:
    s.kill()
