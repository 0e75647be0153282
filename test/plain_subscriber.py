"""A plain rclpy subscriber in a process of its own, as another tool would be (child script of the tests).

    python test/plain_subscriber.py DEPTH IDLE_S

Subscribes /tether/theta (std_msgs/Float64) and /tether/joint_states (sensor_msgs/JointState),
reliable, volatile, keep-last DEPTH (10 = the default QoS of ``ros2 topic echo``).  Prints
``ready`` once its subscriptions exist, then, IDLE_S after the last message (or 120 s
without any), one JSON line: the theta values and the joint-state stamps (ns) received.
"""

import json
import sys
import time

import rclpy
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

depth, idle = int(sys.argv[1]), float(sys.argv[2])
rclpy.init()
node = rclpy.create_node("plain_subscriber")
theta: list[float] = []
stamps: list[int] = []
last = [0.0]


def on_theta(m: Float64) -> None:
    theta.append(m.data)
    last[0] = time.monotonic()


def on_js(m: JointState) -> None:
    stamps.append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)
    last[0] = time.monotonic()


node.create_subscription(Float64, "/tether/theta", on_theta, QoSProfile(depth=depth))
node.create_subscription(JointState, "/tether/joint_states", on_js, QoSProfile(depth=depth))
print("ready", flush=True)
start = time.monotonic()
while True:
    rclpy.spin_once(node, timeout_sec=0.05)
    now = time.monotonic()
    if (last[0] and now - last[0] > idle) or (not last[0] and now - start > 120):
        break
print(json.dumps({"theta": theta, "stamps": stamps}), flush=True)
node.destroy_node()
rclpy.try_shutdown()
