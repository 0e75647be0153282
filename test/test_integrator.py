"""The Taylor-series integrator against an independent scipy DOP853 reference.

The reference (test/scipy_reference.py) recomputes the switch angles from the
paper's geometry and integrates each day/night arc separately with
``solve_ivp(DOP853, rtol=1e-12, atol=1e-14)``; it shares no code with
tether_sim.core.integrators.taylor.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy_reference import arc_bounds, reference, rhs

from tether_sim.core.batch import simulate_batch
from tether_sim.core.integrators import taylor as kernels
from tether_sim.core.results import IntegrationError
from tether_sim.core.simulation import Simulation
from tether_sim.errors import ParameterError


@pytest.fixture(scope="module")
def fig4_9() -> Simulation:
    """The paper_fig4 scenario over 9 orbits, default step and density model."""
    return Simulation.from_scenario("paper_fig4", orbits=9)


@pytest.fixture(scope="module")
def fig4_ref(fig4_9):
    s = fig4_9
    return reference(s.psi_start, s.psi_end, s.psi1, s.c_day, s.c_night, s.theta_start, events=True)


def test_default_settings_match_dop853_sample_by_sample(fig4_9, fig4_ref):
    """Every recorded step end within 1e-8 rad of DOP853 rtol 1e-12 over 9 orbits (measured: ~5e-12)."""
    r = fig4_9.run()
    assert r.psi[0] == fig4_9.psi_start and r.psi[-1] == pytest.approx(fig4_9.psi_end, abs=1e-12)
    assert r.orbit[-1] == pytest.approx(9.0, abs=1e-12)
    err = np.abs(r.theta - fig4_ref(r.psi))
    assert np.all(np.isfinite(err))
    assert err.max() < 1e-8
    # the run is a real test of accuracy: it reaches and passes the horizontal
    assert np.abs(r.theta).max() > math.pi / 2


def test_theta_prime_matches_dop853(fig4_9):
    """theta and theta' = dtheta/dPsi at the end of 9 orbits within 1e-8 of the reference."""
    s = fig4_9
    r = s.run()
    y = np.array([s.theta_start, 0.0])
    for lo, hi, day in arc_bounds(s.psi_start, s.psi_end, s.psi1):
        y = solve_ivp(rhs, (lo, hi), y, method="DOP853", rtol=1e-12, atol=1e-14,
                      args=(s.c_day if day else s.c_night,)).y[:, -1]
    assert abs(r.theta[-1] - y[0]) < 1e-8
    assert abs(r.theta_prime[-1] - y[1]) < 1e-8


def test_steps_end_exactly_at_every_switch(fig4_9):
    """Every day/night switch of the run is a sample (steps never straddle a density jump)."""
    r = fig4_9.run()
    switches = [a for a, _b, _d in arc_bounds(fig4_9.psi_start, fig4_9.psi_end, fig4_9.psi1)[1:]]
    assert len(switches) == 17  # 9 orbits from the start of day: 9 dusks + 8 dawns
    for sw in switches:
        assert np.min(np.abs(r.psi - sw)) < 1e-12
    # and no step is longer than step_deg
    assert np.diff(r.psi).max() <= math.radians(fig4_9.params["step_deg"]) * (1 + 1e-12)


def test_first_crossing_matches_scipy_event(fig4_9, fig4_ref):
    """first_crossing psi within 1e-9 rad of solve_ivp's event on cos(theta) (measured: ~5e-12)."""
    r = fig4_9.run()
    assert r.first_crossing is not None and fig4_ref.crossings
    assert abs(r.first_crossing.psi_rad - fig4_ref.crossings[0]) < 1e-9
    # the root is inside a step, not at a sample: it comes from the step polynomial
    assert np.min(np.abs(r.psi - r.first_crossing.psi_rad)) > 1e-6
    assert r.first_crossing.theta_rad == pytest.approx(math.pi / 2, abs=0)
    # the reference's theta at the kernel's crossing is the horizontal
    assert abs(fig4_ref(np.array([r.first_crossing.psi_rad]))[0] - math.pi / 2) < 1e-9


def test_all_crossings_over_12_orbits_match_scipy_events():
    """After the first crossing the tether keeps going over: all 4 crossings of 12 orbits within 1e-9 rad."""
    s = Simulation.from_scenario("paper_fig4", orbits=12)
    r = s.run()
    ref = reference(s.psi_start, s.psi_end, s.psi1, s.c_day, s.c_night, s.theta_start, events=True, dense=False)
    assert len(r.crossings) == len(ref.crossings) == 4
    for c, x in zip(r.crossings, ref.crossings):
        assert abs(c.psi_rad - x) < 1e-9
    # alternate directions through +90 deg: over, back, over, back
    assert [c.direction for c in r.crossings] == [1, -1, 1, -1]
    assert r.crossings[0].time_s == pytest.approx((r.crossings[0].psi_rad - s.psi_start) / s.config.omega_rad_s)


def test_stepper_reproduces_run_exactly(fig4_9):
    """Stepper (the ROS simulator's path) makes the same arithmetic as run(): identical to 1e-15 rad."""
    r = fig4_9.run()
    st = fig4_9.stepper()
    psis, thetas, found = [st.psi], [st.theta], []
    while not st.done:
        a, b = st.peek()
        found += st.advance(fig4_9.model.step_density(a, b))
        psis.append(st.psi)
        thetas.append(st.theta)
    assert len(psis) == r.psi.size
    assert np.max(np.abs(np.array(psis) - r.psi)) < 1e-15
    assert np.max(np.abs(np.array(thetas) - r.theta)) < 1e-15
    assert [c.psi_rad for c in found] == pytest.approx([c.psi_rad for c in r.crossings], abs=1e-15)


def test_batch_matches_single_runs_with_different_altitudes():
    """simulate_batch over 200 sets (altitude 130-250 km, so 200 switch angles) agrees with Simulation to 1e-9."""
    rng = np.random.default_rng(20260213)
    k = 200
    alt = rng.uniform(130.0, 250.0, k)
    ratio = rng.uniform(1.0, 1.15, k)  # rho_1/rho_2
    sims = []
    for h, q in zip(alt, ratio):
        p = {"altitude_km": float(h), "orbits": 9.0}
        probe = Simulation.from_scenario("paper_fig4", **p)
        rho2 = 0.9 * 3.0 / probe.config.drag_parameter(1.0) / 1.15 * rng.uniform(0.7, 1.0)  # C_1 < 2.7
        sims.append(Simulation.from_scenario("paper_fig4", rho_night_kg_m3=rho2, rho_day_kg_m3=rho2 * q, **p))
    psi1 = np.array([s.psi1 for s in sims])
    assert np.ptp(psi1) > 0.05  # really different switch angles
    b = simulate_batch(psi1, np.array([s.c_day for s in sims]), np.array([s.c_night for s in sims]), 9.0,
                       sims[0].step_rad)
    th_end = np.empty(k)
    w_end = np.empty(k)
    first = np.full(k, np.nan)
    ncross = np.empty(k, dtype=int)
    for i, s in enumerate(sims):
        r = s.run()
        th_end[i], w_end[i] = r.theta[-1], r.theta_prime[-1]
        ncross[i] = len(r.crossings)
        if r.crossings:
            first[i] = r.crossings[0].psi_rad
    assert np.max(np.abs(b.theta_end - th_end)) < 1e-9
    assert np.max(np.abs(b.theta_prime_end - w_end)) < 1e-9
    assert np.array_equal(b.n_crossings, ncross)
    assert np.array_equal(np.isnan(b.first_crossing_psi), np.isnan(first))
    crossed = ~np.isnan(first)
    assert 10 < crossed.sum() < k  # the sample holds both crossing and non-crossing runs
    assert np.max(np.abs(b.first_crossing_psi[crossed] - first[crossed])) < 1e-9


def test_batch_shapes_broadcast():
    """A 2-D parameter grid keeps its shape; scalar arguments broadcast."""
    s = Simulation.from_scenario("paper_fig4")
    c_day = s.c_day * np.linspace(0.98, 1.02, 6).reshape(2, 3)
    b = simulate_batch(np.full((2, 3), s.psi1), c_day, s.c_night, 9.0, s.step_rad)
    assert b.theta_end.shape == (2, 3) and b.first_crossing_orbit.shape == (2, 3)
    single = simulate_batch(np.array([s.psi1]), np.array([c_day[1, 2]]), s.c_night, 9.0, s.step_rad)
    assert b.theta_end[1, 2] == single.theta_end[0]


# --- smooth day/night transition ---------------------------------------------------------------------------
# The kernel takes the density of a step at the step's midpoint (the contract the ROS density node follows), so
# across a blend the density is a staircase and the smooth model is second order in the step. scipy with the
# same staircase would only repeat the kernel's own approximation, so the reference here integrates the
# *continuous* raised-cosine density (breaking at the blend edges, where it is only C^1) and the test checks
# that the kernel converges to it as step_deg shrinks.


def _smooth_reference(sim: Simulation) -> float:
    """theta at psi_end for the continuous blended density, DOP853 rtol 1e-12, arcs cut at blend edges."""
    half = 0.5 * sim.model.width_rad
    psi1 = sim.psi1

    def weight(psi: float) -> float:  # independent re-implementation of the raised cosine
        x = (psi + psi1) % (2 * math.pi)
        d_dusk = x - 2 * psi1
        d_dawn = x if x < math.pi else x - 2 * math.pi
        if abs(d_dusk) < half:
            return 0.5 * (1 - math.sin(0.5 * math.pi * d_dusk / half))
        if abs(d_dawn) < half:
            return 0.5 * (1 + math.sin(0.5 * math.pi * d_dawn / half))
        return 1.0 if x < 2 * psi1 else 0.0

    def f(psi, y):
        c = sim.c_night + (sim.c_day - sim.c_night) * weight(psi)
        return [y[1], math.cos(y[0]) * (c - 3 * math.sin(y[0]))]

    edges = {sim.psi_start, sim.psi_end}
    for a, _b, _d in arc_bounds(sim.psi_start - 1.0, sim.psi_end + 1.0, psi1)[1:]:
        for e in (a - half, a + half):
            if sim.psi_start < e < sim.psi_end:
                edges.add(e)
    edges = sorted(edges)
    y = np.array([sim.theta_start, sim.theta_prime_start])
    for lo, hi in zip(edges[:-1], edges[1:]):
        y = solve_ivp(f, (lo, hi), y, method="DOP853", rtol=1e-12, atol=1e-14).y[:, -1]
    return float(y[0])


def test_smooth_model_converges_as_step_shrinks():
    """Error vs the continuous-density reference at 1.5 orbits quarters with the step, < 2e-7 rad at 1/16 deg.

    Measured: 7.4e-5 rad at the default 2 deg, 1.0e-7 rad at 0.0625 deg (second order: midpoint density).
    """
    base = dict(orbits=1.5, density_model="smooth", transition_width_deg=5.0)
    sim0 = Simulation.from_scenario("paper_fig4", step_deg=1.0, **base)
    ref = _smooth_reference(sim0)
    errs = []
    for step in (1.0, 0.5, 0.25, 0.125, 0.0625):
        s = Simulation.from_scenario("paper_fig4", step_deg=step, **base)
        errs.append(abs(s.run().theta[-1] - ref))
    errs = np.array(errs)
    assert np.all(errs[1:] <= 0.3 * errs[:-1])  # second order (midpoint density), monotonic
    assert errs[-1] < 2e-7


def test_smooth_model_blend_is_between_levels_and_centred():
    """The blend weight is 1/2 exactly at the switch angles and monotonic across each transition."""
    s = Simulation.from_scenario("paper_fig4", density_model="smooth", transition_width_deg=5.0)
    w = math.radians(5.0)
    assert s.model.day_weight(s.psi1) == pytest.approx(0.5, abs=1e-12)
    assert s.model.day_weight(-s.psi1) == pytest.approx(0.5, abs=1e-12)
    dusk = np.linspace(s.psi1 - w, s.psi1 + w, 101)
    vals = np.array([s.model.day_weight(x) for x in dusk])
    assert np.all(np.diff(vals) <= 0) and vals[0] == 1.0 and vals[-1] == 0.0
    assert s.model.density(0.0) == s.model.rho_day and s.model.density(math.pi) == s.model.rho_night


def test_order_rule():
    """Taylor order grows as the step grows, inside [ORDER_MIN, ORDER_MAX]; default 2 deg step -> 13."""
    orders = [kernels.order_for(math.radians(d)) for d in (0.01, 0.5, 2.0, 5.0, 10.0, 30.0)]
    assert orders == sorted(orders)
    assert orders[0] == kernels.ORDER_MIN and orders[-1] == kernels.ORDER_MAX
    h = math.radians(2.0)
    n = kernels.order_for(h)
    assert n == 13
    assert (h / kernels.RADIUS_RAD) ** n < kernels.TRUNCATION_TOL


def test_backward_rotation_crossings_match_scipy():
    """No drag, theta' = -3 (energy 4.5 > 1.5: the tether rotates backwards, and |theta'| >= sqrt(6) > 2
    throughout, so it stays taut: T / (m omega^2 l) >= theta' (theta' + 2) > 0): every crossing of
    -pi/2 - k pi in 3 orbits matches the DOP853 events to 1e-9 rad, and theta to 1e-8 rad."""
    omega = Simulation.from_scenario("paper_fig4").config.omega_rad_s
    s = Simulation.from_scenario("paper_fig4", rho_day_kg_m3=0.0, rho_night_kg_m3=0.0, initial_theta_deg=0.0,
                                 initial_theta_rate_rad_s=-3.0 * omega, orbits=3)
    r = s.run()
    ref = reference(s.psi_start, s.psi_end, s.psi1, 0.0, 0.0, 0.0, w0=-3.0, events=True)
    assert r.slack_events == [] and len(r.crossings) == len(ref.crossings) == 16
    assert [c.theta_rad for c in r.crossings] == pytest.approx([-math.pi / 2 - k * math.pi for k in range(16)])
    assert all(c.direction == -1 for c in r.crossings)
    assert max(abs(c.psi_rad - x) for c, x in zip(r.crossings, ref.crossings)) < 1e-9
    assert np.max(np.abs(r.theta - ref(r.psi))) < 1e-8


@pytest.mark.parametrize("rate", [0.03, 0.1, pytest.param(1.0, marks=pytest.mark.slow)])  # 1.0: heavy for test-fast
def test_fast_initial_rotation_matches_dop853(rate):
    """initial_theta_rate_rad_s over its whole range [-1, 1]: substeps keep the Taylor steps accurate.

    Without substeps: 1.1e-8 rad at 0.03 rad/s, 0.049 rad at 0.1 rad/s, NaN at 1.0; with them within 1e-9 rad
    (relative to max(1, |theta|): at 1 rad/s theta reaches 1e4 rad, where DOP853 rtol 1e-12 itself is 1e-8).
    """
    s = Simulation.from_scenario("paper_fig4", orbits=2, initial_theta_rate_rad_s=rate)
    r = s.run()
    ref = reference(s.psi_start, s.psi_end, s.psi1, s.c_day, s.c_night, s.theta_start, w0=s.theta_prime_start)
    err = np.abs(r.theta - ref(r.psi)) / np.maximum(1.0, np.abs(r.theta))
    assert np.all(np.isfinite(r.theta)) and err.max() < 1e-9
    # a rotor crosses the horizontal every half turn: the count follows the total turn
    assert len(r.crossings) == pytest.approx(abs(r.theta[-1] - r.theta[0]) / math.pi, abs=2)


def test_stepper_matches_run_for_a_fast_rotor():
    """The substeps are the same arithmetic in the stepper (the ROS path) as in run()."""
    s = Simulation.from_scenario("paper_fig4", orbits=0.5, initial_theta_rate_rad_s=-0.4)
    r = s.run()
    st = s.stepper()
    n = 0
    while not st.done:
        a, b = st.peek()
        n += len(st.advance(s.model.step_density(a, b)))
    assert st.theta == r.theta[-1] and n == len(r.crossings)


@pytest.mark.parametrize("over", [{"step_deg": 1e-12}, {"step_deg": 1e-16}, {"orbits": 100000, "step_deg": 0.05}])
def test_absurd_sample_counts_are_refused_before_allocating(over):
    """A run that would need more than MAX_SAMPLES samples is a one-line ParameterError naming step_deg."""
    with pytest.raises(ParameterError, match="step_deg") as exc:
        Simulation.from_scenario("paper_fig4", **over)
    assert "\n" not in str(exc.value) and "orbits" in str(exc.value)


def test_non_finite_state_is_an_error_not_a_silent_nan():
    """A diverging run raises IntegrationError (the CLI turns it into one line and exit status 2)."""
    s = Simulation.from_scenario("paper_fig4", orbits=0.1)
    with pytest.raises(IntegrationError):
        s._check_finite(np.array([0.0, math.nan]), np.zeros(2))


def test_smooth_model_starts_at_theta01_and_crosses_with_the_paper():
    """The start angle is theta_0 of the initial arc's centre (not of the blend's 0.5 at the start switch).

    Starting at the blend's midpoint would give 57.72 deg and a crossing in orbit 1.80; theta_01 = 61.152 deg, and the
    5 deg blend crosses at orbit 8.5756, 0.005 orbit from the paper's step (8.5806).
    """
    two = Simulation.from_scenario("paper_fig4")
    smooth = Simulation.from_scenario("paper_fig4", density_model="smooth", transition_width_deg=5.0)
    assert smooth.theta_start == two.theta_start == pytest.approx(math.radians(61.152), abs=1e-4)
    x = smooth.run().first_crossing
    assert x is not None and x.orbit == pytest.approx(8.5756, abs=1e-3)
