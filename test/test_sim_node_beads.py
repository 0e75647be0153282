"""A beads tether in the ROS pipeline: the Stepper against the library's bead run, the shape and slack segments
(ROS-free), and a bringup over real DDS publishing, drawing, flagging and recording the beads (MCAP read back by
rosbags and by tether_sim's reader)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tether_sim import topics
from tether_sim.core import beads
from tether_sim.core.simulation import Simulation
from tether_sim.errors import ParameterError
from tether_sim.protocol.monitor import EventKind, Watch
from tether_sim.protocol.scene import (
    parse_scenario,
    scene_state,
    subsatellite_position,
    tether_shape,
    to_orbit_frame,
)

BEADS = {"tether_model": "beads", "tether_segments": 4, "tether_linear_density_kg_m": 4.6e-4,
         "tether_diameter_m": 1e-3}
"""A 1 mm tether of four segments (small N: the bead runs are the slow ones)."""
SLACK = {**BEADS, "tether_diameter_m": 0.0, "length_rate_m_s": 2.0, "length_max_m": 1000.2, "step_deg": 0.1,
         "orbits": 0.19 / 360.0}
"""Paid out at 2 m/s for 0.1 s, then the reel stops: the subsatellite stretches the tether (~60 N), rebounds, and
every segment is slack at the end of the second step (2.8 s)."""

def stepper_run(sim: Simulation):
    """Every sample of the Stepper with the library's step densities: rows (psi, theta, theta', phi, phi', l, l',
    T), the bead positions (radial, along-track, normal) and the segment tensions of each."""
    st = sim.stepper()
    rows, shapes, tensions = [st._row()], [st.bead_positions_m], [st.segment_tensions_n.copy()]
    while not st.done:
        a, b = st.peek()
        st.advance(sim.model.step_density(a, b))
        rows.append(st._row())
        shapes.append(st.bead_positions_m)
        tensions.append(st.segment_tensions_n.copy())
    return np.array(rows), shapes, tensions


@pytest.fixture(scope="module")
def short_beads():
    sim = Simulation.from_scenario("paper_fig4", orbits=0.02, **BEADS)
    return sim, sim.run(), stepper_run(sim)


def test_stepper_is_the_library_bead_run_to_the_bit(short_beads):
    """Same schedule, the same bits: the chord's theta, phi, l, the tension and every sample's bead positions."""
    sim, res, (rows, shapes, _t) = short_beads
    assert rows.shape[0] == res.psi.size
    assert np.array_equal(rows[:, 0], res.psi)
    for col, ref in ((1, res.theta), (3, res.phi), (5, res.length_m), (7, res.tension_n)):
        assert np.array_equal(rows[:, col], ref)
    run = beads.integrate(beads.BeadModel.from_sim(sim), sim)
    assert all(np.array_equal(s, beads.shape(y, BEADS["tether_segments"])[0]) for s, y in zip(shapes, run.states))
    assert np.array_equal(shapes[-1], res.tether_shape_m)
    assert shapes[0].shape == (BEADS["tether_segments"] + 1, 3)


def test_stepper_of_beads_takes_reel_commands():
    """A commanded reel rate is the scenario's rate law to the bit (same start, same steps); the simulator node
    takes ``reel_rate_source: command`` with beads."""
    sim = Simulation.from_scenario("paper_fig4", orbits=0.01, length_rate_m_s=0.5, **BEADS)
    law = sim.run()
    cmd = sim.run(controller=lambda state: 0.5)
    assert np.array_equal(cmd.psi, law.psi) and np.array_equal(cmd.theta, law.theta)
    assert np.array_equal(cmd.length_m, law.length_m)
    assert cmd.length_m[-1] - cmd.length_m[0] == pytest.approx(0.5 * (cmd.time_s[-1]), rel=1e-3)
    from tether_sim.nodes.simulator import build

    assert build({**sim.params, "reel_rate_source": "command"}).tether.model == "beads"


def test_rigid_stepper_has_no_beads():
    st = Simulation.from_scenario("paper_fig4", orbits=0.01).stepper()
    assert st.beads is None
    with pytest.raises(ParameterError, match="tether_model"):
        _ = st.bead_positions_m


# --- shape and slack, ROS-free ---------------------------------------------------------------------------------

def test_orbit_frame_and_bow(short_beads):
    """The beads' last point is the scene's subsatellite of the chord (1e-6 m); a straight tether has no bow, a
    bead moved off the chord by 3 m bows 3 m."""
    sim, res, (rows, shapes, _t) = short_beads
    psi, theta, phi, length = rows[-1, 0], rows[-1, 1], rows[-1, 3], rows[-1, 5]
    pts = to_orbit_frame(psi, shapes[-1])
    assert pts[0] == (0.0, 0.0, 0.0)
    assert np.allclose(pts[-1], subsatellite_position(psi, theta, phi, length), atol=1e-6)
    straight = tether_shape([(0.0, 0.0, 0.0), (0.0, -500.0, 0.0), (0.0, -1000.0, 0.0)])
    assert straight.bow_m == 0.0 and straight.bow_index == 0
    bent = tether_shape([(0.0, 0.0, 0.0), (3.0, -500.0, 0.0), (0.0, -1000.0, 0.0)])
    assert bent.bow_m == pytest.approx(3.0, abs=1e-12) and bent.bow_index == 1
    with pytest.raises(ParameterError, match="beads"):
        tether_shape([(0.0, 0.0, 0.0)])
    with pytest.raises(ParameterError, match="beads"):
        tether_shape([(0.0, 0.0, 0.0), (math.nan, 0.0, 0.0)])


def _watch(run: str = "sim#1:0") -> Watch:
    w = Watch(math.radians(80.0), math.radians(10.0))
    w.on_scenario({"derived": {"omega_rad_s": 1e-3}, "run_id": run.split(":")[0], "run": 0,
                   "psi_start_rad": 0.0, "psi_end_rad": 10.0})
    return w


def test_watch_flags_each_segment_going_slack():
    """One slack event per segment entering slack (its name, tension, length); again after it was taut; the
    diagnostics say which; segments of another run, duplicates and earlier stamps are ignored."""
    w = _watch()
    names = topics.segment_names(3)
    assert names == ["segment_1", "segment_2", "segment_3"]
    assert w.on_sample(0, 0.5, 0.0, run="sim#1:0") == ([], None)
    assert w.on_segments(0, names, [0.1, 0.1, 0.1], [250.0] * 3, run="sim#1:0") == ([], None)
    ev, why = w.on_segments(1000, names, [0.0, 0.1, 0.0], [249.0, 250.0, 248.0], run="sim#1:0")
    assert why is None
    assert [(e.kind, e.segment, e.value, e.ref) for e in ev] == [
        (EventKind.SLACK, "segment_1", 0.0, 249.0), (EventKind.SLACK, "segment_3", 0.0, 248.0)]
    assert ev[0].time_s == pytest.approx(1e-6, rel=1e-12)
    assert w.on_segments(2000, names, [0.0, 0.0, 0.0], [249.0] * 3, run="sim#1:0")[0][0].segment == "segment_2"
    assert w.on_segments(2000, names, [0.0, 0.0, 0.0], [249.0] * 3, run="sim#1:0") == ([], None)  # duplicate
    assert w.on_segments(3000, names, [0.1, 0.1, 0.1], [250.0] * 3, run="sim#1:0") == ([], None)
    assert [e.segment for e in w.on_segments(4000, names, [0.1, 0.0, 0.1], [250.0] * 3, run="sim#1:0")[0]] == [
        "segment_2"]
    assert w.on_segments(5000, names, [0.0] * 3, [1.0] * 3, run="other#2:0")[1]  # another simulator: ignored
    assert w.on_segments(6000, names, [0.0] * 2, [1.0] * 3, run="sim#1:0")[1]  # malformed: ignored
    assert w.on_segments(6000, names, [math.nan] * 3, [1.0] * 3, run="sim#1:0")[1]  # not finite: ignored
    assert w.on_sample(7000, 0.5, 0.0, run="sim#1:0") == ([], None)
    level, message, values = w.status()
    assert level == 2 and "segment" in message
    assert values["slack_segment_events"] == "4" and values["slack_segments"] == "segment_2"


def test_watch_of_a_rigid_run_reports_no_segments():
    w = _watch()
    w.on_sample(0, 0.5, 0.0, run="sim#1:0")
    assert "slack_segments" not in w.status()[2]


def test_markers_of_a_beads_tether(short_beads):
    """The rigid markers stay as they are (same order, ids and points but the tether's); the tether goes through
    the beads; the chord, the beads, the bow and its label are added after."""
    from builtin_interfaces.msg import Time
    from test_viz_scene import scenario_json

    from tether_sim.nodes.scene import build_markers

    sim, res, (rows, shapes, _t) = short_beads
    sc = parse_scenario(scenario_json(sim))
    t = (rows[-1, 0] - sim.psi_start) / sim.config.omega_rad_s
    s = scene_state(sc, t, rows[-1, 1], rows[-1, 3], rows[-1, 5])
    rigid = [(m.ns, m.id, [(p.x, p.y, p.z) for p in m.points]) for m in build_markers(s, Time(), sc).markers]
    shape = tether_shape(to_orbit_frame(rows[-1, 0], shapes[-1]))
    beads = build_markers(s, Time(), sc, shape).markers
    assert [(m.ns, m.id) for m in beads[:len(rigid)]] == [(ns, i) for ns, i, _ in rigid]
    for m, (ns, _i, pts) in zip(beads, rigid):
        if ns != "tether":
            assert [(p.x, p.y, p.z) for p in m.points] == pts
    by = {m.ns: m for m in beads}
    assert [(p.x, p.y, p.z) for p in by["tether"].points] == list(shape.points_m)
    assert [m.ns for m in beads[len(rigid):]] == ["tether_chord", "tether_beads", "max_bow", "max_bow_label"]
    assert len(by["tether_beads"].points) == BEADS["tether_segments"] - 1
    assert by["max_bow_label"].text == f"bow {shape.bow_m:.2f} m"


# --- over real DDS: bringup with the recorder --------------------------------------------------------------------

def test_bringup_publishes_draws_flags_and_records_the_beads(procs, domain_id, tmp_path):
    """A beads run paid out until its segments go slack, in one bringup with --record: every sample's shape on
    /tether/beads (orbit_frame, the sample's stamp, the Stepper's positions to 1e-9 m), its segments on
    /tether/segments, a /tether/slack event per segment naming it, scenes through the beads; junk on both topics is
    ignored with a warning (and recorded); the MCAP read back by rosbags and by tether_sim's reader gives the same
    shapes."""
    from conftest import SCENARIOS
    from geometry_msgs.msg import Point, PointStamped, Pose, PoseArray
    from rosutil import PlainNode, Tail
    from sensor_msgs.msg import JointState
    from visualization_msgs.msg import MarkerArray

    from tether_sim.nodes import qos

    sim = Simulation.from_scenario("paper_fig4", **SLACK)
    rows, shapes, tensions = stepper_run(sim)
    assert np.all(tensions[-1] == 0.0) and np.all(tensions[0] > 0.0)  # the run does go slack
    want = [to_orbit_frame(r[0], p) for r, p in zip(rows, shapes)]
    stamps = [int(round((r[0] - sim.psi_start) / sim.config.omega_rad_s * 1e9)) for r in rows]

    probe = PlainNode(domain_id, "beads_probe")
    got: dict[str, list] = {qos.BEADS: [], qos.SEGMENTS: [], qos.SLACK: [], qos.SCENE: [], qos.JOINT_STATES: []}
    subs = [probe.node.create_subscription(kind, name, got[name].append, qos.TOPICS[name][1]) for name, kind in (
        (qos.BEADS, PoseArray), (qos.SEGMENTS, JointState), (qos.SLACK, PointStamped), (qos.SCENE, MarkerArray),
        (qos.JOINT_STATES, JointState))]
    out = tmp_path / "beads"
    # the initial sample waits for the five joint-state readers: recorder (and its theta), monitor, scene, probe
    params = [a for k, v in {**SLACK, "realtime_factor": 0.0, "scene_period_s": 0.0, "autostart": "false",
                             "start_wait_s": 0.5, "wait_for_subscribers": 5}.items() for a in ("-p", f"{k}:={v}")]
    proc = procs.module("tether_sim.nodes.bringup", "--record", str(out), "--exit-when-done", "--ros-args",
                        "--params-file", str(SCENARIOS / "paper_fig4.yaml"), *params)
    log = Tail(proc)
    try:
        probe.wait(lambda: all(s.get_publisher_count() >= 1 for s in subs), 60, "the bringup's beads topics")
        log.wait("/tether/beads", 30)  # the recorder matched it too
        # junk from another publisher: a shape with a non-finite bead, segments without their tensions
        bad_shape, bad_segments = PoseArray(), JointState(name=["segment_1"], position=[1.0])
        bad_shape.poses = [Pose(position=Point(x=math.nan)), Pose()]
        junk = [(probe.node.create_publisher(PoseArray, qos.BEADS, qos.STATE_QOS), bad_shape),
                (probe.node.create_publisher(JointState, qos.SEGMENTS, qos.STATE_QOS), bad_segments)]
        probe.wait(lambda: all(p.get_subscription_count() >= 2 for p, _m in junk), 30, "the junk's readers")
        for p, m in junk:
            p.publish(m)
        from std_srvs.srv import Trigger

        client = probe.node.create_client(Trigger, "/simulator/resume")
        probe.wait(client.service_is_ready, 30, "/simulator/resume")
        future = client.call_async(Trigger.Request())
        probe.wait(future.done, 30, "the resume reply")
        probe.wait(lambda: proc.poll() is not None, 90, "the bringup to finish the run")
        probe.wait(lambda: len(got[qos.SLACK]) >= 4 and len(got[qos.BEADS]) >= len(rows), 10, "events and shapes")
    finally:
        probe.close()
    assert proc.returncode == 0, log.text()[-3000:]
    assert log.count("ignoring a /tether/beads message") == 1 and log.count("ignoring a message on /tether/segments")

    n = SLACK["tether_segments"]
    beads = [m for m in got[qos.BEADS] if len(m.poses) == n + 1]  # not the junk (the probe hears its own)
    assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in beads] == stamps
    assert {m.header.frame_id for m in beads} == {"orbit_frame"}
    for m, w in zip(beads, want):
        assert np.allclose([(p.position.x, p.position.y, p.position.z) for p in m.poses], w, atol=1e-9, rtol=0)
    js = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec: m for m in got[qos.JOINT_STATES]}
    assert np.allclose([js[s].position[0] for s in stamps], rows[:, 1], atol=1e-12, rtol=0)
    seg = [m for m in got[qos.SEGMENTS] if len(m.effort) == n]
    assert [list(m.name) for m in seg] == [topics.segment_names(4)] * len(rows)
    assert np.allclose([list(m.effort) for m in seg], tensions, atol=1e-12, rtol=0)
    assert all(m.header.frame_id == js[stamps[0]].header.frame_id for m in seg)  # the run identity
    slack = sorted((m.header.frame_id, m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) for m in got[qos.SLACK])
    first = next(s for s, t in zip(stamps, tensions) if np.all(t == 0.0))
    assert [(f, t) for f, t in slack if f.startswith("segment_")] == [(n, first) for n in topics.segment_names(4)]
    scenes = {m.markers[0].header.stamp.sec * 10**9 + m.markers[0].header.stamp.nanosec: m for m in got[qos.SCENE]}
    assert set(scenes) == set(stamps)  # scene_period_s 0: every sample, drawn (at last) with its shape
    for s, w in zip(stamps, want):
        by = {m.ns: m for m in scenes[s].markers}
        assert np.allclose([(p.x, p.y, p.z) for p in by["tether"].points], w, atol=1e-9, rtol=0)
        assert "max_bow" in by

    # the MCAP, read back by rosbags (independent) and by tether_sim's reader
    from rosbags.highlevel import AnyReader

    with AnyReader([out]) as reader:
        conns = [c for c in reader.connections if c.topic == qos.BEADS]
        assert [c.msgtype for c in conns] == ["geometry_msgs/msg/PoseArray"]
        recorded = [reader.deserialize(raw, c.msgtype) for c, _t, raw in reader.messages(connections=conns)]
        assert len(recorded) == len(stamps) + 1  # the junk is recorded too (nothing recorded is lost)
        recorded = [m for m in recorded if len(m.poses) == n + 1]
        assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in recorded] == stamps
        for m, w in zip(recorded, want):
            assert np.allclose([(p.position.x, p.position.y, p.position.z) for p in m.poses], w, atol=1e-9,
                               rtol=0)
        assert sum(1 for c, _t, _r in reader.messages(connections=[c for c in reader.connections
                                                                  if c.topic == qos.SEGMENTS])) == len(rows) + 1
    from tether_sim.bag import BagReader

    with BagReader(out) as r:
        mine = [msg for _m, msg in r.decoded([qos.BEADS]) if len(msg.poses) == n + 1]
    assert [[(p.position.x, p.position.y, p.position.z) for p in m.poses] for m in mine] == [
        [(p.position.x, p.position.y, p.position.z) for p in m.poses] for m in beads]


def test_bringup_with_the_controller_reels_the_beads_tether_as_the_library(procs, domain_id):
    """bringup --controller robust, tether_model beads: the controller's /tether/reel_rate_cmd pays out and takes
    up the deployer-side segment over DDS, every joint-state sample the bits of Simulation.run(controller=law)."""
    from conftest import SCENARIOS
    from rosutil import Listener, Tail
    from sensor_msgs.msg import JointState

    from tether_sim.config.scenario import load_scenario
    from tether_sim.control import make_controller
    from tether_sim.nodes import qos

    fig4 = str(SCENARIOS / "paper_fig4.yaml")
    over = {**BEADS, "orbits": 0.05}
    params = load_scenario(fig4, {**over, "controller": "robust"})
    lib = Simulation(params).run(controller=make_controller("robust", params))
    assert np.ptp(lib.length_m) > 10.0  # m: the law does reel
    lst = Listener(domain_id)
    got: list = []
    lst.node.create_subscription(JointState, qos.JOINT_STATES, got.append, qos.STATE_QOS)
    args = [a for k, v in {**over, "realtime_factor": 0.0, "autostart": "false"}.items() for a in ("-p", f"{k}:={v}")]
    log = Tail(procs.module("tether_sim.nodes.bringup", "--controller", "robust", "--no-scene", "--no-monitor",
                            "--exit-when-done", "--ros-args", "--params-file", fig4, *args))
    try:
        lst.wait_connected(monitor=False)
        assert lst.call("/simulator/resume").success
        lst.wait(lambda: len(got) >= lib.theta.size, 60, f"{lib.theta.size} joint_states samples")
        lst.hold(0.3)
    finally:
        lst.close()
    assert len(got) == lib.theta.size, log.text()[-2000:]
    assert np.array_equal([m.position[0] for m in got], lib.theta)
    assert np.array_equal([m.position[2] for m in got], lib.length_m)
    assert "no reel-rate command" not in log.text() and "Traceback" not in log.text()
