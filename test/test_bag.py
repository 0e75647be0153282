"""tether_sim.bag: the rosbag2/MCAP format, read back by independent readers; bad files; recovery.

No DDS here: messages are serialized with rclpy and written with BagWriter.
Readers: the ``mcap`` package with ``mcap-ros2-support``'s decoder, and the
``rosbags`` package (its rosbag2 directory reader and plain .mcap).
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import REPO, SCENARIOS

from tether_sim import bag as tbag
from tether_sim.bag import BagError, BagReader, BagWriter
from tether_sim.bag.report import load_series

REFERENCE = REPO / "bags" / "reference" / "paper_fig4"
SEP = "=" * 80 + "\n"


def _qos(durability: str = "volatile") -> dict:
    from rclpy.qos import DurabilityPolicy, QoSProfile
    d = DurabilityPolicy.TRANSIENT_LOCAL if durability == "transient_local" else DurabilityPolicy.VOLATILE
    return tbag.qos_to_dict(QoSProfile(depth=10, durability=d))


def _synthetic(path: Path, steps: int = 500, **kw) -> dict[str, int]:
    """A bag with every contract type; returns the message count per topic.  Chunks are cut by size only (no
    wall-clock flush), so the file's layout, which the damage tests rely on, is the same on a loaded machine."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from geometry_msgs.msg import PointStamped, Vector3Stamped
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Bool, Float64, String

    counts: dict[str, int] = {}
    kw.setdefault("flush_interval_s", 0)
    with BagWriter(path, **kw) as w:
        topics = {"/clock": "rosgraph_msgs/msg/Clock", "/tether/theta": "std_msgs/msg/Float64",
                  "/tether/drag": "geometry_msgs/msg/Vector3Stamped", "/atmosphere/is_day": "std_msgs/msg/Bool",
                  "/tether/horizontal_crossing": "geometry_msgs/msg/PointStamped",
                  "/tether/scenario": "std_msgs/msg/String", "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray"}
        for name, t in topics.items():
            w.add_topic(name, t, [_qos("transient_local" if name in ("/tether/scenario",
                                                                     "/tether/horizontal_crossing") else "volatile")])

        def put(topic, msg, t_ns, stamp=None):
            w.write(topic, serialize_message(msg), t_ns, stamp)
            counts[topic] = counts.get(topic, 0) + 1

        put("/tether/scenario", String(data=json.dumps({"steps": steps})), 0)
        for i in range(steps):
            t_ns = i * 29_000_000_000
            c = Clock()
            c.clock.sec, c.clock.nanosec = divmod(t_ns, 1_000_000_000)
            put("/clock", c, t_ns, t_ns)
            put("/tether/theta", Float64(data=math.sin(i / 50)), t_ns)
            v = Vector3Stamped()
            v.header.stamp, v.header.frame_id, v.vector.x = c.clock, "lvlh", -1e-6 * i
            put("/tether/drag", v, t_ns, t_ns)
            put("/atmosphere/is_day", Bool(data=(i // 40) % 2 == 0), t_ns)
            if i % 100 == 99:
                p = PointStamped()
                p.header.stamp, p.point.x, p.point.y, p.point.z = c.clock, i / 200, 1.0, math.pi / 2
                put("/tether/horizontal_crossing", p, t_ns, t_ns)
            if i % 50 == 0:
                a = DiagnosticArray()
                a.header.stamp = c.clock
                a.status.append(DiagnosticStatus(level=DiagnosticStatus.OK, name="tether", message="ok"))
                put("/diagnostics", a, t_ns, t_ns)
    return counts


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("bags") / "synthetic"
    return path, _synthetic(path)


# --- the format ------------------------------------------------------------------------------------------------

def test_message_definition_is_rosbag2s_concatenation():
    text = tbag.message_definition("geometry_msgs/msg/Vector3Stamped")
    share = Path(sys.prefix) / "share"
    own = (share / "geometry_msgs/msg/Vector3Stamped.msg").read_text()
    assert text.startswith(own)  # the .msg file itself, as installed
    # then each dependency once, depth first, sorted: Vector3, Header (and Header's Time)
    assert text[len(own):] == (
        "\n" + SEP + "MSG: geometry_msgs/Vector3\n" + (share / "geometry_msgs/msg/Vector3.msg").read_text()
        + "\n" + SEP + "MSG: std_msgs/Header\n" + (share / "std_msgs/msg/Header.msg").read_text()
        + "\n" + SEP + "MSG: builtin_interfaces/Time\n" + (share / "builtin_interfaces/msg/Time.msg").read_text())
    assert tbag.message_definition("std_msgs/msg/Float64") == (share / "std_msgs/msg/Float64.msg").read_text()
    # both independent parsers understand it
    from mcap_ros2._dynamic import generate_dynamic
    from rosbags.typesys import get_types_from_msg
    assert "geometry_msgs/msg/Vector3Stamped" in generate_dynamic("geometry_msgs/msg/Vector3Stamped", text)
    diag = tbag.message_definition("diagnostic_msgs/msg/DiagnosticArray")
    assert diag.count("MSG: diagnostic_msgs/KeyValue") == 1
    assert "diagnostic_msgs/msg/DiagnosticArray" in get_types_from_msg(diag.split("\n" + SEP)[0],
                                                                       "diagnostic_msgs/msg/DiagnosticArray")


def test_qos_yaml_like_rosbag2():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.rosbag2.metadata import parse_qos

    q = tbag.qos_to_dict(QoSProfile(history=HistoryPolicy.UNKNOWN, depth=0,
                                     durability=DurabilityPolicy.TRANSIENT_LOCAL))
    q["deadline"] = q["lifespan"] = q["liveliness_lease_duration"] = dict(tbag.qos.INFINITE)
    text = tbag.dump_qos_yaml([q])
    assert text.splitlines()[:5] == ["- history: unknown", "  depth: 0", "  reliability: reliable",
                                     "  durability: transient_local", "  deadline:"]
    assert "    sec: 9223372036\n    nsec: 854775807" in text and not text.endswith("\n")
    assert tbag.parse_qos_yaml(text) == [q]
    parsed = parse_qos(text)[0]  # rosbags reads it
    assert parsed.durability.name == "TRANSIENT_LOCAL" and parsed.reliability.name == "RELIABLE"
    back = tbag.qos_from_dict(q, min_depth=7)
    assert back.durability == DurabilityPolicy.TRANSIENT_LOCAL and back.reliability == ReliabilityPolicy.RELIABLE
    assert back.depth == 7
    v8 = tbag.qos_from_dict({"history": 1, "depth": 5, "reliability": 2, "durability": 2})  # version 8 enums
    assert v8.reliability == ReliabilityPolicy.BEST_EFFORT and v8.depth == 5


def test_mcap_records_as_rosbag2_writes_them(bag):
    from mcap.reader import make_reader
    from mcap.records import Chunk, ChunkIndex, MessageIndex, Metadata, Statistics, SummaryOffset
    from mcap.stream_reader import StreamReader

    path, counts = bag
    mcap_file = path / "synthetic_0.mcap"
    with open(mcap_file, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        header = reader.get_header()
        assert header.profile == "ros2" and header.library.startswith("tether_sim.bag/")
        summary = reader.get_summary()
        assert summary.statistics.message_count == sum(counts.values())
        for ch in summary.channels.values():
            sch = summary.schemas[ch.schema_id]
            assert ch.message_encoding == "cdr" and sch.encoding == "ros2msg"
            assert sch.name.count("/msg/") == 1
            assert sch.data.decode() == tbag.message_definition(sch.name)
            assert set(ch.metadata) == {"offered_qos_profiles", "topic_type_hash"}
            assert ch.metadata["topic_type_hash"] == tbag.type_hash(sch.name)
            assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
            assert tbag.parse_qos_yaml(ch.metadata["offered_qos_profiles"])[0]["reliability"] == "reliable"
        assert summary.chunk_indexes and all(ci.compression == "zstd" for ci in summary.chunk_indexes)
        assert all(ci.message_index_offsets for ci in summary.chunk_indexes)
        meta = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        assert len(meta) == 1
        ser = yaml.safe_load(meta[0].metadata["serialized_metadata"])
        assert ser["version"] == 9 and ser["message_count"] == sum(counts.values())
    with open(mcap_file, "rb") as f:
        kinds = {type(r) for r in StreamReader(f, emit_chunks=True).records}
    assert {Chunk, MessageIndex, ChunkIndex, Statistics, SummaryOffset, Metadata} <= kinds


def test_metadata_yaml_is_rosbag2_version_9(bag):
    path, counts = bag
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["synthetic_0.mcap"]
    assert info["message_count"] == sum(counts.values())
    assert info["files"][0]["path"] == "synthetic_0.mcap" and info["files"][0]["message_count"] == info["message_count"]
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    assert info["duration"]["nanoseconds"] == 499 * 29_000_000_000
    assert info["starting_time"]["nanoseconds_since_epoch"] == 0
    by_name = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert {k: v["message_count"] for k, v in by_name.items()} == counts
    md = by_name["/tether/scenario"]["topic_metadata"]
    assert md["type"] == "std_msgs/msg/String" and md["serialization_format"] == "cdr"
    assert md["offered_qos_profiles"][0]["durability"] == "transient_local"  # v9: a sequence, strings
    assert md["type_description_hash"].startswith("RIHS01_")
    assert set(info) >= {"custom_data", "ros_distro"}


def _check_with_independent_readers(path: Path, counts: dict[str, int]) -> dict[str, list]:
    """mcap + mcap_ros2 decoder, rosbags rosbag2 directory reader, rosbags plain MCAP: same content."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Reader

    mcap_file = next(path.glob("*.mcap"))
    got: dict[str, list] = {}
    with open(mcap_file, "rb") as f:
        last = -1
        for _schema, channel, message, decoded in make_reader(f, decoder_factories=[DecoderFactory()]) \
                .iter_decoded_messages(log_time_order=True):
            assert message.log_time >= last
            last = message.log_time
            got.setdefault(channel.topic, []).append(decoded)
    nonzero = {k: v for k, v in counts.items() if v}
    assert {k: len(v) for k, v in got.items()} == nonzero
    with Reader(path) as r:  # the rosbag2 directory (metadata.yaml)
        assert {c.topic: c.msgcount for c in r.connections} == counts
        assert r.message_count == sum(counts.values())
        for c in r.connections:
            assert c.digest == tbag.type_hash(c.msgtype)
            assert c.ext.serialization_format == "cdr" and c.ext.offered_qos_profiles
    with AnyReader([mcap_file]) as r:  # the plain .mcap, types from the stored definitions
        n: dict[str, int] = {}
        last = -1
        for c, t, raw in r.messages():
            assert t >= last
            last = t
            r.deserialize(raw, c.msgtype)
            n[c.topic] = n.get(c.topic, 0) + 1
        assert n == nonzero
    return got


def test_independent_readers_accept_it(bag):
    path, counts = bag
    got = _check_with_independent_readers(path, counts)
    assert [m.data for m in got["/tether/theta"]] == [math.sin(i / 50) for i in range(500)]
    assert got["/tether/drag"][3].header.frame_id == "lvlh"
    ours = BagReader(path).open()
    assert {t.name: t.message_count for t in ours.topics.values()} == counts
    assert ours.complete and ours.duration_ns == 499 * 29_000_000_000
    theta = [msg.data for _m, msg in ours.decoded(["/tether/theta"])]
    assert theta == [m.data for m in got["/tether/theta"]]
    drag = [(m.log_time_ns, m.publish_time_ns) for m in ours.messages(["/tether/drag"])]
    assert all(a == b for a, b in drag)  # publish time = header stamp
    assert BagReader(path / "synthetic_0.mcap").open().message_count == ours.message_count  # the lone file too


@pytest.mark.slow  # several seconds: `make test` only
def test_reference_bag_equals_library_run():
    """The committed Fig. 4 bag: every reader takes it, and its theta series is the library run's."""
    from tether_sim.config.scenario import load_scenario
    from tether_sim.core.simulation import Simulation

    r = BagReader(REFERENCE).open()
    res = Simulation(load_scenario(str(SCENARIOS / "paper_fig4.yaml"))).run()
    steps = res.theta.size - 1
    counts = {t.name: t.message_count for t in r.topics.values()}
    for topic in ("/tether/theta", "/tether/theta_rate", "/tether/psi", "/tether/drag", "/clock",
                  "/atmosphere/density", "/atmosphere/is_day"):
        assert counts[topic] == steps, topic
    assert counts["/tether/horizontal_crossing"] == len(res.crossings)
    series = load_series(r)
    assert np.max(np.abs(series.theta - res.theta[1:])) < 1e-9
    assert np.max(np.abs(series.psi - res.psi[1:])) < 1e-9
    assert abs(series.crossings[0]["orbit"] - res.first_crossing.orbit) < 0.01
    assert series.scenario["steps"] == steps
    _check_with_independent_readers(REFERENCE, counts)
    assert REFERENCE.joinpath("paper_fig4_0.mcap").stat().st_size <= 2_000_000


# --- bad files: one BagError, one line -------------------------------------------------------------------------

def _bad_files(tmp: Path, good: Path) -> dict[str, Path]:
    from mcap.writer import Writer

    src = (good / "synthetic_0.mcap").read_bytes()
    files = {"missing": tmp / "nope.mcap", "empty": tmp / "empty.mcap", "truncated": tmp / "truncated.mcap",
             "corrupt": tmp / "corrupt.mcap", "not_mcap": tmp / "text.mcap", "not_ros2": tmp / "json.mcap",
             "empty_dir": tmp / "empty_dir", "header_only": tmp / "header.mcap"}
    files["empty"].write_bytes(b"")
    files["truncated"].write_bytes(src[: len(src) // 2])
    data = bytearray(src)
    mid = len(data) // 3
    data[mid:mid + 64] = bytes(64)
    files["corrupt"].write_bytes(bytes(data))
    files["not_mcap"].write_text("rosbag2_bagfile_information: {}\n")
    with open(files["not_ros2"], "wb") as f:
        w = Writer(f)
        w.start(profile="", library="test")
        sid = w.register_schema("x", "jsonschema", b"{}")
        cid = w.register_channel("/x", "json", sid)
        w.add_message(cid, 1, b"{}", 1)
        w.finish()
    files["empty_dir"].mkdir()
    files["header_only"].write_bytes(src[:40])
    return files


def test_bad_files_are_one_clear_error(tmp_path, bag):
    for kind, path in _bad_files(tmp_path, bag[0]).items():
        with pytest.raises(BagError) as info:
            r = BagReader(path).open()
            list(r.messages())
        msg = str(info.value)
        assert "\n" not in msg and str(path) in msg, (kind, msg)
        assert {"missing": "does not exist", "empty": "is empty", "truncated": "truncated",
                "corrupt": "corrupt", "not_mcap": "not an MCAP file", "not_ros2": "not a ROS 2 bag",
                "empty_dir": "not a bag", "header_only": "truncated"}[kind] in msg, (kind, msg)
    meta_only = tmp_path / "broken_dir"
    meta_only.mkdir()
    (meta_only / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  storage_identifier: sqlite3\n")
    with pytest.raises(BagError, match="storage 'sqlite3'"):
        BagReader(meta_only).open()


def test_cli_and_replay_bad_file_exit_2(tmp_path, bag, ros_env):
    files = _bad_files(tmp_path, bag[0])
    for kind in ("missing", "truncated", "corrupt", "not_ros2"):
        for cmd in ([sys.executable, "-m", "tether_sim.cli.main", "bag", "info", str(files[kind])],
                    [sys.executable, "-m", "tether_sim.nodes.replay", str(files[kind])]):
            p = subprocess.run(cmd, capture_output=True, text=True, timeout=60, env=ros_env)
            assert p.returncode == 2, (kind, cmd, p.stderr)
            assert p.stderr.count("\n") == 1 and "error:" in p.stderr and "Traceback" not in p.stderr, p.stderr


# --- unfinished files: recovery ----------------------------------------------------------------------------------

def test_unfinished_file_recovers_complete_chunks(tmp_path):
    """A writer that never closes (a killed recorder): the flushed chunks are readable, the rest is not there."""
    from mcap.reader import NonSeekingReader
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    path = tmp_path / "killed"
    w = BagWriter(path, flush_interval_s=0).open()
    w.add_topic("/tether/theta", "std_msgs/msg/Float64", [_qos()])
    for i in range(300):
        w.write("/tether/theta", serialize_message(Float64(data=float(i))), i)
        if i in (99, 199):
            w.flush()
    snapshot = tmp_path / "snapshot"  # the file as a SIGKILL would leave it: 2 complete chunks, an open third
    snapshot.mkdir()
    shutil.copy(w.mcap_path, snapshot / "snapshot_0.mcap")
    with pytest.raises(BagError, match="truncated or unfinished.*--recover"):
        BagReader(snapshot).open()
    r = BagReader(snapshot, recover=True).open()
    assert not r.complete and r.message_count == 200
    assert [msg.data for _m, msg in r.decoded()] == [float(i) for i in range(200)]
    with open(snapshot / "snapshot_0.mcap", "rb") as f:  # the mcap library's own reader, no summary needed
        n = 0
        try:
            for _s, _c, _m in NonSeekingReader(f).iter_messages(log_time_order=False):
                n += 1
        except Exception:  # noqa: BLE001 -- it stops at the end of the complete records
            pass
    assert n == 200
    # metadata.yaml is rewritten at every flush: it names what the file holds
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == 200
    w.close()
    assert BagReader(path).open().message_count == 300


def test_unwritable_output_is_one_error_at_start(tmp_path):
    (tmp_path / "file").write_text("x")
    for bad in (tmp_path / "file" / "bag", Path("/proc/tether_bag"), tmp_path / "file"):
        with pytest.raises(BagError) as info:
            BagWriter(bad).open()
        assert "\n" not in str(info.value) and "cannot record to" in str(info.value)


def test_full_disk_fails_at_the_write(tmp_path):
    """/dev/full: every write fails with ENOSPC; the error is a BagError when the data reaches the file."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    with pytest.raises(BagError, match="No space left on device"):
        w = BagWriter(_dev_full(tmp_path), flush_interval_s=0).open()
        w.add_topic("/tether/theta", "std_msgs/msg/Float64")
        for i in range(10):
            w.write("/tether/theta", serialize_message(Float64(data=1.0)), i)
        w.flush()


def _dev_full(tmp_path: Path) -> Path:
    """A .mcap path that is /dev/full (a symlink), so every write gets ENOSPC."""
    link = tmp_path / "full.mcap"
    link.symlink_to("/dev/full")
    return link


# --- the recorder's clock index (ROS-free) ---------------------------------------------------------------------

def test_clock_index_gives_the_last_clock_sent_before():
    from tether_sim.protocol.recorder import ClockIndex

    idx = ClockIndex()
    assert idx.sim_time_at(5) == 0 and idx.latest_source_ns is None  # before the first /clock: 0 (rosbag2)
    for src, sim in ((100, 1_000), (200, 2_000), (300, 3_000)):
        assert idx.add(src, sim)
    assert not idx.add(250, 9_999)  # a /clock reordered by DDS does not move time back
    assert [idx.sim_time_at(t) for t in (99, 100, 150, 200, 299, 300, 10**12)] == \
        [0, 1_000, 1_000, 2_000, 2_000, 3_000, 3_000]
    assert idx.add(300, 3_500) and idx.sim_time_at(300) == 3_500  # equal source times: the later one
    assert idx.latest_source_ns == 300


def test_clock_index_memory_is_bounded():
    from tether_sim.protocol.recorder import ClockIndex

    idx = ClockIndex(max_entries=1000)
    for i in range(10_000):
        idx.add(i * 10, i)
    assert 500 <= len(idx) <= 1000
    assert idx.sim_time_at(99_995) == 9_999 and idx.sim_time_at(99_000) == 9_900
    assert idx.sim_time_at(5) == idx.sim_time_at(0) and idx.stale_lookups == 2  # forgotten: the oldest kept


def test_held_messages_wait_for_the_clock_sent_after_them():
    """A message whose /clock is still in flight gets that /clock's time once a later /clock arrives."""
    from tether_sim.protocol.recorder import ClockIndex, HeldMessages

    idx = ClockIndex()
    held = HeldMessages(idx, hold_ns=1000, max_held=5)
    idx.add(100, 1_000)
    assert held.offer("a", 150, now_ns=0) is None  # no /clock after it yet: held
    assert held.release(now_ns=10) == []
    idx.add(140, 1_400)  # the /clock sent before it arrives late (another delivery path)
    assert held.release(now_ns=20) == []  # still no /clock after it
    idx.add(200, 2_000)
    assert held.release(now_ns=30) == [("a", 1_400)]  # exact: the last /clock before it
    assert held.offer("b", 190, now_ns=40) == 1_400 and len(held) == 0  # certain at once
    # released in arrival order; after hold_ns anyway; everything at close; never more than max_held
    for i, src in enumerate((300, 250, 400)):
        assert held.offer(f"m{i}", src, now_ns=100) is None
    idx.add(350, 3_500)
    assert held.release(now_ns=110) == [("m0", 2_000), ("m1", 2_000)]  # m2 (400) has no later /clock yet
    assert held.release(now_ns=100 + 1000) == [("m2", 3_500)]  # waited hold_ns: the best known
    for i in range(7):
        held.offer(i, 10_000 + i, now_ns=2000)
    assert [item for item, _ in held.release(now_ns=2001)] == [0, 1] and len(held) == 5  # bounded
    assert [item for item, _ in held.release(now_ns=2002, everything=True)] == [2, 3, 4, 5, 6]
