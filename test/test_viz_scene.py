"""The 3D scene: its geometry (no ROS), the MarkerArray it builds, and the scene node over real DDS."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

from tether_sim.core.simulation import Simulation
from tether_sim.errors import ParameterError
from tether_sim.protocol.scene import FRAME, orbit_axes, parse_scenario, scene_state, subsatellite_position


def scenario_json(sim: Simulation, run: int = 0) -> str:
    """The /tether/scenario document as the simulator publishes it (the fields the scene reads)."""
    from tether_sim.nodes.params import json_safe

    return json.dumps({"run": run, "parameters": json_safe(sim.params), "derived": json_safe(sim.summary()),
                       "psi_start_rad": sim.psi_start, "psi_end_rad": sim.psi_end,
                       "theta_start_rad": sim.theta_start, "frame_id": "lvlh"})


def expected_scenes(stamps_ns: list[int], period_ns: int) -> list[int]:
    """Indices of the samples the scene node draws: the first at or after each multiple of the period (every
    sample for period 0), and the last one."""
    want: list[int] = []
    last_slot = None
    for i, ns in enumerate(stamps_ns):
        slot = ns // period_ns if period_ns > 0 else i
        if slot != last_slot:
            want.append(i)
            last_slot = slot
    if want[-1] != len(stamps_ns) - 1:
        want.append(len(stamps_ns) - 1)
    return want


@pytest.fixture(scope="module")
def fig4():
    sim = Simulation.from_scenario("paper_fig4", orbits=2.0)
    return sim, parse_scenario(scenario_json(sim)), sim.run()


# --- geometry ------------------------------------------------------------------------------------------------

def test_subsatellite_position_convention():
    """theta = 0: straight down (nadir); theta > 0 trails (against the velocity); phi > 0 toward the orbit normal;
    the distance is l.  Tolerance 1e-9 m on 1000 m."""
    for psi in (0.0, 1.0, 2.5, -2.0):
        u_r, u_v, u_n = orbit_axes(psi)
        p = np.array(subsatellite_position(psi, 0.0, 0.0, 1000.0))
        assert np.allclose(p, -1000.0 * np.array(u_r), atol=1e-9)
        p = np.array(subsatellite_position(psi, math.pi / 2, 0.0, 1000.0))
        assert np.allclose(p, -1000.0 * np.array(u_v), atol=1e-9)  # on the local horizontal, behind
        p = np.array(subsatellite_position(psi, 0.3, 0.2, 1000.0))
        assert abs(np.linalg.norm(p) - 1000.0) < 1e-9
        assert abs(p @ np.array(u_n) - 1000.0 * math.sin(0.2)) < 1e-9


def test_parse_scenario_reads_the_simulators_document(fig4):
    sim, sc, _ = fig4
    assert sc.psi_start_rad == sim.psi_start
    assert sc.omega_rad_s == sim.config.omega_rad_s
    assert abs(sc.psi1_rad - sim.psi1) < 1e-12
    assert sc.tether_length_m == 1000.0
    assert abs(math.sin(sc.theta0_day_rad) - sim.c_day / 3) < 1e-12  # Eq. (4)


@pytest.mark.parametrize("text, field", [
    ("not json", "scenario"),
    ("[]", "scenario"),
    ('{"parameters": {"tether_length_m": 1000, "earth_radius_km": 6378}, "derived": {}}', "psi_start_rad"),
    ('{"psi_start_rad": 0, "parameters": {"tether_length_m": -1, "earth_radius_km": 6378}, "derived": {}}',
     "tether_length_m"),
])
def test_parse_scenario_rejects_bad_documents(text, field):
    with pytest.raises(ParameterError) as exc:
        parse_scenario(text)
    assert field in str(exc.value) and "\n" not in str(exc.value)


def test_day_night_matches_the_drawn_shadow(fig4):
    """Independent check: in the orbit inset (to scale) the main body's dot is inside the drawn Earth shadow (a
    cylinder of the Earth's radius behind the Earth, away from the Sun) exactly on the paper's night arc
    Psi1 <= Psi < Psi1 + Psi2 (away from 1e-6 rad of the switches)."""
    sim, sc, _ = fig4
    nights = 0
    for t in np.linspace(0.0, 2 * sim.config.period_s, 2001):
        s = scene_state(sc, float(t), 0.5)
        rel = np.array(s.inset_main_body_m) - np.array(s.inset_center_m)
        sun = np.array(s.sun)
        assert abs(np.linalg.norm(rel) / s.inset_scale - sim.config.orbit_radius_m) < 1e-6  # on the orbit
        assert abs(s.inset_earth_radius_m / s.inset_scale - sc.earth_radius_m) < 1e-6
        in_shadow = rel @ sun < 0.0 and np.linalg.norm(rel - (rel @ sun) * sun) < s.inset_earth_radius_m
        x = (s.psi_rad + sim.psi1) % (2 * math.pi)  # 0 at dawn, 2 Psi1 at dusk
        if min(abs(x), abs(x - 2 * sim.psi1), abs(x - 2 * math.pi)) < 1e-6:
            continue
        assert s.is_day == (x < 2 * sim.psi1) == (not in_shadow), (t, x)
        assert s.equilibrium_rad == (sc.theta0_day_rad if s.is_day else sc.theta0_night_rad)
        nights += in_shadow
    assert 0.35 < nights / 2001 < 0.5  # Psi2 / 2 pi = 0.43 at 160 km


@pytest.mark.parametrize("shadow", ["cylindrical", "conical"])
def test_inclined_orbit_sun_and_shadow(shadow):
    """Beyond the paper (inclined orbit, offline Sun ephemeris): the Sun leaves the orbit plane by the beta
    angle, day/night is the core's lit fraction, and with the cylindrical shadow the inset's drawn shadow
    (a cylinder of the Earth's radius along -Sun) contains the main body's dot exactly when the core says
    night (away from 1e-6 rad of the switches)."""
    from tether_sim.core.orbit import OrbitGeometry

    sim = Simulation.from_scenario("paper_fig4", orbit_model="inclined", inclination_deg=51.6, raan_deg=30.0,
                                   shadow_model=shadow, orbits=1.0)
    sc = parse_scenario(scenario_json(sim))
    assert sc.orbit is not None
    geo = OrbitGeometry(sim.params, sim.config.omega_rad_s)
    geo.psi_ref = sim.psi_start
    switches = geo.switches(sim.psi_start, sim.psi_end)
    days = 0
    for t in np.linspace(0.0, sim.config.period_s, 721):
        s = scene_state(sc, float(t), 0.2)
        days += s.is_day
        sun = np.array(s.sun)
        assert abs(np.linalg.norm(sun) - 1.0) < 1e-12
        assert abs(math.asin(sun[2]) - float(geo.beta(s.psi_rad))) < 1e-9
        assert s.day_weight == pytest.approx(float(geo.lit_fraction(s.psi_rad)), abs=1e-12)
        if shadow == "cylindrical" and not np.any(np.abs(np.asarray(switches) - s.psi_rad) < 1e-6):
            rel = np.array(s.inset_main_body_m) - np.array(s.inset_center_m)
            in_shadow = rel @ sun < 0.0 and np.linalg.norm(rel - (rel @ sun) * sun) < s.inset_earth_radius_m
            assert in_shadow == (not s.is_day), t
    assert 0 < days < 721  # this orbit has a night


def test_psi_from_the_stamp_equals_the_library(fig4):
    """Psi of the scene (from the sim-time stamp rounded to 1 ns) equals the library's Psi of the sample: 1e-9 rad."""
    _, sc, res = fig4
    t = np.round(res.time_s * 1e9) * 1e-9
    psi = np.array([scene_state(sc, float(x), 0.0).psi_rad for x in t])
    assert np.max(np.abs(psi - res.psi)) < 1e-9


# --- markers (ROS messages, no DDS) -------------------------------------------------------------------------

def test_build_markers(fig4):
    from builtin_interfaces.msg import Time
    from visualization_msgs.msg import Marker

    from tether_sim.nodes.scene import build_markers

    _, sc, res = fig4
    i = 40
    s = scene_state(sc, float(res.time_s[i]), float(res.theta[i]))
    arr = build_markers(s, Time(sec=int(res.time_s[i]), nanosec=5), sc)
    ns = [m.ns for m in arr.markers]
    for want in ("main_body", "tether", "subsatellite", "local_vertical", "local_horizontal", "sun_direction",
                 "inset_earth", "inset_shadow", "inset_orbit", "inset_main_body", "status"):
        assert want in ns
    assert len(set((m.ns, m.id) for m in arr.markers)) == len(arr.markers)
    assert all(m.header.frame_id == FRAME and m.header.stamp.sec == int(res.time_s[i]) and m.header.stamp.nanosec == 5
               and m.action == Marker.ADD for m in arr.markers)
    by = {m.ns: m for m in arr.markers}
    end = by["tether"].points[1]
    assert np.allclose([end.x, end.y, end.z], s.subsatellite_m, atol=1e-9)
    p = by["subsatellite"].pose.position
    assert np.allclose([p.x, p.y, p.z], s.subsatellite_m, atol=1e-9)
    # the local horizontal is perpendicular to the local vertical and both pass through the main body
    a, b = by["local_vertical"].points, by["local_horizontal"].points
    dv = np.array([a[1].x - a[0].x, a[1].y - a[0].y, a[1].z - a[0].z])
    dh = np.array([b[1].x - b[0].x, b[1].y - b[0].y, b[1].z - b[0].z])
    assert abs(dv @ dh) < 1e-6 * np.linalg.norm(dv) * np.linalg.norm(dh)
    assert ("DAY" in by["status"].text) == s.is_day


def test_markers_say_night_in_the_shadow(fig4):
    from builtin_interfaces.msg import Time

    from tether_sim.nodes.scene import build_markers

    sim, sc, _ = fig4
    t_night = (math.pi - sc.psi_start_rad) / sc.omega_rad_s  # Psi = pi: the middle of the night
    t_day = (2 * math.pi - sc.psi_start_rad) / sc.omega_rad_s  # Psi = 2 pi: noon
    night = {m.ns: m for m in build_markers(scene_state(sc, t_night, 0.9), Time(), sc).markers}
    day = {m.ns: m for m in build_markers(scene_state(sc, t_day, 0.9), Time(), sc).markers}
    assert night["status"].text.startswith("NIGHT") and day["status"].text.startswith("DAY")
    assert night["sun_direction"].color != day["sun_direction"].color


def test_joint_values():
    from sensor_msgs.msg import JointState

    from tether_sim.nodes.scene import joint_values

    m = JointState(name=["tether_length", "in_plane_libration"], position=[900.0, 0.25])
    assert joint_values(m, 1000.0) == (0.25, 0.0, 900.0)
    with pytest.raises(ValueError):
        joint_values(JointState(name=["tether_length"], position=[1.0]), 1000.0)
    with pytest.raises(ValueError):
        joint_values(JointState(name=["in_plane_libration"], position=[float("nan")]), 1000.0)
    with pytest.raises(ValueError):
        joint_values(JointState(name=["in_plane_libration"], position=[]), 1000.0)


# --- the node over real DDS ----------------------------------------------------------------------------------

def test_scene_node_draws_the_run(fig4, domain_id):
    """A real SceneNode fed the library run's samples as /tether/joint_states (from another context): one scene
    per scene_period_s of sim time plus the last sample, each drawing its sample (1e-9 m); bad messages ignored."""
    import rclpy
    from conftest import wait_for
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from visualization_msgs.msg import MarkerArray

    from tether_sim import topics
    from tether_sim.nodes import qos
    from tether_sim.nodes.scene import SETTLE_S, SceneNode

    sim, sc, res = fig4
    period = 300.0
    ctx_a, ctx_b = Context(), Context()
    rclpy.init(context=ctx_a, domain_id=domain_id)
    rclpy.init(context=ctx_b, domain_id=domain_id)
    try:
        # topics of this test's own (remapped), so that no other run that shares the domain can cross-talk
        own = {t: f"/viz_test_{os.getpid()}{t}" for t in (qos.SCENE, qos.SCENARIO, qos.JOINT_STATES)}
        remaps = [a for t, o in own.items() for a in ("-r", f"{t}:={o}")]
        node = SceneNode(context=ctx_a, cli_args=["--ros-args", *remaps], parameter_overrides=[
                             rclpy.parameter.Parameter("scene_period_s", rclpy.Parameter.Type.DOUBLE, period)])
        ex_a = SingleThreadedExecutor(context=ctx_a)
        ex_a.add_node(node)
        feeder = rclpy.create_node("feeder", context=ctx_b)
        ex_b = SingleThreadedExecutor(context=ctx_b)
        ex_b.add_node(feeder)
        got: list[MarkerArray] = []
        feeder.create_subscription(MarkerArray, own[qos.SCENE], got.append, qos.STATE_QOS)
        pub_sc = feeder.create_publisher(String, own[qos.SCENARIO], qos.STATIC_QOS)
        pub_js = feeder.create_publisher(JointState, own[qos.JOINT_STATES], qos.STATE_QOS)

        def spin():
            ex_a.spin_once(timeout_sec=0.01)
            ex_b.spin_once(timeout_sec=0.01)

        # a bad scene_period_s is refused with a reason; the period stays
        refused = node.set_parameters([rclpy.parameter.Parameter("scene_period_s", rclpy.Parameter.Type.DOUBLE,
                                                                 -1.0)])[0]
        assert not refused.successful and "scene_period_s" in refused.reason
        assert node.period_ns == int(period * 1e9)
        wait_for(lambda: pub_js.get_subscription_count() >= 1 and pub_sc.get_subscription_count() >= 1
                 and feeder.count_publishers(own[qos.SCENE]) >= 1, 30, "discovery", poll=spin)
        pub_sc.publish(String(data="{not json"))  # ignored with a warning
        pub_sc.publish(String(data=scenario_json(sim)))
        wait_for(lambda: node._scenario is not None, 10, "the scenario", poll=spin)
        bad = JointState(name=["tether_length"], position=[1.0])  # no theta: ignored
        pub_js.publish(bad)
        stamps = []
        for t, th in zip(res.time_s, res.theta):
            m = JointState()
            ns = int(round(t * 1e9))
            m.header.stamp.sec, m.header.stamp.nanosec = ns // 10**9, ns % 10**9
            m.header.frame_id = "lvlh"
            m.name = list(topics.JOINT_NAMES)
            m.position = [float(th), 0.0, 1000.0]
            m.velocity = [0.0, 0.0, 0.0]
            m.effort = [0.0, 0.0, 0.0]
            pub_js.publish(m)
            stamps.append(ns)
            spin()
        # expected: the first sample at or after each multiple of the period, plus the last sample (drawn once the
        # stream pauses)
        want = expected_scenes(stamps, int(round(period * 1e9)))
        wait_for(lambda: len(got) >= len(want), 90 + SETTLE_S, f"{len(want)} scenes", poll=spin)
        for _ in range(20):
            spin()
        assert len(got) == len(want) == node.published
        # Fast DDS filters on the stamp: the samples between two scenes never reached the node's callback
        assert node._filter_sec is not None
        assert node.samples_seen < len(stamps) / 2, (node.samples_seen, len(stamps))
        for arr, i in zip(got, want):
            by = {m.ns: m for m in arr.markers}
            st = by["tether"].header.stamp
            assert st.sec * 10**9 + st.nanosec == stamps[i]
            s = scene_state(sc, stamps[i] * 1e-9, float(res.theta[i]))
            p = by["subsatellite"].pose.position
            assert np.allclose([p.x, p.y, p.z], s.subsatellite_m, atol=1e-9)
    finally:
        rclpy.try_shutdown(context=ctx_a)
        rclpy.try_shutdown(context=ctx_b)
