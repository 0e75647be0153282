"""Floquet analysis: monodromy against scipy (expm and solve_ivp), multipliers, forcing and the nonlinear core."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from tether_sim.core.batch import simulate_batch
from tether_sim.core.physics import shadow_angles
from tether_sim.core.simulation import Simulation
from tether_sim.studies.floquet import (
    floquet,
    linear_crossing_orbit,
    linear_response,
    monodromy,
    orbit_phase,
    segment_matrix,
)

PSI1, PSI2 = shadow_angles(6378e3, 6538e3)  # h = 160 km


def p_of(c: float) -> float:
    return math.sqrt(3.0 - c * c / 3.0)


def linear_rhs(c: float):
    """theta'' = -p^2 (theta - theta0): Eq. (5) in absolute theta (independent of tether_sim.studies.floquet)."""
    p2, t0 = 3.0 - c * c / 3.0, math.asin(c / 3.0)
    return lambda _s, y: [y[1], -p2 * (y[0] - t0)]


def orbit_scipy(c1: float, c2: float, y0: np.ndarray) -> np.ndarray:
    """One orbit of the linearized system from dawn with solve_ivp (DOP853), each arc on its own."""
    y = solve_ivp(linear_rhs(c1), (0.0, 2 * PSI1), y0, method="DOP853", rtol=1e-12, atol=1e-13).y[:, -1]
    return solve_ivp(linear_rhs(c2), (0.0, PSI2), y, method="DOP853", rtol=1e-12, atol=1e-13).y[:, -1]


@pytest.mark.parametrize("c", [0.0, 0.5, 1.7, 2.4449, 2.9])
def test_equal_densities_multipliers_on_unit_circle_at_angle_2pi_p(c):
    fl = floquet(c, c, PSI1)
    lam = np.sort_complex(fl.multipliers)
    expected = np.sort_complex(np.array([np.exp(2j * math.pi * p_of(c)), np.exp(-2j * math.pi * p_of(c))]))
    np.testing.assert_allclose(np.abs(lam), 1.0, atol=1e-7)  # sqrt of a rounding-level discriminant near +-2
    np.testing.assert_allclose(lam, expected, atol=1e-7)
    assert float(fl.trace) == pytest.approx(2 * math.cos(2 * math.pi * p_of(c)), abs=1e-12)
    m, b = monodromy(c, c, PSI1)
    np.testing.assert_allclose(b, 0.0, atol=1e-15)  # no jump, no forcing


@pytest.mark.parametrize("c1, c2", [(2.6277, 2.4450), (1.0, 2.0), (2.9, 0.3), (0.0, 2.99)])
def test_monodromy_equals_expm_and_solve_ivp(c1, c2):
    m, b = monodromy(c1, c2, PSI1)
    a = lambda c: np.array([[0.0, 1.0], [-(3.0 - c * c / 3.0), 0.0]])  # noqa: E731
    np.testing.assert_allclose(m, expm(a(c2) * PSI2) @ expm(a(c1) * 2 * PSI1), rtol=0, atol=1e-12)
    t01, t02 = math.asin(c1 / 3), math.asin(c2 / 3)
    # columns of M: unit deviations from the day equilibrium; b: the orbit from the equilibrium itself
    for k in range(2):
        e = np.eye(2)[k]
        y = orbit_scipy(c1, c2, np.array([t01, 0.0]) + e)
        np.testing.assert_allclose(y - [t01, 0.0], m @ e + b, atol=1e-9)
    y = orbit_scipy(c1, c2, np.array([t01, 0.0]))
    np.testing.assert_allclose(y - [t01, 0.0], b, atol=1e-10)
    assert np.linalg.det(m) == pytest.approx(1.0, abs=1e-12)
    assert t02 != t01  # the cases do force


def test_segment_matrix_limits():
    np.testing.assert_allclose(segment_matrix(0.0, 2.0), [[1.0, 2.0], [0.0, 1.0]])  # p -> 0: free drift
    np.testing.assert_allclose(segment_matrix(1.0, 2 * math.pi), np.eye(2), atol=1e-15)


def test_affine_map_predicts_the_nonlinear_core_for_a_small_jump():
    """A tiny density difference: N orbits of the nonlinear kernel equal N steps of x -> M x + b to O(d^2)."""
    c1, c2, n = 1.0, 0.999, 7
    m, b = monodromy(c1, c2, PSI1)
    x = np.zeros(2)
    for _ in range(n):
        x = m @ x + b
    r = simulate_batch(np.array([PSI1]), np.array([c1]), np.array([c2]), float(n), math.radians(2.0))
    t01 = math.asin(c1 / 3)
    d = math.asin(c1 / 3) - math.asin(c2 / 3)
    got = np.array([r.theta_end[0] - t01, r.theta_prime_end[0]])
    assert np.linalg.norm(x) > 0.5 * d  # the forcing did move it
    np.testing.assert_allclose(got, x, atol=5 * d * d + 1e-12)


def test_parametric_instability_and_forced_resonance():
    # day and night close to p = 1/2 per orbit: phase ~ pi: multiplier near -1, unstable tongue
    c = np.linspace(2.5, 2.999, 4000)
    fl = floquet(c, c * 0.985, PSI1)
    unstable = fl.parametric_unstable
    assert unstable.any()
    i = int(np.argmax(fl.spectral_radius))
    assert fl.spectral_radius[i] > 1.0 and abs(fl.trace[i]) > 2.0
    assert np.all(fl.spectral_radius[~unstable] == pytest.approx(1.0, abs=1e-6))
    # growth of a deviation over 20 orbits follows the spectral radius
    m, _ = monodromy(c[i], c[i] * 0.985, PSI1)
    grow = np.linalg.norm(np.linalg.matrix_power(m, 20), 2)
    assert grow >= 0.999 * fl.spectral_radius[i] ** 20 > 10.0
    # forced resonance: the amplitude the switch forcing builds up over many orbits grows without bound as a
    # multiplier approaches 1 (phase per orbit -> 2 pi), and the thin tongue there is unstable too
    c1 = np.linspace(2.30, 2.80, 201)
    f2 = floquet(c1, 2.2, PSI1)
    _, peak = linear_response(c1, 2.2, PSI1, 400.0, samples=16)
    amp = peak - np.arcsin(c1 / 3)
    i1 = int(np.argmin(f2.distance_to_one))
    assert f2.distance_to_one[i1] < 0.05 and abs(orbit_phase(c1[i1], 2.2, PSI1) / (2 * math.pi) - 1) < 0.01
    far = f2.distance_to_one > 0.5
    assert far.sum() > 10 and amp[i1] > 100 * amp[far].max()
    # on the stable side, closer to 1 means larger (amplitude ~ 1 / rotation)
    side = (c1 < c1[i1]) & ~f2.parametric_unstable
    assert np.all(np.diff(amp[side]) > 0)


def test_orbit_phase_of_the_paper_case_is_near_2pi():
    sim = Simulation.from_scenario("paper_fig4")
    ph = float(orbit_phase(sim.c_day, sim.c_night, sim.psi1))
    assert ph / (2 * math.pi) == pytest.approx(0.908, abs=0.002)
    fl = floquet(sim.c_day, sim.c_night, sim.psi1)
    # rotation of the monodromy = 2 pi - phase here (folded into [0, pi])
    assert float(fl.rotation) == pytest.approx(2 * math.pi - ph, abs=0.02)


def test_linear_crossing_orbit_against_dense_scipy_integration():
    sim = Simulation.from_scenario("paper_fig4")
    c1, c2, psi1 = sim.c_day, sim.c_night, sim.psi1
    got = float(linear_crossing_orbit(c1, c2, psi1, 12.0, samples=256))
    # reference: integrate the linearized arcs with an event at |theta| = 90 deg
    y = np.array([math.asin(c1 / 3), 0.0])
    s0, found = 0.0, None
    for _k in range(12):
        for c, length in ((c1, 2 * psi1), (c2, 2 * math.pi - 2 * psi1)):
            ev = lambda _s, yy: yy[0] - math.pi / 2  # noqa: E731
            ev.terminal = True
            sol = solve_ivp(linear_rhs(c), (0.0, length), y, method="DOP853", rtol=1e-11, atol=1e-12, events=ev)
            if sol.t_events[0].size:
                found = (s0 + sol.t_events[0][0]) / (2 * math.pi)
                break
            y, s0 = sol.y[:, -1], s0 + length
        if found is not None:
            break
    assert found is not None
    assert got == pytest.approx(found, abs=2e-3)
    # and the nonlinear simulation crosses much later: the linear beat overestimates the growth
    assert sim.run().first_crossing.orbit > got + 3.0


def test_floquet_resonance_line_is_eq10_for_equal_densities():
    from tether_sim.core.physics import required_ballistic
    from tether_sim.studies.floquet import resonance_ballistic

    r = 6378e3 + np.array([130e3, 160e3, 240e3])
    psi1, _ = shadow_angles(6378e3, r)
    rho = np.array([5e-9, 1.04e-9, 6e-11])
    np.testing.assert_allclose(resonance_ballistic(rho, rho, r, psi1), required_ballistic(rho, 6378e3, r - 6378e3),
                               rtol=1e-12)
    # a denser day moves the whole-orbit resonance below the night line of Eq. (10), above the day line
    b = resonance_ballistic(1.1177e-9, 1.04e-9, 6538e3, PSI1)
    assert required_ballistic(1.1177e-9, 6378e3, 160e3) < b < required_ballistic(1.04e-9, 6378e3, 160e3)


def test_sweep_floquet_comparison_small_amplitudes_agree():
    """Far from resonance (small libration) the linear max |theta| is the simulated one."""
    from tether_sim.config.scenario import load_scenario
    from tether_sim.studies.sweep import SweepSpec, run_sweep

    p = load_scenario("paper_fig4", {"orbits": 8.0, "step_deg": 5.0})
    res = run_sweep(SweepSpec.from_ranges(p, (150.0, 170.0, 3), (1e-5, 3e-5, 6)), progress=False)
    cmp = res.floquet_comparison()
    assert cmp["simulated_points"] == 18 and cmp["crossing_agreement"] == 1.0
    assert cmp["quiet_points_max_abs_theta_error_deg"]["p90"] < 0.05
