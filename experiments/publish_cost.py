"""Side experiment of docs/benchmarks.md: the cost of one reliable JointState publish
with N reader processes. Usage (in `source env.sh`): python experiments/publish_cost.py pub N
(SLEEPY=1: readers never spin; BE=1: best effort; FASTDDS_BUILTIN_TRANSPORTS=UDPv4|SHM)."""
import os
import subprocess
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

role = sys.argv[1]
rel = ReliabilityPolicy.BEST_EFFORT if os.environ.get('BE') else ReliabilityPolicy.RELIABLE
qos = QoSProfile(depth=1000, reliability=rel, history=HistoryPolicy.KEEP_LAST)
rclpy.init()
n = Node(f'x{os.getpid()}')
if role == 'sub':
    cnt=[0]
    s = n.create_subscription(JointState, '/t', lambda m: cnt.__setitem__(0, cnt[0]+1), qos,
                              raw=True)
    end=time.time()+float(sys.argv[2])
    while time.time()<end:
        if os.environ.get("SLEEPY"): time.sleep(0.1)
        else: rclpy.spin_once(n, timeout_sec=0.1)
    sys.exit(0)
nsub=int(sys.argv[2])
subs=[subprocess.Popen([sys.executable, __file__, 'sub', '12']) for _ in range(nsub)]
p = n.create_publisher(JointState, '/t', qos)
while p.get_subscription_count() < nsub: time.sleep(0.05)
time.sleep(1.5)
m = JointState(); m.name=['a','b','c','d','e','f']; m.position=[0.1]*6
N=3000; ts=[]
for _ in range(N):
    t=time.perf_counter(); p.publish(m); ts.append(time.perf_counter()-t); time.sleep(0.001)
ts.sort()
transports = os.environ.get('FASTDDS_BUILTIN_TRANSPORTS', 'default')
print(f"readers {nsub} transports={transports} BE={bool(os.environ.get('BE'))}: "
      f"publish median {ts[N//2]*1e6:.0f} us p90 {ts[int(N*.9)]*1e6:.0f} us")
for s in subs: s.kill()
