"""The extended model (variable length, out-of-plane, tension) against an independent Cartesian reference.

The reference (test/scipy_reference.cartesian_reference) integrates the subsatellite's position in the
rotating orbital frame (Clohessy-Wiltshire gravity, the tether as a rigid constraint of prescribed length)
with solve_ivp(DOP853, rtol=1e-12); it shares no code with tether_sim.dynamics.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy_reference import cartesian_reference

from tether_sim.errors import ParameterError
from tether_sim.simulation import Crossing, SlackEvent, Simulation, State


def _reference_for(sim: Simulation, r) -> dict[str, np.ndarray]:
    """The Cartesian reference on the library's own arcs (same switches, same per-arc density and law)."""
    edges = [sim.psi_start, *sim.switches().tolist(), sim.psi_end]
    rates, drags = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        rates.append(sim.law_coefficients(a))
        drags.append((sim.config.drag_scale_m(sim.model.density(0.5 * (a + b))), 1.0, 0.0))
    y0 = (sim.theta_start, sim.theta_prime_start, sim.phi_start, sim.phi_prime_start, sim.length_start_m)
    return cartesian_reference(edges, y0, rates, drags, r.psi)


CASES = {
    "retrieval": {"length_rate_m_s": -0.05, "length_min_m": 300.0},
    "deployment": {"tether_length_m": 900.0, "length_rate_m_s": 0.05, "length_max_m": 1200.0},
    "deployment_from_short": {"tether_length_m": 300.0, "length_rate_m_s": 0.1, "length_max_m": 1000.0,
                              "initial_theta_deg": 10.0},
    "exponential_retrieval": {"length_law": "exponential", "length_rate_m_s": -0.1, "length_min_m": 400.0},
    "out_of_plane": {"initial_phi_deg": 10.0, "initial_phi_rate_rad_s": 2e-4, "length_rate_m_s": -0.02},
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_reduced_equations_match_cartesian_reference(case):
    """theta and phi within 1e-8 rad, l within 1e-6 m, tension within 1e-7 relative over 3 orbits."""
    sim = Simulation.from_scenario("paper_fig4", orbits=3, **CASES[case])
    assert sim.extended
    r = sim.run()
    ref = _reference_for(sim, r)
    assert np.max(np.abs(r.theta - ref["theta"])) < 1e-8
    assert np.max(np.abs(r.phi - ref["phi"])) < 1e-8
    assert np.max(np.abs(r.length_m - ref["length"])) < 1e-6
    t_ref = ref["tension_scaled"] * sim.config.tension_scale_n_per_m
    assert np.max(np.abs(r.tension_n - t_ref) / np.abs(t_ref)) < 1e-7
    # the case exercises what it names
    assert np.ptp(r.length_m) > 100.0 or case == "out_of_plane"
    if case == "out_of_plane":
        assert np.max(np.abs(r.phi)) > math.radians(5.0)


def test_length_law_stops_at_the_limit():
    """A constant reel rate runs to length_min_m, then holds (a switch of the schedule)."""
    sim = Simulation.from_scenario("paper_fig4", orbits=2, length_rate_m_s=-0.1, length_min_m=500.0)
    r = sim.run()
    assert r.length_m[-1] == pytest.approx(500.0, abs=1e-9)
    assert np.any(np.isclose(r.psi, sim.psi_length_limit, atol=1e-12, rtol=0))
    assert r.length_rate_m_s[1] == pytest.approx(-0.1) and r.length_rate_m_s[-1] == 0.0


def test_paper_setting_is_the_taylor_path_bit_for_bit():
    """With every switch at the paper's setting, a controller commanding 0 gives the paper run exactly."""
    sim = Simulation.from_scenario("paper_fig4")
    assert not sim.extended
    a = sim.run()
    b = sim.run(controller=lambda s: 0.0)
    assert np.array_equal(a.theta, b.theta) and np.array_equal(a.psi, b.psi)
    assert a.first_crossing.orbit == pytest.approx(8.5806, abs=5e-5)
    assert [c.psi_rad for c in a.crossings] == [c.psi_rad for c in b.crossings]
    assert np.allclose(a.tension_n, b.tension_n, rtol=1e-12, atol=0)


def test_controller_run_equals_stepper_loop_and_commands_are_clipped():
    """run(controller) is Stepper.advance(rho, cmd) step by step; the command stops at length_min_m."""
    sim = Simulation.from_scenario("paper_fig4", orbits=1.5, length_min_m=700.0)
    seen: list[State] = []

    def ctrl(state: State) -> float:
        seen.append(state)
        return -0.2 if state.time_s < 3000 else 0.0

    r = sim.run(controller=ctrl)
    st = sim.stepper()
    thetas = [st.theta]
    while not st.done:
        cmd = ctrl(st.state)
        a, b = st.peek()
        st.advance(sim.model.step_density(a, b), cmd)
        thetas.append(st.theta)
    assert np.array_equal(np.array(thetas), r.theta)
    assert r.length_m.min() == pytest.approx(700.0, abs=1e-9)
    assert seen[0].length_m == 1000.0 and seen[0].tension_n > 0
    assert min(s.length_rate_m_s for s in seen) == pytest.approx(-0.2)
    with pytest.raises(RuntimeError):
        st.advance(1e-9)
    with pytest.raises(ParameterError, match="length_rate_cmd_m_s"):
        sim.stepper().advance(1e-9, math.nan)


def test_commanded_rate_matches_the_scenario_law():
    """A controller commanding the scenario's constant rate reproduces the scenario run to 1e-12 rad."""
    law = Simulation.from_scenario("paper_fig4", orbits=1, length_rate_m_s=-0.05).run()
    cmd = Simulation.from_scenario("paper_fig4", orbits=1).run(controller=lambda s: -0.05)
    assert np.max(np.abs(law.theta - cmd.theta)) < 1e-12
    assert np.max(np.abs(law.length_m - cmd.length_m)) < 1e-9


def test_equilibrium_tension_is_three_m_omega2_l():
    """At the steady angle with constant length, T = 3 m omega^2 l (Eq. E3 with sin theta_0 = C/3)."""
    sim = Simulation.from_scenario("paper_fig4", orbits=0.1)
    st = sim.stepper()
    cfg = sim.config
    assert st.tension_n == pytest.approx(3.0 * cfg.mass_kg * cfg.omega_rad_s**2 * cfg.tether_length_m, rel=1e-12)


def test_slack_tether_is_an_event_that_ends_the_run():
    """A fast swing through the horizontal slackens the tether: located to 1e-9 and the run stops there."""
    om = Simulation.from_scenario("paper_fig4").config.omega_rad_s
    sim = Simulation.from_scenario("paper_fig4", orbits=1, initial_theta_deg=0.0, initial_theta_rate_rad_s=-2.2 * om,
                                   initial_phi_deg=1e-6)
    r = sim.run()
    assert len(r.slack_events) == 1
    ev = r.slack_events[0]
    assert isinstance(ev, SlackEvent) and r.psi[-1] == ev.psi_rad < sim.psi_end
    assert abs(r.tension_n[-1]) < 1e-9 * sim.config.tension_scale_n_per_m * sim.length_start_m
    assert np.all(r.tension_n[:-1] > 0)
    # the stepper reports the same event, then refuses to go on
    st = sim.stepper()
    events = []
    while not st.done:
        a, b = st.peek()
        events += st.advance(sim.model.step_density(a, b))
    slack = [e for e in events if isinstance(e, SlackEvent)]
    assert len(slack) == 1 and slack[0].psi_rad == pytest.approx(ev.psi_rad, abs=1e-12)
    assert all(isinstance(e, Crossing) for e in events if e is not slack[0])
    with pytest.raises(RuntimeError):
        st.advance(1e-9)


def test_length_outside_limits_is_refused():
    with pytest.raises(ParameterError, match="tether_length_m"):
        Simulation.from_scenario("paper_fig4", length_max_m=500.0)
