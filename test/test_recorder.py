"""The recorder against the real nodes over loopback DDS: nothing lost, clean close, SIGKILL, bad output, full disk.

Runs start with ``autostart:=false`` and are resumed once the recorder is
subscribed to every topic, so the bag must hold every message the nodes
published: one per step on each state topic (the scenario message says how
many steps), one per crossing.  Every wait is a condition with a timeout.
"""

from __future__ import annotations

import resource
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import SCENARIOS, wait_for
from rosutil import Listener, Tail, by_topic

from tether_sim import bag as tbag
from tether_sim.bag import BagError, BagReader
from tether_sim.bag.report import load_series
from tether_sim.config.scenario import load_scenario
from tether_sim.core.simulation import Simulation
from tether_sim.nodes import qos

pytestmark = pytest.mark.ros  # DDS: deselected by `make test-fast`

FIG4 = str(SCENARIOS / "paper_fig4.yaml")
STATE = [qos.THETA, qos.THETA_RATE, qos.PSI, qos.DRAG, qos.CLOCK, qos.DENSITY, qos.IS_DAY]
RECORDED = STATE + [qos.SCENARIO, qos.CROSSING, qos.DIAGNOSTICS]


def library(**overrides):
    sim = Simulation(load_scenario(FIG4, overrides))
    return sim, sim.run()


def ros_args(**params) -> list[str]:
    params = {"realtime_factor": 0.0, **params}  # full speed unless a test paces it (the default is 1000x)
    out = ["--ros-args", "--params-file", FIG4]
    for k, v in params.items():
        out += ["-p", f"{k}:={v}"]
    return out


@pytest.fixture
def listener(domain_id):
    lst = Listener(domain_id)
    yield lst
    lst.close()


def wait_recorder_subscribed(listener: Listener, name: str = "recorder", timeout: float = 30.0) -> None:
    def ready() -> bool:
        return all(any(i.node_name == name for i in listener.node.get_subscriptions_info_by_topic(t))
                   for t in RECORDED)
    listener.wait(ready, timeout, f"{name} subscribed to {', '.join(RECORDED)}")


def wait_recorder_matched(log: Tail, topics=STATE, timeout: float = 30.0) -> None:
    """Until the recorder's own subscriptions report a matched publisher on each topic (its log lines)."""
    for t in topics:
        log.wait(f"{t}: 1 publisher matched", timeout)


def metadata_count(bag: Path, topic: str | None = None) -> int:
    try:
        info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    except (OSError, TypeError, KeyError, yaml.YAMLError):
        return -1
    if topic is None:
        return info["message_count"]
    return next((t["message_count"] for t in info["topics_with_message_count"]
                 if t["topic_metadata"]["name"] == topic), 0)


def check_complete_bag(path: Path, res, what: str) -> BagReader:
    """Counts equal what was published; theta equals the library; every reader takes the file."""
    r = BagReader(path).open()
    assert r.complete
    counts = {t.name: t.message_count for t in r.topics.values()}
    series = load_series(r)
    steps = series.scenario["steps"]
    assert steps == res.theta.size - 1
    for topic in STATE:
        assert counts.get(topic) == steps, f"{topic}: {counts.get(topic)} of {steps} published ({what})"
    assert counts[qos.SCENARIO] == 1
    assert counts.get(qos.CROSSING, 0) == len(res.crossings)
    assert counts.get(qos.DIAGNOSTICS, 0) >= 1
    assert np.max(np.abs(series.theta - res.theta[1:])) < 1e-9
    assert [round(c["orbit"], 6) for c in series.crossings] == [round(c.orbit, 6) for c in res.crossings]
    # QoS recorded as the publishers offered it
    assert r.topics[qos.CROSSING].offered_qos_profiles[0]["durability"] == "transient_local"  # even if empty
    assert r.topics[qos.THETA].offered_qos_profiles[0]["durability"] == "volatile"
    assert all(t.offered_qos_profiles[0]["reliability"] == "reliable" for t in r.topics.values())
    # log time = simulated time (the /clock before the message), monotonic per topic; publish time = stamp
    msgs = by_topic(r)
    for topic in STATE:
        logs = [m.log_time_ns for m in msgs[topic]]
        assert all(b >= a for a, b in zip(logs, logs[1:])), topic
    clock = [m.log_time_ns for m in msgs[qos.CLOCK]]
    assert clock[-1] == pytest.approx(res.time_s[-1] * 1e9, abs=1e3)
    assert all(m.publish_time_ns == tbag.stamp_ns(m.data) for m in msgs[qos.DRAG])
    from test_bag import _check_with_independent_readers
    _check_with_independent_readers(path, counts)
    return r


def test_bringup_records_every_message_at_the_default_rate(procs, listener, tmp_path):
    """Recorder in the bringup's executor (one process); --exit-when-done closes the bag cleanly.  Nine orbits
    in 6-degree steps: the first crossing (orbit 8.58) is in the bag."""
    sim, res = library(orbits=9.0, step_deg=6.0)
    assert res.crossings
    bag = tmp_path / "fig4"
    proc = procs.module("tether_sim.nodes.bringup", "--record", str(bag), "--exit-when-done",
                        *ros_args(autostart="false", orbits=9.0, step_deg=6.0))
    log = Tail(proc)
    wait_recorder_subscribed(listener)
    wait_recorder_matched(log)
    assert listener.call("/simulator/resume").success
    wait_for(lambda: proc.poll() is not None, 60, "bringup to finish")
    assert proc.returncode == 0, log.text()[-2000:]
    check_complete_bag(bag, res, "bringup, default rate")


def test_recorder_process_at_10x_rate_closes_on_sigterm(procs, listener, tmp_path):
    """Three node processes and the recorder's own: 10x the default rate (step_deg 0.2), SIGTERM closes it."""
    sim, res = library(step_deg=0.2, orbits=0.5)
    bag = tmp_path / "fast"
    args = ros_args(step_deg=0.2, orbits=0.5)
    sim_log = Tail(procs.module("tether_sim.nodes.simulator", *args, "-p", "autostart:=false"))
    procs.module("tether_sim.nodes.density_model", *args)
    procs.module("tether_sim.nodes.monitor", *args)
    rec = procs.module("tether_sim.nodes.recorder", "-o", str(bag))
    rec_log = Tail(rec)
    wait_recorder_subscribed(listener)
    wait_recorder_matched(rec_log)
    listener.wait(lambda: listener.node.count_subscribers(qos.DENSITY_REQUEST) >= 2, 30, "the density model")
    assert listener.call("/simulator/resume").success
    sim_log.wait("run 0 complete", 120)
    steps = res.theta.size - 1
    try:
        wait_for(lambda: all(metadata_count(bag, t) >= steps for t in STATE), 30, "every message flushed")
    except AssertionError:
        raise AssertionError(f"not all flushed ({steps} steps): "
                             f"{ {t: metadata_count(bag, t) for t in STATE} }") from None
    rec.send_signal(signal.SIGTERM)
    assert rec.wait(30) == 0, rec_log.text()
    assert "wrote" in rec_log.text()
    check_complete_bag(bag, res, "separate processes, 10x rate")


@pytest.mark.parametrize("sig, stop_at", [(signal.SIGINT, 150), (signal.SIGTERM, 420)],
                         ids=["sigint-150", "sigterm-420"])
def test_signal_during_bringup_recording_closes_a_complete_bag(procs, listener, tmp_path, sig, stop_at):
    """Ctrl-C / SIGTERM on ``bringup --record`` mid-run: exit 0, a complete bag that rosbags reads,
    holding every sample the simulator published (counted by an independent subscriber in this process)."""
    from rosbags.rosbag2 import Reader

    sim, res = library()
    bag = tmp_path / "stopped"
    proc = procs.module("tether_sim.nodes.bringup", "--record", str(bag),
                        *ros_args(autostart="false", realtime_factor=4000.0))
    log = Tail(proc)
    listener.wait_connected(monitor=False)
    wait_recorder_subscribed(listener)
    wait_recorder_matched(log)
    assert listener.call("/simulator/resume").success
    # a different point each time: mid-run, between the recorder's 1 s flushes
    listener.wait(lambda: len(listener.theta) >= stop_at, 60, f"{stop_at} samples")
    proc.send_signal(sig)
    wait_for(lambda: proc.poll() is not None, 30, "bringup to exit")
    assert proc.returncode == 0, log.text()[-3000:]
    assert "Traceback" not in log.text() and "RCLError" not in log.text(), log.text()[-3000:]
    published = -1
    while published != len(listener.theta):  # whatever was still in flight to the listener
        published = len(listener.theta)
        listener.hold(0.3)
    r = BagReader(bag).open()
    assert r.complete
    counts = {t.name: t.message_count for t in r.topics.values()}
    assert counts[qos.THETA] == published >= stop_at, (counts, published)
    for topic in (qos.THETA_RATE, qos.PSI, qos.CLOCK):
        assert counts[topic] == published, (topic, counts, published)
    theta = load_series(r).theta
    assert np.max(np.abs(theta - res.theta[1:theta.size + 1])) < 1e-9
    with Reader(bag) as rb:  # rosbags: the directory, metadata.yaml and summary
        assert {c.topic: c.msgcount for c in rb.connections}[qos.THETA] == published
    info = subprocess.run([sys.executable, "-m", "tether_sim.cli.main", "bag", "info", str(bag)],
                          capture_output=True, text=True, timeout=60)
    assert info.returncode == 0 and "complete" in info.stdout, info.stderr


def test_sigkill_keeps_everything_but_the_open_chunk(procs, tmp_path):
    """Kill -9 mid-run: the mcap library reads the complete chunks; BagReader(recover=True).open() too."""
    from mcap.reader import NonSeekingReader

    sim, res = library()
    bag = tmp_path / "killed"
    proc = procs.module("tether_sim.nodes.bringup", "--record", str(bag), *ros_args(realtime_factor=12000.0))
    Tail(proc)
    wait_for(lambda: metadata_count(bag, qos.THETA) >= 300, 60, "a few flushed chunks")
    flushed = metadata_count(bag)
    proc.send_signal(signal.SIGKILL)
    proc.wait(10)
    mcap_file = bag / "killed_0.mcap"
    with pytest.raises(BagError, match="truncated or unfinished"):
        BagReader(bag).open()
    n_mcap = 0
    with open(mcap_file, "rb") as f:
        try:
            for _s, _c, _m in NonSeekingReader(f).iter_messages(log_time_order=False):
                n_mcap += 1
        except Exception:  # noqa: BLE001 -- the reader stops where the killed writer stopped
            pass
    r = BagReader(bag, recover=True).open()
    assert not r.complete
    assert r.message_count == n_mcap >= flushed > 0
    theta = load_series(r).theta
    assert theta.size >= 300 and np.max(np.abs(theta - res.theta[1:theta.size + 1])) < 1e-9
    info = subprocess.run([sys.executable, "-m", "tether_sim.cli.main", "bag", "info", str(bag), "--recover"],
                          capture_output=True, text=True, timeout=60)
    assert info.returncode == 0 and "RECOVERED" in info.stdout and f"Messages:       {n_mcap}" in info.stdout


def test_unwritable_output_is_one_error_at_start(procs, tmp_path):
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "x").write_text("x")
    for out in ("/proc/tether_bag", str(tmp_path / "taken")):
        p = procs.module("tether_sim.nodes.recorder", "-o", out, stderr=subprocess.PIPE, stdout=subprocess.PIPE)
        _out, err = p.communicate(timeout=60)
        assert p.returncode == 2, err
        assert err.strip().count("\n") == 0 and err.startswith("recorder: error: cannot record to"), err


def _limit_file_size(limit: int):
    def apply() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write beyond the limit fails with EFBIG instead
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


def test_full_disk_is_one_error_and_the_bag_stays_readable(procs, listener, tmp_path):
    """The recorder's file may not grow beyond 150 kB (RLIMIT_FSIZE): one error line, a recoverable bag."""
    sim, res = library(step_deg=0.5)
    bag = tmp_path / "full"
    args = ros_args(step_deg=0.5)
    proc = procs.module("tether_sim.nodes.bringup", *args, "-p", "autostart:=false")
    Tail(proc)
    rec = procs.module("tether_sim.nodes.recorder", "-o", str(bag), preexec_fn=_limit_file_size(150_000))
    rec_log = Tail(rec)
    wait_recorder_subscribed(listener)
    wait_recorder_matched(rec_log)  # (volatile state topics: a sample before the match is not delivered)
    assert listener.call("/simulator/resume").success
    wait_for(lambda: rec.poll() is not None, 90, "the recorder to stop at the file-size limit")
    rec_log._thread.join(10)
    err = rec_log.text()
    assert rec.returncode == 1, err
    lines = [ln for ln in err.splitlines() if ln.startswith("recorder: error:")]
    assert len(lines) == 1 and "File too large" in lines[0] and "stay readable" in lines[0], err
    assert "Traceback" not in err
    with pytest.raises(BagError, match="truncated or unfinished"):
        BagReader(bag).open()
    r = BagReader(bag, recover=True).open()
    theta = load_series(r).theta
    assert r.message_count > 1000 and theta.size > 100
    assert np.max(np.abs(theta - res.theta[1:theta.size + 1])) < 1e-9
