"""/clock that is not a time (negative seconds, nanoseconds >= 1e9, random bytes), live and from a replayed bag:
every node that listens to /clock survives it (tether_sim.nodes.stamps.guard_time_source).

The nodes run with ``use_sim_time:=true``, so rclpy's time source subscribes to /clock; without it
they take no /clock subscription at all (checked on the graph).
"""

from __future__ import annotations

import signal
import struct

import pytest
from conftest import SCENARIOS, wait_for
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from rosutil import PlainNode, Tail

from tether_sim import topics as T
from tether_sim.bag import BagWriter, qos_to_dict

pytestmark = pytest.mark.ros

FIG4 = str(SCENARIOS / "paper_fig4.yaml")
NODES = ("monitor", "density_model", "controller")
WARNING = "ignoring a /clock message that is not a time"


def _raw_clock(sec: int, nanosec: int) -> bytes:
    return b"\x00\x01\x00\x00" + struct.pack("<iI", sec, nanosec)


HOSTILE = [_raw_clock(-1, 0), _raw_clock(-(2**31), 999_999_999), _raw_clock(5, 1_000_000_000),
           _raw_clock(2**31 - 1, 999_999_999), b"\x00\x01\x00\x00", b"\xff" * 7]


def test_a_clock_that_is_not_a_time_kills_no_node(procs, domain_id, tmp_path):
    extra = {"controller": ["-p", "controller:=rupp"]}
    started = {name: procs.module(f"tether_sim.nodes.{name}", "--ros-args", "--params-file", FIG4,
                                  "-p", "use_sim_time:=true", *extra.get(name, [])) for name in NODES}
    plain = procs.module("tether_sim.nodes.monitor", "--ros-args", "-r", "__node:=plain_monitor")
    logs = {name: Tail(p) for name, p in started.items()}
    Tail(plain)
    pub = PlainNode(domain_id, "hostile_clock")
    try:
        clock = pub.node.create_publisher(Clock, T.CLOCK, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        pub.wait(lambda: clock.get_subscription_count() >= len(NODES), 60, "every node subscribed to /clock")
        i = 0

        def everyone_warned() -> bool:
            nonlocal i
            clock.publish(HOSTILE[i % len(HOSTILE)])  # best effort on the time source's side: repeat
            i += 1
            return all(logs[n].count(WARNING) for n in NODES)

        pub.wait(everyone_warned, 60, "every node to ignore the /clock that is not a time")
        subscribers = {i.node_name for i in pub.node.get_subscriptions_info_by_topic(T.CLOCK)}
        assert "plain_monitor" not in subscribers and set(NODES) <= subscribers

        # a replayed bag whose /clock carries sec = -1 and a nanosec beyond 1e9
        bag = tmp_path / "negative_clock"
        with BagWriter(bag) as w:
            w.add_topic(T.CLOCK, "rosgraph_msgs/msg/Clock", [qos_to_dict(QoSProfile(depth=10))])
            for k, data in enumerate([_raw_clock(0, 0), _raw_clock(-1, 0), _raw_clock(1, 0),
                                      _raw_clock(2, 2_000_000_000), _raw_clock(3, 0)] * 20):
                w.write(T.CLOCK, data, k * 1_000_000)
        replay = procs.module("tether_sim.nodes.replay", str(bag), "--rate", "0",
                              "--wait-for-subscribers", T.CLOCK)
        replay_log = Tail(replay)
        wait_for(lambda: replay.poll() is not None, 60, "the replay to end")
        assert replay.returncode == 0, replay_log.text()[-2000:]
        for name, p in started.items():
            assert p.poll() is None, f"{name} died:\n{logs[name].text()[-3000:]}"
    finally:
        pub.close()
    for p in list(started.values()) + [plain]:
        p.send_signal(signal.SIGINT)
    for name, p in started.items():
        wait_for(lambda p=p: p.poll() is not None, 30, f"{name} to stop")
        assert p.returncode == 0, logs[name].text()[-3000:]
        assert "Traceback" not in logs[name].text()
