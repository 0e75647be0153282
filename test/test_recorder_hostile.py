"""The recorder against hostile traffic over real DDS: raw serialized payloads that no stamp can be read from
(random bytes, truncations, negative or huge stamps) on /tether/joint_states and /clock.

A recorder stores bytes: every payload published is in the bag, byte for byte and in order, the
process survives and closes the bag cleanly, and mcap and rosbags open it.  One recorder process
serves every hypothesis example of a test.
"""

from __future__ import annotations

import signal
import struct
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from conftest import wait_for
from rosutil import PlainNode, Tail
from tether_sim import topics as T
from tether_sim.bag import BagReader

pytestmark = [pytest.mark.ros, pytest.mark.fuzz]


def _joint_state(sec: int, nanosec: int) -> bytes:
    m = JointState(name=list(T.JOINT_NAMES), position=[0.1, 0.0, 1000.0], velocity=[0.0, 0.0, 0.0],
                   effort=[0.0, 0.0, 1.0])
    m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
    return bytes(serialize_message(m))


def _clock(sec: int, nanosec: int) -> bytes:
    m = Clock()
    m.clock.sec, m.clock.nanosec = sec, nanosec
    return bytes(serialize_message(m))


_SEC = st.sampled_from([-1, -(2**31), 2**31 - 1, 0]) | st.integers(min_value=-(2**31), max_value=2**31 - 1)
_NSEC = st.sampled_from([0, 999_999_999]) | st.integers(min_value=0, max_value=999_999_999)


def payloads(make) -> st.SearchStrategy[bytes]:
    """Random bytes, truncations of a well-formed message, and well-formed messages with extreme stamps;
    a nanosec field of 1e9 or more (bytes 8..11) is only reachable by raw bytes."""
    good = st.builds(make, _SEC, _NSEC)
    truncated = st.tuples(good, st.integers(min_value=1, max_value=40)).map(lambda g: g[0][:g[1]])
    bad_nsec = st.builds(lambda sec, ns: b"\x00\x01\x00\x00" + struct.pack("<iI", sec, ns),
                         _SEC, st.integers(min_value=1_000_000_000, max_value=2**32 - 1))
    return st.binary(min_size=1, max_size=64) | truncated | good | bad_nsec | st.just(b"\x00\x01\x00\x00")


def _as_delivered(payload: bytes) -> bytes:
    """DDS carries a serialized payload in whole 4-byte words: zero padding at the end."""
    return payload + b"\0" * (-len(payload) % 4)


def _mcap_payloads(path: Path) -> dict[str, list[bytes]]:
    from mcap.reader import make_reader

    out: dict[str, list[bytes]] = {}
    with open(next(path.glob("*.mcap")), "rb") as f:
        for _s, channel, message in make_reader(f).iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append(bytes(message.data))
    return out


@settings(max_examples=max(20, settings.default.max_examples), deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def _publish_examples(data, pubs, sent) -> None:
    topic = data.draw(st.sampled_from(sorted(pubs)))
    payload = data.draw(payloads(_clock if topic == T.CLOCK else _joint_state))
    pubs[topic].publish(payload)
    sent[topic].append(_as_delivered(payload))


def test_malformed_payloads_are_recorded_as_received(procs, domain_id, tmp_path):
    """Malformed stamps on /clock and /tether/joint_states: the recorder survives, the bag holds every payload
    byte for byte, throttled warnings, a clean close; mcap and rosbags open it."""
    from rosbags.rosbag2 import Reader

    bag = tmp_path / "hostile"
    rec = procs.module("tether_sim.nodes.recorder", "-o", str(bag), "--topics", T.CLOCK, T.JOINT_STATES)
    log = Tail(rec)
    pub = PlainNode(domain_id, "hostile_publisher")
    try:
        reliable = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
        pubs = {T.CLOCK: pub.node.create_publisher(Clock, T.CLOCK, reliable),
                T.JOINT_STATES: pub.node.create_publisher(JointState, T.JOINT_STATES, reliable)}
        for topic in pubs:
            log.wait(f"{topic}: 1 publisher matched", 30)
        sent: dict[str, list[bytes]] = {t: [] for t in pubs}
        for topic, first in ((T.CLOCK, b"\x00\x01\x00\x00"), (T.JOINT_STATES, b"\x00\x01\x00\x00")):
            pubs[topic].publish(first)  # the reported 4-byte payload, always among the examples
            sent[topic].append(_as_delivered(first))
        _publish_examples(pubs=pubs, sent=sent)
        for p in pubs.values():
            assert p.wait_for_all_acked(Duration(seconds=30))
        assert rec.poll() is None, log.text()[-3000:]
        rec.send_signal(signal.SIGINT)
        wait_for(lambda: rec.poll() is not None, 30, "the recorder to close")
    finally:
        pub.close()
    log._thread.join(10)
    text = log.text()
    assert rec.returncode == 0, text[-3000:]
    assert "Traceback" not in text
    total = sum(len(v) for v in sent.values())
    warnings = [ln for ln in text.splitlines() if "without a readable stamp" in ln]
    assert 1 <= len(warnings) < 10, f"{len(warnings)} warning lines for {total} payloads (throttled)"
    assert f"{total} messages written" in text
    r = BagReader(bag).open()
    assert r.complete and r.message_count == total
    assert _mcap_payloads(bag) == {t: v for t, v in sent.items() if v}
    assert sorted(bytes(m.data) for m in r.messages([T.CLOCK])) == sorted(sent[T.CLOCK])  # log-time order
    with Reader(bag) as rb:
        assert {c.topic: c.msgcount for c in rb.connections} == {t: len(v) for t, v in sent.items()}
        assert sum(1 for _ in rb.messages()) == total
