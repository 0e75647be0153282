"""First contact over real DDS: the simulator alone runs its own density model (bit-identical to the
library), paced by default so a depth-10 subscriber loses nothing; a plain subscriber started in another process
before any layout gets every sample; a foreign density request or reply never drives a step."""

from __future__ import annotations

import json
import random
import sys

import pytest
from conftest import REPO, SCENARIOS, wait_for
from rosutil import Listener, Tail

from tether_sim.config.scenario import load_scenario
from tether_sim.core.simulation import Simulation

pytestmark = pytest.mark.ros
FIG4 = str(SCENARIOS / "paper_fig4.yaml")


def library(**overrides):
    sim = Simulation(load_scenario(FIG4, overrides))
    return sim, sim.run()


def plain_subscriber(procs, depth: int, idle_s: float):
    p = procs.start(sys.executable, str(REPO / "test" / "plain_subscriber.py"), str(depth), str(idle_s))
    line = p.stdout.readline()
    assert line.strip() == "ready", line
    return p


def result(p) -> dict:
    out, _ = p.communicate(timeout=180)
    return json.loads(out.strip().splitlines()[-1])


LAYOUTS = {
    # name: (processes as [module, args...], orbits, subscriber depth, realtime_factor)
    "simulator alone, default pacing, depth-10 subscriber": ([["tether_sim.nodes.simulator"]], 0.5, 10, None),
    "bringup --record (make demo), full speed": ([["tether_sim.nodes.bringup", "--record", "{tmp}/bag",
                                                   "--exit-when-done"]], 2.0, 5000, 0.0),
    "one process per node, full speed": ([["tether_sim.nodes.simulator"], ["tether_sim.nodes.density_model"],
                                          ["tether_sim.nodes.monitor"]], 2.0, 5000, 0.0),
}


@pytest.mark.parametrize("layout", list(LAYOUTS))
def test_a_subscriber_started_first_gets_every_sample(procs, tmp_path, layout):
    cmds, orbits, depth, rtf = LAYOUTS[layout]
    _, res = library(orbits=orbits)
    steps = res.theta.size - 1
    sub = plain_subscriber(procs, depth, idle_s=3.0)
    logs = []
    for cmd in cmds:  # each as a user would start it: no autostart games, no waiting for this test's node
        args = [a.replace("{tmp}", str(tmp_path)) for a in cmd[1:]]
        ros = ["--ros-args", "--params-file", FIG4, "-p", f"orbits:={orbits}"]
        if rtf is not None:
            ros += ["-p", f"realtime_factor:={rtf}"]
        logs.append(Tail(procs.module(cmd[0], *args, *ros)))
    got = result(sub)
    sim_log = logs[0]
    sim_log.wait("complete", 60)
    assert len(got["theta"]) == steps, f"{len(got['theta'])} of {steps} theta samples ({layout})"
    assert len(got["stamps"]) == steps + 1  # the initial sample too
    assert got["theta"] == [float(x) for x in res.theta[1:]]  # the library run, to the last bit
    assert got["stamps"] == [round(t * 1e9) for t in res.time_s]  # stamped with sim time
    assert "start-up wait" in sim_log.text()
    if len(cmds) == 1 and "bringup" not in cmds[0][0]:
        assert "density source: internal model" in sim_log.text()


def test_foreign_requests_and_replies_never_drive_a_step(procs, domain_id):
    """Another process floods /atmosphere/density_request and /atmosphere/density_stamped: the density model
    answers the foreign requests, the simulator takes none of those replies, and the run is the library's."""
    from geometry_msgs.msg import PointStamped

    from tether_sim.nodes import qos

    _, res = library(orbits=2.0)
    steps = res.theta.size - 1
    lst = Listener(domain_id)
    try:
        req_pub = lst.node.create_publisher(PointStamped, qos.DENSITY_REQUEST, qos.REQUEST_QOS)
        rep_pub = lst.node.create_publisher(PointStamped, qos.DENSITY_STAMPED, qos.DENSITY_QOS)
        log = Tail(procs.module("tether_sim.nodes.bringup", "--no-scene", "--ros-args", "--params-file", FIG4,
                                "-p", "orbits:=2.0", "-p", "autostart:=false", "-p", "realtime_factor:=0.0",
                                "-p", "density_source:=external"))
        lst.wait_connected()
        assert lst.call("/simulator/resume").success
        rng = random.Random(3)
        while len(lst.theta) < steps:
            for pub, frame in ((req_pub, "intruder"), (rep_pub, "intruder"), (rep_pub, "")):
                m = PointStamped()
                m.header.frame_id = frame
                m.point.x, m.point.y, m.point.z = rng.uniform(0, 1e-8), rng.uniform(0, 7), float(rng.randint(0, 50))
                pub.publish(m)
            lst.spin()
            wait_for(lambda: True, 1, "")
            if log.count("complete"):
                lst.hold(0.3)
                break
        assert len(lst.theta) == steps
        assert lst.theta == [float(x) for x in res.theta[1:]]
    finally:
        lst.close()


@pytest.mark.parametrize("law", ["rupp"])
def test_closed_loop_over_dds_equals_the_library(procs, domain_id, law):
    """bringup --controller: the simulator in reel_rate_source command steps in lockstep with the controller's
    /tether/reel_rate_cmd; theta and the tether length equal Simulation.run(controller)."""
    from sensor_msgs.msg import JointState

    from tether_sim.control import make_controller
    from tether_sim.nodes import qos

    params = load_scenario(FIG4, {"orbits": 1.0})
    res = Simulation(params).run(controller=make_controller(law, params))
    steps = res.theta.size - 1
    lst = Listener(domain_id)
    lengths: list[float] = []
    lst.node.create_subscription(JointState, qos.JOINT_STATES, lambda m: lengths.append(m.position[2]),
                                 qos.STATE_QOS)
    try:
        log = Tail(procs.module("tether_sim.nodes.bringup", "--no-scene", "--controller", law, "--ros-args",
                                "--params-file", FIG4, "-p", "orbits:=1.0", "-p", "autostart:=false", "-p",
                                "realtime_factor:=0.0"))
        lst.wait_connected()
        lst.wait(lambda: lst.node.count_publishers(qos.REEL_RATE_CMD) >= 1, 60, "the controller")
        assert lst.call("/simulator/resume").success
        lst.wait(lambda: len(lst.theta) >= steps and len(lengths) > steps, 120, "the closed-loop run")
        log.wait("complete", 30)
        assert "reel-rate command" not in log.text()  # no timeout, no refused command
        assert max(abs(a - b) for a, b in zip(lst.theta, res.theta[1:], strict=True)) < 1e-9
        assert max(abs(a - b) for a, b in zip(lengths[1:], res.length_m[1:], strict=True)) < 1e-6
        assert max(res.length_m) - min(res.length_m) > 1.0  # the law did reel
    finally:
        lst.close()
