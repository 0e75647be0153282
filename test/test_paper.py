"""Reproduction of the Note: steady state, small-libration frequency, energy integral, Fig. 4."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import CubicHermiteSpline
from scipy_reference import reference

from tether_sim.core.batch import simulate_batch
from tether_sim.core.physics import libration_frequency, steady_angle
from tether_sim.core.results import energy
from tether_sim.core.simulation import Simulation

RHO_2 = 1.04e-9


def test_equal_densities_stay_at_steady_state_for_100_orbits():
    """C_1 = C_2: started at theta_0 = asin(C/3) with theta' = 0 the tether stays there to 1e-10 rad."""
    s = Simulation.from_scenario("paper_fig4", rho_day_kg_m3=RHO_2, rho_night_kg_m3=RHO_2, orbits=100)
    assert s.c_day == s.c_night
    r = s.run()
    th0 = steady_angle(s.c_night)
    assert r.orbit[-1] == pytest.approx(100.0, abs=1e-9)
    assert np.max(np.abs(r.theta - th0)) < 1e-10
    assert np.max(np.abs(r.theta_prime)) < 1e-10
    assert r.crossings == []


def _zero_crossings(psi: np.ndarray, y: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """Roots of y(psi) from the cubic Hermite interpolant of the samples (uses theta' too)."""
    return CubicHermiteSpline(psi, y, dy).roots(extrapolate=False)


@pytest.mark.parametrize("rho", [0.0, RHO_2, 1.1177e-9, 1.25e-9])
def test_small_libration_frequency_matches_eq6(rho):
    """Started 1e-4 rad off theta_0 (C_1 = C_2), the measured libration frequency is p_i of Eq. (6) to 1e-4.

    The frequency is the slope of a straight line fitted to the upward and downward zero crossings of
    theta - theta_0 over 50 orbits (each crossing is half a period later than the previous).
    """
    base = Simulation.from_scenario("paper_fig4", rho_day_kg_m3=rho, rho_night_kg_m3=rho)
    th0 = steady_angle(base.c_day)
    s = Simulation.from_scenario("paper_fig4", rho_day_kg_m3=rho, rho_night_kg_m3=rho, orbits=50,
                                 initial_theta_deg=math.degrees(th0 + 1e-4))
    r = s.run()
    roots = _zero_crossings(r.psi, r.theta - th0, r.theta_prime)
    p_expected = libration_frequency(base.c_day)
    assert roots.size == pytest.approx(100 * p_expected, abs=2)  # two zero crossings per libration period
    half_periods = np.arange(roots.size)
    slope = np.polyfit(half_periods, roots, 1)[0]  # Psi per half period = pi / p
    p_measured = math.pi / slope
    assert abs(p_measured - p_expected) < 1e-4
    # the amplitude stays 1e-4 rad: really a small libration
    assert np.max(np.abs(r.theta - th0)) == pytest.approx(1e-4, rel=1e-3)


@pytest.mark.parametrize("theta_deg", [30.0, 80.0])
def test_energy_integral_without_drag(theta_deg):
    """rho = 0: 0.5 theta'^2 + 1.5 sin^2(theta) drifts < 1e-9 relative over 100 orbits (80 deg: near the
    separatrix at 90 deg, the hardest case)."""
    s = Simulation.from_scenario("paper_fig4", rho_day_kg_m3=0.0, rho_night_kg_m3=0.0, orbits=100,
                                 initial_theta_deg=theta_deg)
    assert s.c_day == s.c_night == 0.0
    r = s.run()
    e = energy(r.theta, r.theta_prime)
    e0 = 1.5 * math.sin(math.radians(theta_deg)) ** 2
    assert e[0] == pytest.approx(e0, rel=1e-15)
    drift = np.max(np.abs(e - e0)) / e0
    assert drift < 1e-9
    # it librates (does not rotate) with the full amplitude
    assert np.max(np.abs(r.theta)) == pytest.approx(math.radians(theta_deg), abs=1e-9)
    assert r.crossings == []


# --- Fig. 4 ----------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def fig4():
    sim = Simulation.from_scenario("paper_fig4")
    return sim, sim.run()


def test_fig4_initial_condition_is_the_papers(fig4):
    """Psi = -Psi1, theta = theta_01, theta' = 0 (the Note's Fig. 4 initial conditions)."""
    sim, r = fig4
    assert sim.psi_start == -sim.psi1
    assert r.theta[0] == steady_angle(sim.c_day)
    assert r.theta_prime[0] == 0.0
    assert sim.params["rho_night_kg_m3"] == RHO_2 and sim.params["altitude_km"] == 160.0
    assert sim.config.ballistic == pytest.approx(1.1e-4, rel=1e-14)


def test_fig4_crosses_the_horizontal_in_the_ninth_orbit(fig4):
    """paper_fig4: the libration diverges and first crosses the local horizontal during orbit 9."""
    sim, r = fig4
    first = r.first_crossing
    assert first is not None
    assert 8.0 <= first.orbit < 9.0
    assert first.as_dict()["orbit_number"] == 9
    assert first.orbit == pytest.approx(8.5806, abs=1e-4)  # measured, middle of orbit 9: not at an edge
    assert first.theta_rad == pytest.approx(math.pi / 2)
    # before that it stays below the horizontal; the peak-to-peak libration per orbit beats
    # (measured 0.197, 0.550, 0.452, 0.168, 0.339, 0.589, 0.570, 0.465 rad in orbits 1-8)
    before = r.orbit < first.orbit
    assert np.all(np.abs(r.theta[before]) < math.pi / 2)
    per_orbit = np.array([np.ptp(r.theta[(r.orbit >= k) & (r.orbit < k + 1)]) for k in range(8)])
    assert np.allclose(per_orbit, [0.197, 0.550, 0.452, 0.168, 0.339, 0.589, 0.570, 0.465], atol=2e-3)


def test_fig4_ninth_orbit_confirmed_by_scipy(fig4):
    """The independent DOP853 reference (rtol 1e-12) also puts the first crossing at orbit 8.5806."""
    sim, r = fig4
    ref = reference(sim.psi_start, sim.psi_start + 9 * 2 * math.pi, sim.psi1, sim.c_day, sim.c_night,
                    sim.theta_start, events=True, dense=False)
    orbit = (ref.crossings[0] - sim.psi_start) / (2 * math.pi)
    assert 8.0 <= orbit < 9.0
    assert orbit == pytest.approx(r.first_crossing.orbit, abs=1e-9)


def _crossing_orbit(rho_day: np.ndarray, orbits: float) -> np.ndarray:
    sim = Simulation.from_scenario("paper_fig4")
    cpr = sim.config.drag_parameter(1.0)
    rho_day = np.asarray(rho_day, float)
    return simulate_batch(np.full(rho_day.size, sim.psi1), cpr * rho_day, sim.c_night, orbits,
                          sim.step_rad).first_crossing_orbit


def test_fig4_ninth_orbit_band_edges():
    """The band of rho_1 with the crossing in orbit 9 is [1.11673e-9, 1.11872e-9] (0.18 % wide; bisected
    edges 1.1167258e-9 and 1.1187197e-9, see benchmarks/scan_fig4_rho.py); just outside it the first
    crossing is past orbit 9."""
    inside = np.array([1.11673e-9, 1.1168e-9, 1.1177e-9, 1.1186e-9, 1.11871e-9])
    outside = np.array([1.11672e-9, 1.1165e-9, 1.11873e-9, 1.1190e-9])
    o_in = _crossing_orbit(inside, 30.0)
    o_out = _crossing_orbit(outside, 30.0)
    assert np.all((o_in >= 8) & (o_in < 9)), o_in
    assert np.all(o_out >= 9), o_out


def test_crossing_orbit_is_not_monotonic_in_rho1():
    """Raising rho_1 moves the first crossing later, then off the 12-orbit horizon, then earlier again.

    Each value's crossing orbit is stable to 1e-3 orbits under a +-1e-13 kg/m^3 change of rho_1 (checked
    when choosing them), and the kernel agrees with DOP853 on each to 1e-6 orbits.
    """
    rho = np.array([1.1000e-9, 1.1080e-9, 1.1130e-9, 1.1177e-9, 1.1230e-9, 1.1300e-9])
    expected = np.array([4.4415, 5.5785, np.inf, 8.5806, 3.4152, 1.7519])
    o = _crossing_orbit(rho, 12.0)
    o = np.where(np.isnan(o), np.inf, o)
    assert np.allclose(o, expected, atol=1e-3, rtol=0)
    d = np.sign(np.diff(o[np.isfinite(o)]))
    assert (d > 0).any() and (d < 0).any()  # up and down, even ignoring the non-crossing value
    sim = Simulation.from_scenario("paper_fig4")
    for rho1, orbit in zip(rho, o):
        s = Simulation.from_scenario("paper_fig4", rho_day_kg_m3=float(rho1), orbits=12)
        ref = reference(s.psi_start, s.psi_end, sim.psi1, s.c_day, s.c_night, s.theta_start, events=True,
                        dense=False)
        ref_orbit = (ref.crossings[0] - s.psi_start) / (2 * math.pi) if ref.crossings else np.inf
        assert ref_orbit == pytest.approx(orbit, abs=1e-6)
