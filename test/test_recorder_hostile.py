"""The recorder against hostile traffic over real DDS: raw serialized payloads that no stamp can be read from
(random bytes, truncations, negative or huge stamps) on /tether/joint_states and /clock.

A recorder stores bytes: every payload published is in the bag, byte for byte and in order, the
process survives and closes the bag cleanly, and mcap and rosbags open it.  One recorder process
serves every hypothesis example of a test.
"""

from __future__ import annotations

import re
import resource
import signal
import struct
import subprocess
from pathlib import Path

import pytest
from conftest import SCENARIOS, wait_for
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from rosutil import PlainNode, Tail
from sensor_msgs.msg import JointState

from tether_sim import topics as T
from tether_sim.bag import BagError, BagReader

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


def _tmpfs(path: Path, size_kb: int) -> bool:
    """Mount a tmpfs of ``size_kb`` at ``path`` (root only); False when this machine does not allow it."""
    path.mkdir()
    try:
        res = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_kb}k", "tmpfs", str(path)],
                             capture_output=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return res.returncode == 0


def _limit_file_size(limit: int):
    def apply() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write beyond the limit fails with EFBIG instead
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


def test_a_full_disk_ends_bringup_with_an_error_and_a_described_prefix(procs, tmp_path):
    """``bringup --record D/run --exit-when-done`` into a 150 kB filesystem (a tmpfs where mount is allowed, else a
    150 kB file-size limit, EFBIG): exit 1 with one line naming the failure, no metadata.yaml.tmp, and a
    metadata.yaml that describes exactly the prefix the recovering reader reads."""
    import numpy as np
    import yaml

    from tether_sim.bag.report import load_series
    from tether_sim.config.scenario import load_scenario
    from tether_sim.core.simulation import Simulation

    fig4 = str(SCENARIOS / "paper_fig4.yaml")
    mnt = tmp_path / "small"
    mounted = _tmpfs(mnt, 150)
    try:
        bag = mnt / "run"
        proc = procs.module("tether_sim.nodes.bringup", "--record", str(bag), "--exit-when-done", "--no-scene",
                            "--ros-args", "--params-file", fig4, "-p", "realtime_factor:=0.0",
                            **({} if mounted else {"preexec_fn": _limit_file_size(150_000)}))
        log = Tail(proc)
        wait_for(lambda: proc.poll() is not None, 120, "the bringup to end")
        log._thread.join(10)
        text = log.text()
        assert proc.returncode == 1, text[-3000:]
        assert "Traceback" not in text
        errors = [ln for ln in text.splitlines() if ln.startswith("bringup: error:")]
        why = "No space left on device" if mounted else "File too large"
        assert len(errors) == 1 and why in errors[0], text[-3000:]
        assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run_0.mcap"]
        closed = re.search(r"closed \S+: (\d+) messages written", text)
        assert closed, text[-3000:]
        written = int(closed.group(1))
        info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        assert info["message_count"] == written > 1000
        assert "--recover" in info["custom_data"]["tether_sim.incomplete"]
        with pytest.raises(BagError, match="truncated or unfinished"):
            BagReader(bag).open()
        r = BagReader(bag, recover=True).open()
        assert r.message_count == written
        assert {t.name: t.message_count for t in r.topics.values() if t.message_count} == {
            t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]
            if t["message_count"]}
        theta = load_series(r).theta
        res = Simulation(load_scenario(fig4, {})).run()
        assert theta.size > 100 and np.max(np.abs(theta - res.theta[1:theta.size + 1])) < 1e-9
    finally:
        if mounted:
            subprocess.run(["umount", "-l", str(mnt)], capture_output=True, timeout=30)
