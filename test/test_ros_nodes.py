"""ROS 2 nodes over real DDS (loopback only, a domain per test): the Fig. 4 pipeline against the library.

Every wait is on a condition with a timeout.  Children are started with
``autostart:=false`` and resumed once this test's subscriber is connected, so
the subscriber sees the run from its first step.
"""

from __future__ import annotations

import math
import re
import signal

import numpy as np
import pytest
from conftest import SCENARIOS
from rosutil import Listener, Tail, max_diff

from tether_sim.config.scenario import load_scenario
from tether_sim.core.simulation import Simulation

pytestmark = pytest.mark.ros  # DDS: deselected by `make test-fast`

FIG4 = str(SCENARIOS / "paper_fig4.yaml")
PARAMS = ["--ros-args", "--params-file", FIG4, "-p", "realtime_factor:=0.0"]  # full speed, asked explicitly


@pytest.fixture(scope="module")
def library():
    """The library run of Fig. 4 (same step schedule as the nodes)."""
    sim = Simulation(load_scenario(FIG4))
    return sim, sim.run()


@pytest.fixture
def listener(domain_id):
    lst = Listener(domain_id)
    yield lst
    lst.close()


def check_run(listener: Listener, library, what: str) -> None:
    """Every theta sample arrived (no loss), equals the library run, and the monitor flagged the ninth orbit."""
    sim, res = library
    steps = res.theta.size - 1
    listener.wait(lambda: len(listener.theta) >= steps and len(listener.crossings) >= len(res.crossings), 120,
                  f"{steps} theta samples and {len(res.crossings)} crossings ({what})")
    listener.hold(0.2)  # nothing more may come
    assert len(listener.theta) == steps, "theta samples lost or duplicated"
    assert max_diff(listener.theta, res.theta[1:]) < 1e-9
    assert max_diff(listener.psi, res.psi[1:]) < 1e-9
    first, lib = listener.crossings[0], res.first_crossing
    assert math.floor(first.point.x) + 1 == 9, "the first crossing is in the ninth orbit"
    assert abs(first.point.x - lib.orbit) < 0.01
    assert first.point.y == lib.direction and first.point.z == pytest.approx(lib.theta_rad)
    stamp = first.header.stamp.sec + first.header.stamp.nanosec * 1e-9
    assert stamp == pytest.approx(lib.time_s, abs=0.01 * 2 * math.pi / sim.config.omega_rad_s)
    assert [round(c.point.x, 2) for c in listener.crossings] == [round(c.orbit, 2) for c in res.crossings]
    listener.wait(lambda: 2 in listener.levels, 10, "/diagnostics ERROR after the crossing")
    assert listener.scenario is not None and listener.scenario["steps"] == steps


def test_bringup_single_process(procs, listener, library):
    """All nodes in one process: no loss, equal to the library to 1e-9 rad, crossing in the ninth orbit."""
    proc = procs.module("tether_sim.nodes.bringup", *PARAMS, "-p", "autostart:=false")
    log = Tail(proc)
    listener.wait_connected()
    assert listener.call("/simulator/resume").success
    check_run(listener, library, "bringup")
    log.wait("run 0 complete: 2172 steps", 10)
    assert log.count("crossed the local horizontal") == len(library[1].crossings)

    # a subscriber that comes late still gets every past crossing (transient local)
    from geometry_msgs.msg import PointStamped

    from tether_sim.nodes import qos

    late: list[PointStamped] = []
    listener.node.create_subscription(PointStamped, qos.CROSSING, late.append, qos.EVENT_QOS)
    listener.wait(lambda: len(late) == len(library[1].crossings), 10, "past crossings for a late subscriber")
    assert [c.point.x for c in late] == [c.point.x for c in listener.crossings]


def test_multi_process(procs, listener):
    """Simulator, density model and monitor in three processes give the same result (6-degree steps over the
    nine orbits of the first crossing: a quarter of Fig. 4's steps, the same crossing)."""
    coarse = ["-p", "step_deg:=6.0", "-p", "orbits:=9.0"]
    sim_lib = Simulation(load_scenario(FIG4, {"step_deg": 6.0, "orbits": 9.0}))
    library = (sim_lib, sim_lib.run())
    sim = Tail(procs.module("tether_sim.nodes.simulator", *PARAMS, *coarse, "-p", "autostart:=false", "-p",
                            "altitude_kmm:=1.0"))  # a typo: ROS would ignore it silently, the simulator warns
    procs.module("tether_sim.nodes.density_model", *PARAMS, *coarse)
    procs.module("tether_sim.nodes.monitor", *PARAMS, *coarse)
    listener.wait_connected()
    listener.wait(lambda: listener.node.count_subscribers("/atmosphere/density_request") >= 1, 30,
                  "the density model")
    assert listener.call("/simulator/resume").success
    check_run(listener, library, "three processes")
    sim.wait("run 0 complete", 10)
    assert "ignoring parameter 'altitude_kmm'" in sim.text()


def test_scenario_steps_equal_the_library_run_of_an_extended_scenario(procs, listener):
    """retrieve_160km cuts its grid where the reel stops too: /tether/scenario announces the run's 363 steps."""
    retrieve = str(SCENARIOS / "retrieve_160km.yaml")
    res = Simulation(load_scenario(retrieve)).run()
    log = Tail(procs.module("tether_sim.nodes.simulator", "--ros-args", "--params-file", retrieve, "-p",
                            "autostart:=false"))
    listener.wait(lambda: listener.scenario is not None, 30, "/tether/scenario")
    assert listener.scenario is not None and listener.scenario["steps"] == res.psi.size - 1 == 363
    log.wait(f"({res.psi.size - 1} steps)", 10)


@pytest.mark.parametrize("override, field", [
    ("rho_day_kg_m3:=1.0e-5", "rho_day_kg_m3"),       # C_i >= 3: no steady state (cross-field, schema/physics)
    ("orbits:=-1.0", "orbits"),                        # outside the range
    ("step_deg:=2", "step_deg"),                       # an integer for a double
    ("density_model:=exponential", "density_model"),   # not one of the models
])
def test_invalid_parameter_at_start(procs, override, field):
    """One clear error line naming the parameter, exit status 2."""
    proc = procs.module("tether_sim.nodes.simulator", *PARAMS, "-p", override)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2, out
    errors = [line for line in out.splitlines() if "invalid parameter" in line]
    assert len(errors) == 1 and field in errors[0], out


def _set(listener: Listener, name: str, value):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    return listener.call("/simulator/set_parameters", SetParameters, req).results[0]


def test_runtime_parameters_pause_resume_reset(procs, listener, library):
    """Bad values at run time fail and change nothing; pause holds, resume goes on, reset starts over."""
    _, res = library
    steps = res.theta.size - 1
    log = Tail(procs.module("tether_sim.nodes.bringup", *PARAMS, "-p", "autostart:=false", "-p",
                            "realtime_factor:=4000.0", "--", "--no-monitor"))
    listener.wait_connected(monitor=False)
    assert listener.call("/simulator/resume").success
    listener.wait(lambda: len(listener.theta) >= 50, 30, "the run to start")

    bad = _set(listener, "rho_day_kg_m3", 1.0e-5)
    assert not bad.successful and "rho_day_kg_m3" in bad.reason and "C_i" in bad.reason
    bad = _set(listener, "step_deg", -1.0)
    assert not bad.successful
    bad = _set(listener, "density_model", "exponential")
    assert not bad.successful and "density_model" in bad.reason

    reply = listener.call("/simulator/pause")
    assert reply.success and "paused" in reply.message
    n_paused = len(listener.theta)
    listener.hold(0.5)  # at 4000x one step is 3 ms: a pause that did not hold would show ~150 samples
    assert len(listener.theta) <= n_paused + 1
    n_paused = len(listener.theta)
    assert listener.call("/simulator/resume").success
    listener.wait(lambda: len(listener.theta) >= n_paused + 20, 30, "samples after resume")

    assert listener.call("/simulator/reset").success
    listener.wait(lambda: any(b < a for a, b in zip(listener.psi[n_paused:], listener.psi[n_paused + 1:])), 30,
                  "Psi back at the start after reset")
    log.wait("reset: run 1", 10)
    assert _set(listener, "realtime_factor", 0.0).successful  # a valid change applies at once: finish fast
    i = next(k for k in range(n_paused, len(listener.psi) - 1) if listener.psi[k + 1] < listener.psi[k]) + 1
    listener.wait(lambda: min(len(listener.theta), len(listener.psi)) >= i + steps, 60, "the whole run after the reset")
    log.wait("run 1 complete", 10)
    # the rejected values changed nothing: the run after the reset is the library run
    assert max_diff(listener.theta[i:], res.theta[1:]) < 1e-9
    assert max_diff(listener.psi[i:], res.psi[1:]) < 1e-9


def test_density_source_loss(procs, listener):
    """Kill the density node mid-run: the simulator holds and warns, resumes with a new one, result unchanged."""
    res = Simulation(load_scenario(FIG4, {"orbits": 3.0})).run()  # 540 steps: the kill comes at step 300
    steps = res.theta.size - 1
    sim = Tail(procs.module("tether_sim.nodes.simulator", *PARAMS, "-p", "autostart:=false", "-p",
                            "density_timeout_s:=0.5", "-p", "realtime_factor:=8000.0", "-p",
                            "density_source:=external", "-p", "orbits:=3.0"))
    first = procs.module("tether_sim.nodes.density_model", *PARAMS)
    listener.wait_connected(monitor=False)
    listener.wait(lambda: listener.node.count_subscribers("/atmosphere/density_request") >= 1, 30,
                  "the density model")
    assert listener.call("/simulator/resume").success
    listener.wait(lambda: len(listener.theta) >= 300, 30, "300 steps")
    first.send_signal(signal.SIGKILL)
    first.wait(timeout=10)
    sim.wait("holding until a density source answers", 20)
    # the simulator names the step it waits for: every step before it is published (in flight, maybe)
    held = int(re.search(r"\(request (\d+)\)", sim.text()).group(1)) - 1
    assert held < steps
    listener.wait(lambda: len(listener.theta) >= held, 20, f"the {held} steps before the hold")
    listener.hold(0.5)
    assert len(listener.theta) == held, "stepped without a density source"
    procs.module("tether_sim.nodes.density_model", *PARAMS)
    sim.wait("density source is back", 30)
    listener.wait(lambda: len(listener.theta) >= steps, 60, "the rest of the run")
    sim.wait("run 0 complete", 10)
    listener.hold(0.1)
    assert len(listener.theta) == steps
    assert max_diff(listener.theta, res.theta[1:]) < 1e-9
    assert np.all(np.diff(listener.psi) > 0)


def test_realtime_factor_paces_wall_clock(procs, listener):
    """realtime_factor N: simulated time runs N times faster than the wall clock (here 1 orbit in ~4 s, a pace
    with headroom on a loaded 2-core machine, so the test measures the pacing, not the machine)."""
    import time

    sim = Simulation(load_scenario(FIG4, {"orbits": 1.0}))
    period = 2 * math.pi / sim.config.omega_rad_s
    rtf = period / 4.0
    arrivals: list[float] = []
    from std_msgs.msg import Float64

    from tether_sim.nodes import qos

    listener.node.create_subscription(Float64, qos.PSI, lambda m: arrivals.append(time.monotonic()), qos.STATE_QOS)
    procs.module("tether_sim.nodes.bringup", *PARAMS, "-p", "autostart:=false", "-p", "orbits:=1.0", "-p",
                 f"realtime_factor:={rtf!r}", "--", "--no-monitor")
    listener.wait_connected(monitor=False)
    assert listener.call("/simulator/resume").success
    steps = sim.run().theta.size - 1
    listener.wait(lambda: len(arrivals) >= steps, 30, "one paced orbit")
    wall = arrivals[-1] - arrivals[0]
    sim_span = (listener.psi[-1] - listener.psi[0]) / sim.config.omega_rad_s
    # never ahead of the asked pace (the pacing's promise); behind it by at most 40 % (a busy machine's lag:
    # an unpaced run is ~100x ahead, a pace off by a factor of two fails either way)
    assert 0.6 * rtf <= sim_span / wall <= 1.1 * rtf, (sim_span / wall, rtf)


def test_bringup_record_hook(procs, tmp_path):
    """``bringup --record DIR`` adds the MCAP recorder (another module, imported only then)."""
    pytest.importorskip("tether_sim.nodes.recorder")
    out = tmp_path / "bag"
    proc = procs.module("tether_sim.nodes.bringup", "--record", str(out), "--exit-when-done", *PARAMS, "-p",
                        "orbits:=1.0")
    text, _ = proc.communicate(timeout=120)
    assert proc.returncode == 0, text
    assert list(out.glob("*.mcap")), text


def test_replacement_density_source(procs, listener):
    """A plain rclpy node that follows the contract replaces density_model (here: one constant density)."""
    from geometry_msgs.msg import PointStamped

    from tether_sim.nodes import qos

    rho = 1.0e-9
    stepper = Simulation(load_scenario(FIG4, {"orbits": 2.0})).stepper()  # same schedule, the source's rho
    expected = []
    while not stepper.done:
        stepper.advance(rho)
        expected.append(stepper.theta)
    pub = listener.node.create_publisher(PointStamped, qos.DENSITY_STAMPED, qos.DENSITY_QOS)

    def answer(req: PointStamped) -> None:  # every request, re-sends included (the contract)
        out = PointStamped(header=req.header)  # the request's identity: stamp, requester id, number
        out.point.x, out.point.y, out.point.z = rho, 0.5 * (req.point.x + req.point.y), req.point.z
        pub.publish(out)

    listener.node.create_subscription(PointStamped, qos.DENSITY_REQUEST, answer, qos.REQUEST_QOS)
    procs.module("tether_sim.nodes.simulator", *PARAMS, "-p", "autostart:=false", "-p", "orbits:=2.0", "-p",
                 "density_source:=external")
    listener.wait_connected(monitor=False)
    assert listener.call("/simulator/resume").success
    steps = len(expected)
    listener.wait(lambda: len(listener.theta) >= steps, 60, "the replaced run")
    assert max_diff(listener.theta, expected) < 1e-9


def test_density_model_answers_a_resend(procs, listener):
    """An answer written before the reply writer matched the requester's reader is lost (volatile): the
    density model answers the re-send again, while its display topic keeps one sample per request."""
    from geometry_msgs.msg import PointStamped
    from std_msgs.msg import Float64

    from tether_sim.nodes import qos

    node = listener.node
    shown: list[float] = []
    display = node.create_subscription(Float64, qos.DENSITY, lambda m: shown.append(m.data), qos.DENSITY_QOS)
    req_pub = node.create_publisher(PointStamped, qos.DENSITY_REQUEST, qos.REQUEST_QOS)
    procs.module("tether_sim.nodes.density_model", *PARAMS)
    listener.wait(lambda: req_pub.get_subscription_count() >= 1 and display.get_publisher_count() >= 1, 30,
                  "the density model")
    req = PointStamped()
    req.header.frame_id = "probe-run"
    req.point.x, req.point.y, req.point.z = 0.0, 0.01, 0.0
    req_pub.publish(req)
    listener.wait(lambda: len(shown) == 1, 20, "the first answer (on the display topic)")
    replies: list[PointStamped] = []
    reply_sub = node.create_subscription(PointStamped, qos.DENSITY_STAMPED, replies.append, qos.DENSITY_QOS)
    listener.wait(lambda: reply_sub.get_publisher_count() >= 1, 30, "the reply writer")
    req_pub.publish(req)  # the requester's re-send of the request it never saw answered
    listener.wait(lambda: len(replies) >= 1, 20, "the answer to the re-send")
    assert (replies[0].header.frame_id, replies[0].point.z, replies[0].point.x) == ("probe-run", 0.0, shown[0])
    listener.hold(0.3)
    assert len(shown) == 1, "the display topic repeated a request's density"


@pytest.mark.parametrize("model", ["smooth", "nrlmsis"])
def test_other_density_models(procs, listener, model):
    """The smooth and NRLMSIS models through the density node also reproduce the library run."""
    lib = Simulation(load_scenario(FIG4, {"orbits": 2.0, "density_model": model})).run()
    procs.module("tether_sim.nodes.bringup", *PARAMS, "-p", "autostart:=false", "-p", "orbits:=2.0", "-p",
                 f"density_model:={model}", "--", "--no-monitor")
    listener.wait_connected(monitor=False)
    assert listener.call("/simulator/resume").success
    steps = lib.theta.size - 1
    listener.wait(lambda: len(listener.theta) >= steps, 60, f"the {model} run")
    assert max_diff(listener.theta, lib.theta[1:]) < 1e-9
