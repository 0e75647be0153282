"""bench_bag's flooding publisher (a child process): N pre-serialized Float64 on T topics, as fast as it can.

``python benchmarks/_bag_flood.py N T``: waits for a subscriber on every topic, then for a line on stdin,
publishes, prints "N seconds", waits for another line.
"""

import sys
import time

import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64

n, topics = int(sys.argv[1]), int(sys.argv[2])
rclpy.init()
node = rclpy.create_node("flood")
q = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=n, reliability=ReliabilityPolicy.RELIABLE)
pubs = [node.create_publisher(Float64, f"/tether/flood{i}", q) for i in range(topics)]
data = [serialize_message(Float64(data=float(i))) for i in range(1000)]
while any(p.get_subscription_count() < 1 for p in pubs):
    rclpy.spin_once(node, timeout_sec=0.05)
sys.stdin.readline()
t = time.perf_counter()
for i in range(n):
    pubs[i % topics].publish(data[i % 1000])
print(f"{n} {time.perf_counter() - t}", flush=True)
sys.stdin.readline()
