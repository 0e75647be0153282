"""The slack tether is the event on every integration path: the paper's Taylor kernel (both step rules), the
extended model (reel law, tether mass), the Stepper and Simulation.run with a controller.

References, sharing no code with tether_sim's integrators: Eq. (1) by solve_ivp(DOP853, rtol 1e-13,
max_step 5e-4 so a dip between its steps is not stepped over) with the event g = T / (m omega^2 l) =
(1 + theta')^2 + 3 cos^2 theta - 1 + C sin theta written out here, and the Cartesian reference of
test/scipy_reference.py for a reel law.  Tolerances: the event's Psi within 1e-10 rad of scipy's (paper model),
within 1e-7 rad of the Cartesian reference's zero of T (reel law); the tension at the event below 1e-12 of
m omega^2 l.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy_reference import cartesian_reference, rhs

from tether_sim.core.results import Crossing, IntegrationError, SlackEvent
from tether_sim.core.simulation import Simulation
from tether_sim.errors import ParameterError

OMEGA = Simulation.from_scenario("paper_fig4").config.omega_rad_s
# theta = 0 with theta' = -2 omega: taut at the start (T = 2.6 m omega^2 l), slack at orbit 0.057
SWING = dict(orbits=0.2, initial_theta_deg=0.0, initial_theta_rate_rad_s=-2.0 * OMEGA)


def _g(theta: float, w: float, c: float) -> float:
    return (1.0 + w) ** 2 + 3.0 * math.cos(theta) ** 2 - 1.0 + c * math.sin(theta)


def _scipy_paper(sim: Simulation, until: float = -math.inf, max_step: float = 5e-4) -> tuple[float, list]:
    """(Psi of the first zero of g, the per-step solutions): Eq. (1) step by step with each step's C, up to
    the first zero (or on through the step holding ``until``)."""
    pa, pb = sim.schedule.intervals()
    y = np.array([sim.theta_start, sim.theta_prime_start])
    sols = []
    first = math.nan

    def slack(_p: float, yy: np.ndarray, c: float) -> float:
        return _g(yy[0], yy[1], c)

    slack.direction = -1  # type: ignore[attr-defined]
    for a, b in zip(pa, pb):
        c = sim.drag_parameter_at(0.5 * (a + b))
        sol = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=1e-13, atol=1e-15, args=(c,), events=slack,
                        dense_output=True, max_step=max_step)
        sols.append((a, b, c, sol))
        if math.isnan(first) and sol.t_events[0].size:
            first = float(sol.t_events[0][0])
        if not math.isnan(first) and b >= until:
            break
        y = sol.y[:, -1]
    return first, sols


def _stepper_events(sim: Simulation) -> list:
    st = sim.stepper()
    events: list = []
    while not st.done:
        a, b = st.peek()
        events += st.advance(sim.model.step_density(a, b))
    return events


def _check_ends_at_slack(sim: Simulation, r) -> SlackEvent:
    assert len(r.slack_events) == 1
    ev = r.slack_events[0]
    assert r.psi[-1] == ev.psi_rad < sim.psi_end and r.theta[-1] == ev.theta_rad
    scale = sim.config.tension_scale_n_per_m * sim.length_start_m
    assert -1e-12 * scale < r.tension_n[-1] <= 0.0 and np.all(r.tension_n[:-1] > 0)  # a slack sample reads slack
    assert all(c.psi_rad <= ev.psi_rad for c in r.crossings)
    return ev


@pytest.mark.parametrize("density_model", ["two_level", "smooth"])
def test_the_paper_path_stops_at_the_slack_event(density_model):
    sim = Simulation.from_scenario("paper_fig4", density_model=density_model, **SWING)
    assert not sim.extended
    r = sim.run()
    ev = _check_ends_at_slack(sim, r)
    want, _ = _scipy_paper(sim)
    assert ev.psi_rad == pytest.approx(want, abs=1e-10)
    assert ev.orbit == pytest.approx(0.057, abs=0.001)
    # the stepper (the ROS simulator's path) and a controller run holding the length: the same event
    slack = [e for e in _stepper_events(sim) if isinstance(e, SlackEvent)]
    assert len(slack) == 1 and slack[0].psi_rad == pytest.approx(ev.psi_rad, abs=1e-12)
    held = sim.run(controller=lambda _state: 0.0)
    assert [e.psi_rad for e in held.slack_events] == pytest.approx([ev.psi_rad], abs=1e-12)
    # the extended model from the same state (phi = 1e-12 rad takes it): the same physics, the same point
    ext = Simulation.from_scenario("paper_fig4", density_model=density_model, initial_phi_deg=1e-12, **SWING)
    assert ext.extended
    assert ext.run().slack_events[0].psi_rad == pytest.approx(ev.psi_rad, abs=1e-10)


def test_a_dip_between_two_samples_is_the_event():
    """g dips to -1e-5 and recovers between two 10-degree samples: both samples are taut, the dip is the event."""
    w0 = -1.9693268946108544  # found with the reference: min g = -1e-5 on the first swing
    sim = Simulation.from_scenario("paper_fig4", orbits=0.2, step_deg=10.0, initial_theta_deg=0.0,
                                   initial_theta_rate_rad_s=w0 * OMEGA)
    r = sim.run()
    ev = _check_ends_at_slack(sim, r)
    want, sols = _scipy_paper(sim, until=ev.psi_rad)
    assert ev.psi_rad == pytest.approx(want, abs=1e-10)
    # the tether is taut again at the end of the step that holds the dip: the samples alone never show it
    a, b, c, sol = next(s for s in sols if s[0] <= ev.psi_rad <= s[1])
    assert _g(*sol.y[:, -1], c) > 0.0 and b > ev.psi_rad
    g_dip = [_g(*sol.sol(p), c) for p in np.linspace(a, b, 2001)]
    assert -2e-5 < min(g_dip) < 0.0


def test_a_reel_law_that_makes_the_tether_slack_stops_there():
    """An exponential deployment at 1.5 m/s starts taut (0.04 N) and slackens at orbit 0.051 (extended model):
    the event is the Cartesian reference's zero of T."""
    sim = Simulation.from_scenario("paper_fig4", orbits=0.5, length_law="exponential", length_rate_m_s=1.5,
                                   length_max_m=20_000.0)
    r = sim.run()
    ev = _check_ends_at_slack(sim, r)
    assert r.tension_n[0] > 0.03 and ev.orbit == pytest.approx(0.0512, abs=1e-3)
    edges = [sim.psi_start, ev.psi_rad + 0.01]
    fine = np.linspace(r.psi[-2], r.psi[-1] + 0.005, 4001)
    ref = cartesian_reference(edges, (sim.theta_start, sim.theta_prime_start, sim.phi_start, sim.phi_prime_start,
                                      sim.length_start_m), [sim.law_coefficients(sim.psi_start)],
                              [(sim.config.drag_scale_m(sim.model.density(sim.psi_start)), 1.0, 0.0)], fine)
    t = ref["tension_scaled"]
    k = int(np.argmax(t <= 0.0))
    assert k > 0
    zero = fine[k - 1] + (fine[k] - fine[k - 1]) * t[k - 1] / (t[k - 1] - t[k])
    assert ev.psi_rad == pytest.approx(zero, abs=1e-7)
    slack = [e for e in _stepper_events(sim) if isinstance(e, SlackEvent)]
    assert [e.psi_rad for e in slack] == pytest.approx([ev.psi_rad], abs=1e-12)


def test_a_tether_with_mass_goes_slack_as_an_event_on_every_path():
    sim = Simulation.from_scenario("paper_fig4", tether_linear_density_kg_m=0.005, **SWING)
    assert sim.extended
    r = sim.run()
    ev = _check_ends_at_slack(sim, r)
    events = _stepper_events(sim)
    assert [e.psi_rad for e in events if isinstance(e, SlackEvent)] == pytest.approx([ev.psi_rad], abs=1e-12)
    assert all(isinstance(e, Crossing) for e in events[:-1])


def test_a_taut_paper_run_is_untouched_by_the_search():
    """The paper's run (libration bounded away from slack, min T = 0.054 N) has no event and all its samples."""
    sim = Simulation.from_scenario("paper_fig4", orbits=12)
    r = sim.run()
    assert r.slack_events == [] and r.psi[-1] == pytest.approx(sim.psi_end, abs=1e-12)
    assert r.tension_n.min() > 0.05


@pytest.mark.fuzz
@settings(max_examples=min(300, max(10, settings.default.max_examples // 4)))  # release: within the timeout
@given(theta0_deg=st.floats(-80.0, 80.0), w0=st.floats(-2.6, 1.5),
       density_model=st.sampled_from(["two_level", "smooth"]), step_deg=st.sampled_from([1.0, 2.0, 10.0]))
def test_any_paper_swing_is_taut_up_to_its_slack_event(theta0_deg, w0, density_model, step_deg):
    """Drawn starts on the paper path: every sample before the end is taut; a slack event is a zero of the
    reference's T (1e-8 of m omega^2 l) with no slack before it, no event means no dip below -1e-6 in the
    reference; the stepper reports the same event."""
    try:
        sim = Simulation.from_scenario("paper_fig4", orbits=0.15, initial_theta_deg=theta0_deg,
                                       initial_theta_rate_rad_s=w0 * OMEGA, density_model=density_model,
                                       step_deg=step_deg)
    except ParameterError as exc:
        assert exc.field == "initial_theta_rate_rad_s"  # slack at t = 0: refused
        return
    r = sim.run()
    assert np.all(r.tension_n[:-1] > 0.0)
    ev = r.slack_events[0].psi_rad if r.slack_events else None
    _, sols = _scipy_paper(sim, until=math.inf if ev is None else ev, max_step=2e-3)
    g_min = math.inf
    for a, b, c, sol in sols:
        hi = b if ev is None else min(b, ev - 1e-6)
        if hi > a:
            y = sol.sol(np.linspace(a, hi, 64))
            g_min = min(g_min, float(np.min((1 + y[1]) ** 2 + 3 * np.cos(y[0]) ** 2 - 1 + c * np.sin(y[0]))))
    assert g_min > -1e-6
    if ev is not None:
        a, b, c, sol = next(x for x in sols if x[0] <= ev <= x[1])
        assert abs(_g(*sol.sol(ev), c)) < 1e-8
        slack = [e for e in _stepper_events(sim) if isinstance(e, SlackEvent)]
        assert [e.psi_rad for e in slack] == pytest.approx([ev], abs=1e-12)


# --- over DDS: the ROS simulator in lockstep ------------------------------------------------------------------


@pytest.mark.ros
def test_bringup_ends_the_run_at_the_slack_event_and_the_monitor_flags_it(procs, tmp_path):
    """bringup --record on the paper path: the last JointState is the library's slack point (its stamp, theta,
    tension <= 0), /tether/slack carries one event, and nothing is published past it."""
    from conftest import SCENARIOS

    from tether_sim.bag import BagReader
    from tether_sim.nodes import qos

    sim = Simulation.from_scenario("paper_fig4", **SWING)
    ev = sim.run().slack_events[0]
    out = tmp_path / "bag"
    proc = procs.module("tether_sim.nodes.bringup", "--record", str(out), "--exit-when-done", "--no-scene",
                        "--ros-args", "--params-file", str(SCENARIOS / "paper_fig4.yaml"), "-p",
                        "realtime_factor:=0.0", "-p", "orbits:=0.2", "-p", "initial_theta_deg:=0.0", "-p",
                        f"initial_theta_rate_rad_s:={SWING['initial_theta_rate_rad_s']!r}")
    text, _ = proc.communicate(timeout=120)
    assert proc.returncode == 0, text
    assert "tether slack at t = 301.8 s" in text
    with BagReader(out) as bag:
        states = [m for _, m in bag.decoded([qos.JOINT_STATES])]
        slack = [m for _, m in bag.decoded([qos.SLACK])]
    last = states[-1]
    stamp_s = last.header.stamp.sec + 1e-9 * last.header.stamp.nanosec
    assert stamp_s == pytest.approx(ev.time_s, abs=1e-9)
    assert last.position[0] == pytest.approx(ev.theta_rad, abs=1e-12)
    assert last.effort[2] <= 0.0 and all(m.effort[2] > 0.0 for m in states[:-1])  # effort 2: the tension
    assert len(slack) == 1


# --- the floor of the model (80 km) for a controller-commanded length -------------------------------------------

NEAR_FLOOR = dict(orbits=0.2, tether_length_m=79_990.0)  # 160 km: room for l <= 80,000 m; length_max_m 100 km


def test_a_commanded_length_stops_at_the_floor_of_the_model():
    """The reel stops where the subsatellite would go below 80 km, as at length_max_m (100 km here)."""
    sim = Simulation.from_scenario("paper_fig4", **NEAR_FLOOR)
    assert sim.length_room_m == 80_000.0 < sim.length_max_m
    r = sim.run(controller=lambda _state: 0.2)
    assert r.length_m.max() == 80_000.0 and r.length_m[1] > r.length_m[0]
    step_s = (sim.schedule.interval(0)[1] - sim.schedule.interval(0)[0]) / sim.config.omega_rad_s
    reason = sim.command_floor_reason(79_999.0, 0.2, step_s)
    assert reason is not None and "below 80 km" in reason and "l <= 80000" in reason and "\n" not in reason
    assert sim.command_floor_reason(79_990.0, 0.2, 10.0) is None  # 79,992 m: within
    assert sim.command_floor_reason(80_000.0, -0.2, step_s) is None  # retrieval is never refused


@pytest.mark.ros
def test_the_simulator_refuses_a_command_beyond_the_floor_with_a_warning(procs, domain_id):
    """reel_rate_source command, 3 m below the floor: +0.2 m/s over a 28 s step (5.6 m) is refused with the reason; the
    next command for the same sample (-0.1 m/s) is taken."""
    from builtin_interfaces.msg import Time
    from conftest import SCENARIOS
    from rosutil import PlainNode, Tail
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    from tether_sim.nodes import qos

    node = PlainNode(domain_id, "floor_test")
    try:
        samples: list[tuple[int, float]] = []
        node.node.create_subscription(JointState, qos.JOINT_STATES, lambda m: samples.append(
            (m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec, m.position[2])), qos.STATE_QOS)
        pub = node.node.create_publisher(JointState, qos.REEL_RATE_CMD, qos.STATE_QOS)
        sim = Tail(procs.module("tether_sim.nodes.simulator", "--ros-args", "--params-file",
                                str(SCENARIOS / "paper_fig4.yaml"), "-p", "realtime_factor:=0.0", "-p",
                                "autostart:=false", "-p", "orbits:=0.2", "-p", "tether_length_m:=79997.0", "-p",
                                "reel_rate_source:=command", "-p", "command_timeout_s:=30.0", "-p",
                                "density_source:=internal"))
        node.wait(lambda: pub.get_subscription_count() > 0, 30, "the simulator's command subscription")
        client = node.node.create_client(Trigger, "/simulator/resume")
        node.wait(client.service_is_ready, 30, "the resume service")
        future = client.call_async(Trigger.Request())
        node.wait(lambda: future.done() and len(samples) >= 1, 30, "the initial sample")
        stamp = samples[0][0]
        for rate in (0.2, -0.1):
            msg = JointState(name=["tether_length"], velocity=[rate])
            msg.header.stamp = Time(sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000)
            pub.publish(msg)
            if rate > 0:
                node.wait(lambda: sim.count("below 80 km") >= 1, 30, "the refusal")
        node.wait(lambda: len(samples) >= 2, 30, "the step with the accepted command")
        assert samples[1][1] < samples[0][1] == 79_997.0  # -0.1 m/s took, +0.2 m/s did not
        assert "ignoring /tether/reel_rate_cmd: reel rate 0.2 m/s would reach" in sim.text()
        assert "Traceback" not in sim.text()
    finally:
        node.close()


def test_a_diverged_extended_run_is_one_error_not_a_slack_event() -> None:
    """A retrieval that spins the tether up until the RK8 state is NaN (T is then not > 0 either) ends in one
    IntegrationError naming the divergence, never in a lookup of a slack event that was not found."""
    sim = Simulation({"altitude_km": 140.0, "orbits": 1.0, "step_deg": 1.0, "length_rate_m_s": -1.0,
                      "corotating_atmosphere": True})
    with pytest.raises(IntegrationError, match="diverged"):
        sim.run()
