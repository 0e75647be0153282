"""bench_bag's baseline for the player (a child process): a bare rclpy publisher of a bag's messages from memory.

``python benchmarks/_bag_bare_publisher.py BAG REPO``: prints "published N messages in S s".
"""

import sys
import time

sys.path.insert(0, sys.argv[2])

import rclpy  # noqa: E402

from tether_sim.bag import BagReader, get_message_class, qos_from_dict  # noqa: E402

r = BagReader(sys.argv[1]).open()
msgs = [(m.topic, m.data) for m in r.messages()]
rclpy.init()
node = rclpy.create_node("bare_publisher")
pubs = {}
for name, t in r.topics.items():
    q = qos_from_dict(t.offered_qos_profiles[0] if t.offered_qos_profiles else {}, min_depth=1000)
    pubs[name] = node.create_publisher(get_message_class(t.type), name, q)
t0 = time.perf_counter()
for topic, data in msgs:
    pubs[topic].publish(data)
dt = time.perf_counter() - t0
print(f"published {len(msgs)} messages in {dt:.3f} s", flush=True)
