"""The player: a recorded Fig. 4 run replayed into a live monitor, replay -> recorder round trip, pacing.

Uses the committed reference bag (bags/reference/paper_fig4, recorded from the real nodes).
"""

from __future__ import annotations

import re
import signal

import pytest
from conftest import REPO, SCENARIOS, wait_for
from geometry_msgs.msg import PointStamped
from rosutil import PlainNode, Tail, by_topic
from std_msgs.msg import String

from tether_sim.bag import BagReader
from tether_sim.nodes import qos

pytestmark = pytest.mark.ros  # DDS: deselected by `make test-fast`

REFERENCE = REPO / "bags" / "reference" / "paper_fig4"
FIG4 = str(SCENARIOS / "paper_fig4.yaml")
STATE = [qos.THETA, qos.THETA_RATE, qos.PSI, qos.DRAG, qos.CLOCK, qos.DENSITY, qos.IS_DAY]


class Probe(PlainNode):
    """A test node that watches crossings and the scenario only (so it never counts as a state subscriber)."""

    def __init__(self, domain_id: int):
        super().__init__(domain_id, "test_probe")
        self.crossings: list[PointStamped] = []
        self.scenarios: list[str] = []
        self.node.create_subscription(PointStamped, qos.CROSSING, self.crossings.append, qos.EVENT_QOS)

    def watch_scenario(self) -> None:
        self.node.create_subscription(String, qos.SCENARIO, lambda m: self.scenarios.append(m.data), qos.STATIC_QOS)

    def subscribed(self, node_name: str, topics) -> bool:
        return all(any(i.node_name == node_name for i in self.node.get_subscriptions_info_by_topic(t))
                   for t in topics)


@pytest.fixture
def probe(domain_id):
    p = Probe(domain_id)
    yield p
    p.close()


def test_replay_into_a_live_monitor_gives_the_recorded_crossings(procs, probe):
    """Replay joint_states/scenario/clock of the recorded run; the live monitor finds the same events."""
    recorded = [msg for _m, msg in BagReader(REFERENCE).open().decoded([qos.CROSSING])]
    assert len(recorded) == 4 and 8 <= recorded[0].point.x < 9
    mon = Tail(procs.module("tether_sim.nodes.monitor", "--ros-args", "--params-file", FIG4))
    inputs = [qos.JOINT_STATES]  # one whole sample per message, paired by its stamp
    probe.wait(lambda: probe.subscribed("monitor", inputs), 30, "the monitor's subscriptions")
    play = procs.module("tether_sim.nodes.replay", str(REFERENCE), "--rate", "0", "--topics", *inputs,
                        qos.SCENARIO, qos.CLOCK, "--wait-for-subscribers", *inputs)
    log = Tail(play)
    probe.wait(lambda: len(probe.crossings) >= len(recorded), 60, "the monitor's crossings of the replay")
    wait_for(lambda: play.poll() is not None, 30, "the player to finish")
    assert play.returncode == 0, log.text()
    live = probe.crossings
    assert len(live) == len(recorded)
    for a, b in zip(live, recorded):
        assert a.point.x == pytest.approx(b.point.x, abs=1e-9)  # orbit
        assert a.point.y == b.point.y and a.point.z == b.point.z  # direction, horizontal
        assert (a.header.stamp.sec, a.header.stamp.nanosec) == (b.header.stamp.sec, b.header.stamp.nanosec)
    mon.wait("crossed the local horizontal", 10, times=len(recorded))  # and it logged each one


def test_replay_then_record_is_the_same_bag(procs, probe, tmp_path):
    """Every message on its topic with its type and QoS (transient local stays so), /clock from the bag."""
    src = BagReader(REFERENCE).open()
    out = tmp_path / "again"
    rec = procs.module("tether_sim.nodes.recorder", "-o", str(out), "--topics", *src.topics)
    rec_log = Tail(rec)
    probe.wait(lambda: probe.subscribed("recorder", list(src.topics)), 30, "the recorder's subscriptions")
    # a finite rate (3 s for the whole run): at --rate 0 a message and the next /clock can carry the same
    # DDS source timestamp, and the recorder could not tell which came first
    play = procs.module("tether_sim.nodes.replay", str(REFERENCE), "--rate", "20000", "--wait-for-subscribers")
    play_log = Tail(play)
    wait_for(lambda: play.poll() is not None, 60, "the player to finish")
    assert play.returncode == 0, play_log.text()
    assert f"published {src.message_count} messages" in play_log.text()

    def flushed() -> int:
        try:
            import yaml
            return yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["message_count"]
        except Exception:  # noqa: BLE001 -- being rewritten
            return -1
    wait_for(lambda: flushed() >= src.message_count, 30, "the recorder to write everything")
    rec.send_signal(signal.SIGINT)
    assert rec.wait(30) == 0, rec_log.text()
    got = BagReader(out).open()
    got_msgs, src_msgs = by_topic(got), by_topic(src)
    for name, t in src.topics.items():
        g = got.topics[name]
        assert (g.type, g.message_count) == (t.type, t.message_count), name
        for a, b in zip([m.data for m in got_msgs.get(name, [])], [m.data for m in src_msgs.get(name, [])],
                        strict=True):
            # the bytes as published; across processes Fast DDS may pad the payload to a multiple of 4
            assert a[:len(b)] == b and a[len(b):] == bytes(len(a) - len(b)) and len(a) - len(b) < 4, name
        if t.message_count == 0:  # an event topic with no event (e.g. /tether/slack): nothing to replay
            continue
        assert g.offered_qos_profiles, name
        o, n = t.offered_qos_profiles[0], g.offered_qos_profiles[0]
        assert (n["reliability"], n["durability"]) == (o["reliability"], o["durability"]), name
        if name in STATE or name == qos.CROSSING:
            got_t, src_t = [m.log_time_ns for m in got_msgs[name]], [m.log_time_ns for m in src_msgs[name]]
            assert got_t == src_t, (name, [(i, a, b) for i, (a, b) in enumerate(zip(got_t, src_t)) if a != b][:5])
    assert got.topics[qos.SCENARIO].offered_qos_profiles[0]["durability"] == "transient_local"


def _published(log: Tail) -> tuple[int, float]:
    m = re.search(r"published (\d+) messages in ([0-9.]+) s", log.text())
    assert m, log.text()
    return int(m.group(1)), float(m.group(2))


def test_rate_offset_topics_and_loop(procs, probe):
    src = BagReader(REFERENCE).open()
    dur = src.duration_ns / 1e9
    # paced by log time x rate
    rate = dur / 2.0
    p = procs.module("tether_sim.nodes.replay", str(REFERENCE), "--rate", repr(rate), "--topics", qos.THETA)
    log = Tail(p)
    wait_for(lambda: p.poll() is not None, 30, "a 2 s replay")
    n, secs = _published(log)
    assert n == src.topics[qos.THETA].message_count and 1.9 <= secs <= 3.5
    # --start-offset skips the first part of the log time
    p = procs.module("tether_sim.nodes.replay", str(REFERENCE), "--rate", "0", "--topics", qos.THETA,
                     "--start-offset", repr(dur / 2))
    log = Tail(p)
    wait_for(lambda: p.poll() is not None, 30, "the offset replay")
    n, _ = _published(log)
    start = src.start_ns + int(dur / 2 * 1e9)
    assert n == sum(1 for m in src.messages([qos.THETA]) if m.log_time_ns >= start)
    assert 0.4 * src.topics[qos.THETA].message_count < n < 0.6 * src.topics[qos.THETA].message_count
    # --loop plays again from the start: the latched scenario comes once per pass
    probe.watch_scenario()
    p = procs.module("tether_sim.nodes.replay", str(REFERENCE), "--rate", repr(dur / 0.3), "--loop",
                     "--topics", qos.SCENARIO, qos.CROSSING)
    log = Tail(p)
    probe.wait(lambda: len(probe.scenarios) >= 3, 30, "three passes of the loop")
    p.send_signal(signal.SIGINT)
    assert p.wait(20) == 0, log.text()
    assert len(probe.crossings) >= 8  # 4 per pass
