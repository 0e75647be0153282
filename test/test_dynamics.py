"""The extended model (variable length, out-of-plane, tension) against an independent Cartesian reference.

The reference (test/scipy_reference.cartesian_reference) integrates the subsatellite's position in the
rotating orbital frame (Clohessy-Wiltshire gravity, the tether as a rigid constraint of prescribed length)
with solve_ivp(DOP853, rtol=1e-12); it shares no code with tether_sim.core.integrators.extended.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy_reference import cartesian_reference

from tether_sim.core.results import Crossing, SlackEvent, State, jacobi_integral
from tether_sim.core.simulation import Simulation
from tether_sim.errors import ParameterError


def _reference_for(sim: Simulation, r, per_step: bool = False) -> dict[str, np.ndarray]:
    """The Cartesian reference on the library's own arcs (same switches, same per-arc density and law).

    ``per_step``: one arc per library step (a density that varies along the track, held per step).
    """
    if per_step:
        pa, pb = sim.schedule.intervals()
        edges = [*pa.tolist(), float(pb[-1])]
    else:
        edges = [sim.psi_start, *sim.switches().tolist(), sim.psi_end]
    rates, drags = [], []
    wy, wz, u_off = sim.wind
    for a, b in zip(edges[:-1], edges[1:]):
        rates.append(sim.law_coefficients(a))
        drags.append((sim.config.drag_scale_m(sim.model.density(0.5 * (a + b))), wy, wz))
    y0 = (sim.theta_start, sim.theta_prime_start, sim.phi_start, sim.phi_prime_start, sim.length_start_m)
    return cartesian_reference(edges, y0, rates, drags, r.psi, wind_u_offset=u_off)


CASES = {
    "retrieval": {"length_rate_m_s": -0.05, "length_min_m": 300.0},
    "deployment": {"tether_length_m": 900.0, "length_rate_m_s": 0.05, "length_max_m": 1200.0},
    "deployment_from_short": {"tether_length_m": 300.0, "length_rate_m_s": 0.1, "length_max_m": 1000.0,
                              "initial_theta_deg": 10.0},
    "exponential_retrieval": {"length_law": "exponential", "length_rate_m_s": -0.1, "length_min_m": 400.0},
    "out_of_plane": {"initial_phi_deg": 10.0, "initial_phi_rate_rad_s": 2e-4, "length_rate_m_s": -0.02},
    "rotating_atmosphere_inclined": {"orbit_model": "inclined", "inclination_deg": 97.0, "raan_deg": 40.0,
                                     "corotating_atmosphere": True, "msis_epoch": "2024-06-21T06:00:00"},
    "rotating_atmosphere_retrieval": {"corotating_atmosphere": True, "length_rate_m_s": -0.03,
                                      "shadow_model": "conical"},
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
    assert np.ptp(r.length_m) > 100.0 or case in ("out_of_plane", "rotating_atmosphere_inclined")
    if case == "out_of_plane":
        assert np.max(np.abs(r.phi)) > math.radians(5.0)
    if case.startswith("rotating"):  # the cross wind drives phi from 0
        assert sim.phi_start == 0.0 and np.max(np.abs(r.phi)) > math.radians(0.5)


def test_nrlmsis_track_run_matches_cartesian_reference():
    """NRLMSIS along an inclined track (density held per step at its midpoint): within 1e-8 rad over 1 orbit."""
    sim = Simulation.from_scenario("paper_fig4", orbits=1, orbit_model="inclined", inclination_deg=51.6,
                                   altitude_km=180, density_model="nrlmsis_track", corotating_atmosphere=True,
                                   msis_epoch="2003-10-29T00:00:00", f107_sfu=250.0, f107a_sfu=180.0, ap=40.0)
    r = sim.run()
    pa, pb = sim.schedule.intervals()
    rho = sim.model.step_density_array(0.5 * (pa + pb))
    assert rho.max() / rho.min() > 1.2  # the track density really varies along the orbit
    ref = _reference_for(sim, r, per_step=True)
    assert np.max(np.abs(r.theta - ref["theta"])) < 1e-8
    assert np.max(np.abs(r.phi - ref["phi"])) < 1e-8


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


# --- invariants --------------------------------------------------------------------------------------------
def test_jacobi_integral_conserved_over_100_orbits():
    """Constant length, no drag, 3-D libration: the Jacobi integral holds to 1e-10 relative over 100 orbits."""
    sim = Simulation.from_scenario("paper_fig4", orbits=100, rho_day_kg_m3=0.0, rho_night_kg_m3=0.0,
                                   initial_theta_deg=30.0, initial_phi_deg=20.0, initial_phi_rate_rad_s=3e-4)
    r = sim.run()
    j = jacobi_integral(r.theta, r.theta_prime, r.phi, r.phi_prime)
    assert r.orbit[-1] == pytest.approx(100.0)
    assert np.max(np.abs(j - j[0])) / abs(j[0]) < 1e-10
    assert np.ptp(r.phi) > 0.5 and np.ptp(r.theta) > 0.5  # a real, coupled 3-D motion


def _zero_crossings(psi: np.ndarray, x: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """Psi of every sign change of x, from the cubic Hermite interpolant of (x, x') between samples (Newton)."""
    idx = np.flatnonzero(np.sign(x[:-1]) * np.sign(x[1:]) < 0)
    out = []
    for i in idx:
        a, b = psi[i], psi[i + 1]
        h = b - a
        t = -x[i] / (x[i + 1] - x[i])
        for _ in range(30):
            h00, h10, h01, h11 = 2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t, -2 * t**3 + 3 * t**2, t**3 - t**2
            f = h00 * x[i] + h10 * h * dx[i] + h01 * x[i + 1] + h11 * h * dx[i + 1]
            d = ((6 * t**2 - 6 * t) * x[i] + (3 * t**2 - 4 * t + 1) * h * dx[i] + (-6 * t**2 + 6 * t) * x[i + 1]
                 + (3 * t**2 - 2 * t) * h * dx[i + 1])
            t -= f / d
        out.append(a + t * h)
    return np.array(out)


@pytest.mark.parametrize("path", ["taylor", "rk8"])
def test_small_in_plane_libration_frequency_is_sqrt3(path):
    """No drag, theta_0 = 1e-4 rad: theta crosses zero every pi / sqrt(3) (frequency to 1e-6 relative)."""
    force = {"corotating_atmosphere": True, "earth_rotation_rad_s": 0.0} if path == "rk8" else {}
    sim = Simulation.from_scenario("paper_fig4", orbits=10, step_deg=1.0, rho_day_kg_m3=0.0, rho_night_kg_m3=0.0,
                                   initial_theta_deg=math.degrees(1e-4), **force)
    assert sim.extended == (path == "rk8")
    r = sim.run()
    z = _zero_crossings(r.psi, r.theta, r.theta_prime)
    freq = math.pi / np.polyfit(np.arange(z.size), z, 1)[0]
    assert freq == pytest.approx(math.sqrt(3.0), rel=1e-6)


def test_small_out_of_plane_libration_frequency_is_2():
    """No drag, phi_0 = 1e-4 rad, theta = 0: phi crosses zero every pi / 2 (frequency to 1e-6 relative)."""
    sim = Simulation.from_scenario("paper_fig4", orbits=10, step_deg=1.0, rho_day_kg_m3=0.0, rho_night_kg_m3=0.0,
                                   initial_theta_deg=0.0, initial_phi_deg=math.degrees(1e-4))
    r = sim.run()
    z = _zero_crossings(r.psi, r.phi, r.phi_prime)
    freq = math.pi / np.polyfit(np.arange(z.size), z, 1)[0]
    assert freq == pytest.approx(2.0, rel=1e-6)


def test_cylindrical_eclipse_fraction_with_the_sun_in_the_orbit_plane():
    """Sun in the orbit plane: the shadow covers asin(R_E / R) / pi of the orbit.

    Exactly (1e-12) for the paper's fixed Sun, root-found by the general shadow code; to 2e-3 relative on an
    inclined orbit that is the ecliptic (the Sun then moves 1 deg/day inside the plane).
    """
    sim = Simulation.from_scenario("paper_fig4", corotating_atmosphere=True)
    geo = sim.geometry
    expected = math.asin(geo.earth_radius_m / geo.radius_m) / math.pi
    geo.paper = False  # use the root finder on the cylinder function, not the paper's closed form
    sw = geo.switches(sim.psi_start + 0.1, sim.psi_start + 0.1 + 2 * math.pi)
    assert sw.size == 2
    assert (sw[1] - sw[0]) / (2 * math.pi) == pytest.approx(expected, abs=1e-12)
    eps_deg = math.degrees(geo.inclination)
    inc = Simulation.from_scenario("paper_fig4", orbit_model="inclined", inclination_deg=eps_deg, raan_deg=0.0)
    assert abs(math.degrees(inc.geometry.beta0)) < 1e-6
    sw = inc.switches()
    night = (sw[1] - sw[0]) if inc.model.day_weight(0.5 * (sw[0] + sw[1])) == 0.0 else (sw[2] - sw[1])
    assert night / (2 * math.pi) == pytest.approx(expected, rel=2e-3)
    assert inc.geometry.eclipse_fraction(inc.psi_start) == pytest.approx(expected, rel=2e-3)


def test_conical_shadow_has_penumbra_and_matches_cylinder_on_average():
    """Conical: four switches per orbit (penumbra and umbra), lit fraction in (0, 1) between, eclipse ~ cylinder."""
    sim = Simulation.from_scenario("paper_fig4", orbit_model="inclined", shadow_model="conical", orbits=1)
    sw = sim.switches()
    assert sw.size >= 3
    mid = 0.5 * (sw[0] + sw[1])
    assert 0.0 < sim.model.day_weight(mid) < 1.0
    cyl = Simulation.from_scenario("paper_fig4", orbit_model="inclined", orbits=1)
    assert sim.geometry.eclipse_fraction(0.0) == pytest.approx(cyl.geometry.eclipse_fraction(0.0), rel=1e-2)


def test_high_beta_orbit_has_no_shadow():
    """Orbit normal at the June Sun (i = 90 - 23.44 deg, node at 180 deg): beta ~ 90 deg, no shadow at all."""
    sim = Simulation.from_scenario("paper_fig4", orbits=2, orbit_model="inclined", inclination_deg=66.56,
                                   raan_deg=180.0, msis_epoch="2024-06-21T00:00:00")
    assert abs(math.degrees(sim.geometry.beta0)) > 80.0
    assert sim.switches().size == 0
    assert sim.model.density(1.0) == sim.model.rho_day


def test_stepper_equals_compiled_run_for_an_extended_scenario():
    """The ROS path (Stepper, density from outside) and the compiled run make the same arithmetic: bit for bit."""
    sim = Simulation.from_scenario("retrieve_160km", orbits=1.0, corotating_atmosphere=True,
                                   orbit_model="inclined")
    r = sim.run()
    st = sim.stepper()
    th, ph, ln = [st.theta], [st.phi], [st.length_m]
    while not st.done:
        a, b = st.peek()
        st.advance(sim.model.step_density(a, b))
        th.append(st.theta)
        ph.append(st.phi)
        ln.append(st.length_m)
    assert np.array_equal(th, r.theta) and np.array_equal(ph, r.phi) and np.array_equal(ln, r.length_m)


def test_simulate_cli_reports_an_extended_run(capsys, tmp_path):
    """`tether-sim simulate` on a deployment from a length without steady angle: text, JSON and CSV contract."""
    from tether_sim.cli.main import main

    args = ["simulate", "--tether-length-m", "300", "--length-rate-m-s", "0.1", "--length-max-m", "1000",
            "--initial-theta-deg", "10", "--orbits", "1"]
    assert main(args) == 0
    assert "none (C_i >= 3)" in capsys.readouterr().out
    csv_path = tmp_path / "run.csv"
    assert main([*args, "--json", "--csv", str(csv_path)]) == 0
    import json

    rep = json.loads(capsys.readouterr().out)
    fin = rep["final"]
    assert fin["length_m"] == pytest.approx(300 + 0.1 * fin["orbit"] * rep["derived"]["period_s"], rel=1e-9)
    assert fin["length_rate_m_s"] == pytest.approx(0.1) and fin["phi_rad"] == 0.0 and fin["tension_n"] > 0
    rows = np.loadtxt(csv_path, delimiter=",", skiprows=1)
    assert rows.shape[1] == 10 and rows[-1, 7] == pytest.approx(fin["length_m"])


@pytest.mark.parametrize("over,field", [({"orbits": 20000, "corotating_atmosphere": True}, "step_deg"),
                                        ({"orbits": 5000, "density_model": "nrlmsis_track"}, "orbits")])
def test_extended_runs_have_a_size_guard(over, field):
    """Memory stays bounded: an extended schedule or an NRLMSIS track grid too large is a one-line error."""
    with pytest.raises(ParameterError, match=field) as exc:
        Simulation.from_scenario("paper_fig4", **over)
    assert "\n" not in str(exc.value)


def test_long_inclined_run_finds_switches_chunk_by_chunk():
    """Switch search over more than 100 orbits (chunks) finds two per orbit, none lost at a chunk edge."""
    sim = Simulation.from_scenario("paper_fig4", orbits=250, orbit_model="inclined", step_deg=10.0)
    sw = sim.switches()
    assert abs(sw.size - 500) <= 2 and np.all(np.diff(sw) > 0.1)


@pytest.mark.parametrize("overrides, field", [
    # the exponential law at 100 m/s pushes (T = -199.9 N at t = 0) and, unbounded, reaches 1.8e117 m
    (dict(orbits=0.5, length_law="exponential", length_rate_m_s=100.0, length_max_m=1e300), "length_max_m"),
    (dict(orbits=0.5, length_law="exponential", length_rate_m_s=100.0, length_max_m=5000.0), "length_rate_m_s"),
    # a 264 km tether at 160 km altitude: the subsatellite below the ground
    (dict(orbits=0.5, tether_length_m=264_000.0, length_max_m=300_000.0), "tether_length_m"),
    (dict(orbits=0.5, tether_length_m=80_001.0), "tether_length_m"),
    # at the horizontal with theta' = -omega, drag pulling it up: T = m omega^2 (l (0 + 0 - 1) - d0) < 0
    (dict(orbits=0.5, initial_theta_deg=-90.0, initial_theta_rate_rad_s=-1.19e-3, initial_phi_deg=1e-6),
     "initial_theta_rate_rad_s"),
])
def test_a_slack_or_underground_tether_is_refused(overrides, field):
    with pytest.raises(ParameterError) as err:
        Simulation.from_scenario("paper_fig4", **overrides)
    assert err.value.field == field and "\n" not in str(err.value)


def test_the_longest_tether_above_80_km_runs():
    sim = Simulation.from_scenario("paper_fig4", orbits=0.05, tether_length_m=80_000.0, length_max_m=80_000.0)
    assert sim.run().theta.size > 1


def test_a_state_slack_at_a_step_start_is_the_event_there():
    """A state given from outside (a commanded or perturbed step start) that is already slack: the slack event at
    that very point, not an integration on through negative tension."""
    om = Simulation.from_scenario("paper_fig4").config.omega_rad_s
    sim = Simulation.from_scenario("paper_fig4", orbits=1, initial_phi_deg=1e-6)
    st = sim.stepper()
    a, b = st.peek()
    st.advance(sim.model.step_density(a, b))
    psi0 = st.psi
    st.theta, st.theta_prime = 0.1 - math.pi / 2, -1.0  # (1 + theta')^2 + 3 cos^2 theta - 1 < 0, drag too: T < 0
    assert st.state.theta_rad == 0.1 - math.pi / 2
    a, b = st.peek()
    events = st.advance(sim.model.step_density(a, b))
    assert [type(e) for e in events] == [SlackEvent] and st.done
    assert events[0].psi_rad == pytest.approx(psi0, abs=1e-15) and events[0].theta_rate_rad_s == -om


def test_the_cli_refuses_a_pushing_tether_with_one_line(capsys):
    from tether_sim.cli.main import main as cli_main

    code = cli_main(["simulate", "--orbits", "0.5", "--length-law", "exponential", "--length-rate-m-s", "100",
                     "--length-max-m", "1e300"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "length_max_m" in err and "below 80 km" in err
