"""bench_run_filter's publisher (a child process): one fresh writer per burst, as a replay or a new simulator.

``python benchmarks/_run_filter_publisher.py REPO TOPIC``; each stdin line ``K N FOREIGN`` makes a new
publisher, waits for the subscriber, publishes N samples of run ``bench#K:0`` at full speed (with one sample
of another run after the first when FOREIGN is 1), waits for every ack (10 s at most) and prints
``burst K acked True|False``.
"""

import sys

sys.path.insert(0, sys.argv[1])

import rclpy  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from tether_sim.nodes import qos  # noqa: E402


def sample(i: int, frame: str) -> JointState:
    m = JointState(name=["theta"], position=[0.1], velocity=[0.0])
    m.header.stamp.sec = i
    m.header.frame_id = frame
    return m


rclpy.init()
node = rclpy.create_node("bench_run_filter_publisher")
print("ready", flush=True)
for line in sys.stdin:
    k, n, foreign = (int(x) for x in line.split())
    pub = node.create_publisher(JointState, sys.argv[2], qos.STATE_QOS)
    for _ in range(1000):
        if pub.get_subscription_count() > 0:
            break
        rclpy.spin_once(node, timeout_sec=0.01)
    for i in range(n):
        pub.publish(sample(i, f"bench#{k}:0"))
        if i == 0 and foreign:
            pub.publish(sample(10**6, f"other#{k}:0"))
    acked = pub.wait_for_all_acked(Duration(seconds=10))
    print(f"burst {k} acked {acked}", flush=True)
    node.destroy_publisher(pub)
node.destroy_node()
rclpy.try_shutdown()
