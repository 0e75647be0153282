"""Bounded hostile-input fuzz against live nodes: runtime parameters of any value on every node, and
messages of any content on every topic a node subscribes.  No node dies, every bad value is refused with a
reason, and the run afterwards is still the library's.  A few seconds (HYPOTHESIS_PROFILE only sets the count)."""

from __future__ import annotations

import math
import random
import signal

import pytest
from conftest import SCENARIOS, wait_for
from rosutil import Listener, Tail

from tether_sim.config.scenario import load_scenario
from tether_sim.config.schema import PARAMS
from tether_sim.core.simulation import Simulation
from tether_sim.topics import JOINT_NAMES

pytestmark = [pytest.mark.ros, pytest.mark.fuzz]
FIG4 = str(SCENARIOS / "paper_fig4.yaml")
HOSTILE = [math.nan, math.inf, -math.inf, 0.0, -1.0, 1e308, 1e-320, -1e-320, 5.0, 1.0, 1e9, 2**63 - 1, -(2**63),
           True, "", "x" * 300, "exponential"]


def _set(lst: Listener, node: str, name: str, value):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    return lst.call(f"/{node}/set_parameters", SetParameters, req, timeout=20).results[0]


def test_hostile_parameters_and_messages_on_live_nodes(procs, domain_id):
    from geometry_msgs.msg import PointStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from tether_sim.nodes import qos

    res = Simulation(load_scenario(FIG4, {"orbits": 1.0})).run()
    steps = res.theta.size - 1
    lst = Listener(domain_id)
    try:
        proc = procs.module("tether_sim.nodes.bringup", "--no-scene", "--ros-args", "--params-file", FIG4, "-p",
                            "orbits:=1.0", "-p", "autostart:=false", "-p", "realtime_factor:=0.0")
        log = Tail(proc)
        lst.wait_connected()
        rng = random.Random(11)
        # 1. runtime parameters: every hostile value on a sample of parameters of each node
        names = {"simulator": [p.name for p in PARAMS if p.group != "control"],
                 "density_model": ["rho_day_kg_m3", "rho_night_kg_m3", "mass_kg", "gravitational_parameter_m3_s2",
                                   "altitude_km", "density_model"],
                 "monitor": ["warn_angle_deg", "out_of_plane_warn_deg"]}
        for node, name, value in (("simulator", "realtime_factor", 1e-320),
                                  ("simulator", "gravitational_parameter_m3_s2", 1e-320),
                                  ("density_model", "rho_day_kg_m3", 1e308), ("density_model", "rho_day_kg_m3", 1.0),
                                  ("density_model", "mass_kg", 5.0)):
            r = _set(lst, node, name, value)
            assert not r.successful and r.reason, (node, name, value, r.reason)
        refused, touched = 0, set()
        for node, pnames in names.items():
            for name in rng.sample(pnames, min(len(pnames), 8)):
                for value in rng.sample(HOSTILE, 6):
                    try:
                        r = _set(lst, node, name, value)
                    except (TypeError, ValueError, OverflowError):
                        continue  # rclpy cannot even build this Parameter message
                    touched.add((node, name))
                    if not r.successful:
                        refused += 1
                        assert r.reason, (node, name, value)
        assert refused > 20
        assert proc.poll() is None, log.text()[-3000:]
        # 2. messages of any content on every subscribed topic
        pubs = {t: lst.node.create_publisher(cls, t, q) for t, cls, q in (
            (qos.DENSITY_REQUEST, PointStamped, qos.REQUEST_QOS), (qos.DENSITY_STAMPED, PointStamped, qos.DENSITY_QOS),
            (qos.JOINT_STATES, JointState, qos.STATE_QOS), (qos.REEL_RATE_CMD, JointState, qos.STATE_QOS))}
        lst.wait(lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()), 30, "the nodes' subscriptions")
        floats = [math.nan, math.inf, -math.inf, 1e308, -1e308, 0.0, -1.0, 1e-320, 3.0]
        for _ in range(150):
            m = PointStamped()
            m.header.frame_id = rng.choice(["", "x", "/simulator#00000000"])
            m.point.x, m.point.y, m.point.z = (rng.choice(floats) for _ in range(3))
            pubs[qos.DENSITY_REQUEST].publish(m)
            pubs[qos.DENSITY_STAMPED].publish(m)
            js = JointState(name=rng.choice([[], ["in_plane_libration"], ["a", "b", "c"], list(JOINT_NAMES)]))
            js.position = [rng.choice(floats) for _ in range(rng.randint(0, 3))]
            js.velocity = [rng.choice(floats) for _ in range(rng.randint(0, 3))]
            js.effort = [rng.choice(floats) for _ in range(rng.randint(0, 3))]
            js.header.stamp.sec = rng.randint(0, 2**31 - 1)
            pubs[qos.JOINT_STATES].publish(js)
            pubs[qos.REEL_RATE_CMD].publish(js)
            lst.spin()
        scen = lst.node.create_publisher(String, qos.SCENARIO, qos.STATIC_QOS)
        for text in ("not json", '{"psi_start_rad": 0, "derived": {"omega_rad_s": 0}}', "[1]", '{"derived": 5}',
                     "x" * 2_000_000):
            scen.publish(String(data=text))
            lst.spin()
        lst.hold(1.0)
        assert proc.poll() is None, log.text()[-3000:]
        # 3. back to the scenario's values (each accepted), reset: the run is the library's
        lst.node.destroy_publisher(scen)
        original = {**load_scenario(FIG4, {"orbits": 1.0}), "autostart": False, "realtime_factor": 0.0}
        for node, name in sorted(touched):
            assert _set(lst, node, name, original[name]).successful, (node, name, original[name])
        assert lst.call("/simulator/reset").success
        log.wait("reset: run 1", 20)
        n0 = len(lst.theta)
        assert lst.call("/simulator/resume").success
        lst.wait(lambda: len(lst.theta) >= n0 + steps, 60, "the run after the fuzz")
        assert max(abs(a - b) for a, b in zip(lst.theta[n0:], res.theta[1:], strict=True)) < 1e-9
        assert "Traceback" not in log.text(), log.text()[-3000:]
        # 4. SIGTERM ends it promptly, exit 0
        proc.send_signal(signal.SIGTERM)
        wait_for(lambda: proc.poll() is not None, 10, "bringup to end on SIGTERM")
        assert proc.returncode == 0, log.text()[-2000:]
    finally:
        lst.close()
