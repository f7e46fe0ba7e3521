"""Side experiment of docs/benchmarks.md (fourth session): the cost of one
`SingleThreadedExecutor.spin_once(timeout_sec=0)` with nothing ready, for a node like ours
(use_sim_time, ten parameters, one timer). Usage (in `source env.sh`):
python experiments/spin_once_cost.py"""
import time

import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter

rclpy.init()
n = Node('x', parameter_overrides=[Parameter('use_sim_time', value=True)])
for i in range(10):
    n.declare_parameter(f'p{i}', 1.0)
n.create_timer(0.05, lambda: None)
ex = rclpy.executors.SingleThreadedExecutor()
ex.add_node(n)
ts = []
for _ in range(2000):
    t = time.perf_counter()
    ex.spin_once(timeout_sec=0)
    ts.append(time.perf_counter() - t)
    time.sleep(0.001)
ts.sort()
print(f'spin_once(0): median {ts[1000] * 1e6:.0f} us, p90 {ts[1800] * 1e6:.0f} us, '
      f'p99 {ts[1980] * 1e6:.0f} us')
