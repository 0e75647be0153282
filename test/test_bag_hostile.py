"""Hostile bags: every damaged file, hostile metadata.yaml or wrong content is one BagError line.

The tools are run in-process through their ``main([...])`` (``tether-sim bag info|export|plot`` and
``replay``), so hundreds of cases take seconds: exit status 2 and exactly one ``error:`` line on
stderr, never a traceback (an exception escaping ``main`` fails the test), never a hang (each run is
timed), bounded memory (the process's peak RSS), and the source bag is never written to.

The property-based part (hypothesis, marker ``fuzz``) runs at the profile of tests/conftest.py:
``ci`` by default (inside ``make test``), ``HYPOTHESIS_PROFILE=release`` for a long run (``make test-fuzz``).
"""

from __future__ import annotations

import hashlib
import json
import math
import resource
import shutil
import struct
import time
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_bag import _qos, _synthetic

from tether_sim import topics as T
from tether_sim.bag import BagError, BagReader, BagWriter
from tether_sim.cli.main import main as cli_main

MAX_SECONDS_PER_RUN = 20.0
MAX_RSS_GROWTH_MB = 600


# --- helpers ---------------------------------------------------------------------------------------------------

def _digest(path: Path) -> str:
    h = hashlib.sha256()
    for f in sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def run_tool(capsys, argv: list[str]) -> tuple[int, str]:
    """``tether-sim ARGV`` in-process: (exit status, stderr); checks the one-line rule and the time."""
    capsys.readouterr()
    t = time.monotonic()
    rc = cli_main(argv)
    dt = time.monotonic() - t
    err = capsys.readouterr().err
    assert dt < MAX_SECONDS_PER_RUN, f"{argv} took {dt:.1f} s"
    assert "Traceback" not in err, err
    if rc != 0:
        assert rc == 2, (argv, rc, err)
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert len(lines) == 1 and "error:" in lines[0], (argv, err)
    return rc, err


def every_tool(capsys, bag: Path, tmp: Path, recover: bool = False) -> dict[str, tuple[int, str]]:
    """info, info --json, export, plot (and `plot bag`) of ``bag``: their (status, stderr)."""
    extra = ["--recover"] if recover else []
    out = {}
    out["info"] = run_tool(capsys, ["bag", "info", str(bag), *extra])
    out["json"] = run_tool(capsys, ["bag", "info", str(bag), "--json", *extra])
    out["export"] = run_tool(capsys, ["bag", "export", str(bag), "--csv", str(tmp / "out.csv"), *extra])
    out["plot"] = run_tool(capsys, ["bag", "plot", str(bag), "-o", str(tmp / "out.png"), *extra])
    return out


def assert_refused(results: dict[str, tuple[int, str]], needle: str, tools=("info", "json", "export", "plot")):
    for tool in tools:
        rc, err = results[tool]
        assert rc == 2 and needle in err, (tool, needle, err)


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    """A small complete bag (every contract type, chunks of 4 KiB so there are many chunk boundaries)."""
    path = tmp_path_factory.mktemp("good") / "good"
    _synthetic(path, steps=120, chunk_size=4096)
    return path


def content_bag(path: Path, items: list[tuple[str, str, Any, int]]) -> Path:
    """A complete bag holding ``items`` = (topic, type, ROS message, log time ns)."""
    from rclpy.serialization import serialize_message

    with BagWriter(path) as w:
        for topic, type_name, msg, t_ns in items:
            w.add_topic(topic, type_name, [_qos("transient_local" if topic in T.LATCHED else "volatile")])
            w.write(topic, serialize_message(msg), t_ns)
    return path


def series_items(thetas: list[float], scenario: Any = None, crossing_x: float | None = None) -> list:
    from geometry_msgs.msg import PointStamped
    from std_msgs.msg import Float64, String

    items: list = []
    if scenario is not None:
        items.append((T.SCENARIO, "std_msgs/msg/String",
                      String(data=scenario if isinstance(scenario, str) else json.dumps(scenario)), 0))
    for i, th in enumerate(thetas):
        t = (i + 1) * 1_000_000_000
        items.append((T.THETA, "std_msgs/msg/Float64", Float64(data=th), t))
        items.append((T.PSI, "std_msgs/msg/Float64", Float64(data=-1.0 + 0.05 * i), t))
    if crossing_x is not None:
        p = PointStamped()
        p.point.x, p.point.y, p.point.z = crossing_x, 1.0, math.pi / 2
        items.append((T.CROSSING, "geometry_msgs/msg/PointStamped", p, 5_000_000_000))
    return items


# --- metadata.yaml ----------------------------------------------------------------------------------------------

HOSTILE_METADATA = {
    "info is 5": "rosbag2_bagfile_information: 5\n",
    "info is a list": "rosbag2_bagfile_information: [1, 2]\n",
    "info is empty": "rosbag2_bagfile_information:\n",
    "document is a list": "- a\n- b\n",
    "document is a scalar": "just text\n",
    "document is empty": "",
    "not YAML": "rosbag2_bagfile_information: [\n",
    "not UTF-8": b"\xff\xfe\x00rosbag2",
    "files [5]": "rosbag2_bagfile_information: {storage_identifier: mcap, relative_file_paths: [5]}\n",
    "files [{a: 1}]": "rosbag2_bagfile_information: {storage_identifier: mcap, relative_file_paths: [{a: 1}]}\n",
    "files [~]": "rosbag2_bagfile_information: {storage_identifier: mcap, relative_file_paths: [~]}\n",
    "files is a string": "rosbag2_bagfile_information: {storage_identifier: mcap, relative_file_paths: abc}\n",
    "files is a mapping": "rosbag2_bagfile_information: {storage_identifier: mcap, relative_file_paths: {a: 1}}\n",
    "file with NUL": "rosbag2_bagfile_information: {storage_identifier: mcap, relative_file_paths: [\"a\\0b\"]}\n",
    "missing file": "rosbag2_bagfile_information: {storage_identifier: mcap, relative_file_paths: [nope.mcap]}\n",
    "storage is a list": "rosbag2_bagfile_information: {storage_identifier: [mcap], relative_file_paths: [x]}\n",
    "anchor bomb": "a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
                   "c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]\nd: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c]\n"
                   "rosbag2_bagfile_information: {storage_identifier: mcap, relative_file_paths: [*d]}\n",
}


@pytest.mark.parametrize("case", list(HOSTILE_METADATA))
def test_hostile_metadata_yaml_is_one_error(capsys, good, tmp_path, case):
    bag = tmp_path / "bag"
    shutil.copytree(good, bag)
    text = HOSTILE_METADATA[case]
    (bag / "metadata.yaml").write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(BagError) as info:
        BagReader(bag).open()
    assert "\n" not in str(info.value) and len(str(info.value)) < 600
    before = _digest(bag)
    assert_refused(every_tool(capsys, bag, tmp_path), "error:")
    assert _digest(bag) == before


# --- content ----------------------------------------------------------------------------------------------------

def test_non_finite_or_huge_theta_is_refused_by_plot(capsys, tmp_path):
    for value in (math.nan, 1e308, -math.inf):
        bag = content_bag(tmp_path / f"theta_{value}", series_items([0.1, value, 0.3], {"psi_start_rad": -1.0}))
        results = every_tool(capsys, bag, tmp_path)
        assert_refused(results, "theta sample 1 is", tools=("plot",))
        assert results["info"][0] == 0 and results["export"][0] == 0  # they show what the bag holds


def test_crossing_at_a_nan_orbit_is_refused(capsys, tmp_path):
    bag = content_bag(tmp_path / "nan_crossing", series_items([0.1, 0.2, 0.3], crossing_x=math.nan))
    results = every_tool(capsys, bag, tmp_path)
    assert_refused(results, "crossing 1", tools=("info", "json", "plot"))


def test_a_topic_of_another_type_is_refused(capsys, tmp_path):
    from std_msgs.msg import String

    bag = content_bag(tmp_path / "string_theta", [(T.THETA, "std_msgs/msg/String", String(data="0.5"), 1)])
    results = every_tool(capsys, bag, tmp_path)
    assert_refused(results, "has type std_msgs/msg/String, expected std_msgs/msg/Float64", tools=("export", "plot"))
    assert results["info"][0] == 0


@pytest.mark.parametrize("scenario, needle", [
    ([1, 2, 3], "a JSON list, not an object"),
    ({"derived": 5}, "derived is a JSON int, not an object"),
    ({"derived": {"omega_rad_s": 0}}, "derived.omega_rad_s must be > 0"),
    ({"derived": {"psi1_deg": "x"}}, "derived.psi1_deg is not a finite number"),
    ({"psi_start_rad": "zero"}, "psi_start_rad is not a finite number"),
    ({"parameters": [1]}, "parameters is a JSON list"),
    ({"parameters": {"mass_kg": -5}}, "/tether/scenario parameters"),
    ("not json", "is not JSON"),
    ("[" * 100_000, "is not JSON"),
])
def test_a_hostile_scenario_is_refused(capsys, tmp_path, scenario, needle):
    bag = content_bag(tmp_path / "scenario", series_items([0.1, 0.2, 0.3], scenario))
    results = every_tool(capsys, bag, tmp_path)
    tools = ("plot",) if needle == "/tether/scenario parameters" else ("export", "plot")
    assert_refused(results, needle, tools=tools)


def test_hostile_qos_metadata_is_refused(capsys, tmp_path):
    """Channel QoS that a player could not use: refused when the bag is opened, naming the field."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    good_profile = _qos()
    cases = {"depth abc": dict(good_profile, depth="abc"), "depth 1e30": dict(good_profile, depth=10**30),
             "depth -1": dict(good_profile, depth=-1), "no sec": dict(good_profile, deadline={"nsec": 5}),
             "history 7": dict(good_profile, history=7), "reliability x": dict(good_profile, reliability="x")}
    for case, profile in cases.items():
        bag = tmp_path / case.replace(" ", "_")
        with BagWriter(bag) as w:
            w.add_topic(T.THETA, "std_msgs/msg/Float64", [profile])
            w.write(T.THETA, serialize_message(Float64(data=1.0)), 1)
        results = every_tool(capsys, bag, tmp_path)
        assert_refused(results, "offered_qos_profiles")


# --- replay's options ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("option", [["--start-offset", "nan"], ["--start-offset", "inf"], ["--start-offset", "-1"],
                                    ["--depth", "100000000000"], ["--depth", "0"], ["--wait-timeout", "nan"],
                                    ["--wait-timeout", "inf"], ["--rate", "nan"], ["--rate", "inf"],
                                    ["--rate", "-1"], ["--rate", "1e-300"]])
def test_replay_refuses_non_finite_options(capsys, option):
    from tether_sim.nodes import replay

    with pytest.raises(SystemExit) as info:
        replay.main(["bags/reference/paper_fig4", *option])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("replay: error: " + option[0]), err


def test_replay_refuses_hostile_qos_and_long_topic_names(capsys, tmp_path, domain_id, monkeypatch):
    """In-process replay (its own context on the test's domain): one line, exit 2, before publishing."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from tether_sim.nodes import replay

    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    long_name = "/tether/" + "x" * 400
    bag = tmp_path / "long"
    with BagWriter(bag) as w:
        w.add_topic(long_name, "std_msgs/msg/Float64", [_qos()])
        w.write(long_name, serialize_message(Float64(data=1.0)), 1)
    assert replay.main([str(bag), "--rate", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot publish topic" in err, err
    bag = tmp_path / "latched_huge"  # a latched topic with more messages than MAX_DEPTH would keep
    with BagWriter(bag) as w:
        w.add_topic(T.THETA, "std_msgs/msg/Float64", [dict(_qos(), depth=7)])
        for i in range(3):
            w.write(T.THETA, serialize_message(Float64(data=float(i))), i)
    assert replay.main([str(bag), "--rate", "0"]) == 0
    assert "published 3 messages" in capsys.readouterr().out


# --- nothing written over an existing bag ------------------------------------------------------------------------

def test_a_writer_never_writes_over_an_existing_bag(good, tmp_path):
    bag = tmp_path / "existing"
    shutil.copytree(good, bag)
    before = _digest(bag)
    for target in (bag, bag / "good_0.mcap"):
        with pytest.raises(BagError, match="cannot record to"):
            BagWriter(target).open()
    assert _digest(bag) == before
    w = BagWriter(tmp_path / "never_opened")  # the constructor does no I/O
    assert not (tmp_path / "never_opened").exists()
    w.close()
    assert not (tmp_path / "never_opened").exists()


# --- truncation at every record boundary, byte flips, hostile metadata: properties -------------------------------

def _record_offsets(data: bytes) -> list[int]:
    """Start offset of every MCAP record (after the magic), and the footer magic's."""
    out, pos = [], 8
    while pos + 9 <= len(data) - 8:
        out.append(pos)
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        pos += 9 + length
    return out + [len(data) - 8]


@pytest.mark.fuzz
@pytest.mark.slow  # heavy for `make test-fast`'s inner loop; `make test` runs it
def test_truncated_at_every_record_boundary(capsys, good, tmp_path):
    """Every prefix that ends at a record boundary (and one byte either side): refused as truncated without
    --recover; with --recover, the complete chunks and nothing invented."""
    data = (good / "good_0.mcap").read_bytes()
    full = BagReader(good).open()
    everything = {(m.topic, m.log_time_ns, m.data) for m in full.messages()}
    records = _record_offsets(data)
    chunks = [o for o in records if data[o] == 0x06]  # opcode Chunk
    # every record boundary, and one byte short of every chunk's end (a chunk cut inside)
    after_chunk = [records[records.index(c) + 1] for c in chunks]
    offsets = sorted({o for o in records if 0 < o < len(data)} | {o - 1 for o in after_chunk})
    assert len(chunks) >= 7 and len(offsets) > 60
    rss = _rss_mb()
    f = tmp_path / "cut.mcap"
    counts = []
    for cut in offsets:
        f.write_bytes(data[:cut])
        rc, err = run_tool(capsys, ["bag", "info", str(f)])
        assert rc == 2 and ("truncated" in err or "not an MCAP file" in err), (cut, err)
        if cut in after_chunk:  # the tool's view of a recovery, once per chunk
            assert run_tool(capsys, ["bag", "info", str(f), "--recover"])[0] == 0, cut
        if cut >= records[1]:  # the header record is complete
            r = BagReader(f, recover=True).open()
            assert r.message_count <= full.message_count
            got = [(m.topic, m.log_time_ns, m.data) for m in r.messages()]
            assert set(got) <= everything and len(set(got)) == len(got)  # nothing invented, nothing twice
            counts.append(r.message_count)
    assert counts == sorted(counts) and counts[-1] == full.message_count  # never more, in the end all
    assert _rss_mb() - rss < MAX_RSS_GROWTH_MB


_HALF = max(10, settings.default.max_examples // 2)  # each example runs a whole tool


@pytest.mark.fuzz
@settings(max_examples=_HALF, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(flips=st.lists(st.tuples(st.integers(min_value=0), st.integers(min_value=1, max_value=255)),
                      min_size=1, max_size=8),
       tool=st.sampled_from(["info", "export", "plot", "recover"]))
def test_random_byte_flips(capsys, good, tmp_path_factory, flips, tool):
    """Any bytes of the file changed: the tools either work (a harmless byte) or say one line, exit 2."""
    data = bytearray((good / "good_0.mcap").read_bytes())
    for pos, xor in flips:
        data[pos % len(data)] ^= xor
    tmp = tmp_path_factory.mktemp("flip")
    bag = tmp / "flipped"
    shutil.copytree(good, bag)
    (bag / "good_0.mcap").write_bytes(bytes(data))
    before = _digest(bag)
    argv = {"info": ["bag", "info", str(bag), "--json"],
            "export": ["bag", "export", str(bag), "--csv", str(tmp / "x.csv")],
            "plot": ["bag", "plot", str(bag), "-o", str(tmp / "x.png")],
            "recover": ["bag", "info", str(bag), "--recover"]}[tool]
    rss = _rss_mb()
    run_tool(capsys, argv)
    assert _rss_mb() - rss < MAX_RSS_GROWTH_MB
    assert _digest(bag) == before


_yaml_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=30),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=10), inner, max_size=4),
    max_leaves=12)


@pytest.mark.fuzz
@settings(max_examples=_HALF, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(info=_yaml_values, where=st.sampled_from(["info", "storage_identifier", "relative_file_paths", "files"]),
       raw=st.one_of(st.none(), st.binary(max_size=200)))
def test_hostile_metadata_yaml_property(capsys, good, tmp_path_factory, info, where, raw):
    """Any YAML value in the fields a reader uses, or any bytes for metadata.yaml: never a traceback."""
    tmp = tmp_path_factory.mktemp("meta")
    bag = tmp / "bag"
    bag.mkdir()
    (bag / "good_0.mcap").symlink_to(good / "good_0.mcap")  # read-only use of the good file
    if raw is not None:
        text = raw
    else:
        doc = yaml.safe_load((good / "metadata.yaml").read_text())
        if where == "info":
            doc["rosbag2_bagfile_information"] = info
        else:
            doc["rosbag2_bagfile_information"][where] = info
        text = yaml.safe_dump(doc).encode()
    (bag / "metadata.yaml").write_bytes(text)
    before = _digest(good)
    rc, err = run_tool(capsys, ["bag", "info", str(bag)])
    assert _digest(good) == before
    try:
        BagReader(bag).open()
        opened = True
    except BagError as exc:
        opened = False
        assert "\n" not in str(exc)
    assert (rc == 0) == opened, err


@pytest.mark.fuzz
@settings(max_examples=max(5, settings.default.max_examples // 10),
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(flips=st.lists(st.tuples(st.integers(min_value=0), st.integers(min_value=1, max_value=255)),
                      min_size=1, max_size=4))
def test_replay_of_flipped_bytes(capsys, good, tmp_path_factory, domain_id, monkeypatch, flips):
    """replay in-process (its own context on the test's domain, --rate 0): it plays or says one line, exit 2."""
    from tether_sim.nodes import replay

    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    data = bytearray((good / "good_0.mcap").read_bytes())
    for pos, xor in flips:
        data[pos % len(data)] ^= xor
    f = tmp_path_factory.mktemp("replay") / "flipped.mcap"
    f.write_bytes(bytes(data))
    capsys.readouterr()
    t = time.monotonic()
    rc = replay.main([str(f), "--rate", "0", "--topics", T.THETA, T.CROSSING])
    err = capsys.readouterr().err
    assert time.monotonic() - t < MAX_SECONDS_PER_RUN and "Traceback" not in err
    assert rc in (0, 2), (rc, err)
    if rc == 2:
        assert err.count("\n") == 1 and err.startswith("replay: error:"), err
