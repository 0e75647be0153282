"""Libration control by reel rate: design model, H-infinity synthesis, limits, closed-loop bounds.

Independent checks: the linearisation against finite differences of (C1), the zero-order-hold model against
scipy's solve_ivp of the continuous linear system, the Riccati solution against scipy's DARE solver, and the
synthesised gain's H-infinity norm against control.norm (slycot AB13DD).  The closed loops run on the
library's own integrator (core's RK8 step of Eq. E1), not on the design model.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import solve_discrete_are

from tether_sim.config.run_config import RunConfig
from tether_sim.config.scenario import load_scenario
from tether_sim.control import make_controller
from tether_sim.control.hinf import closed_loop_norm, hinf_state_feedback, min_gamma
from tether_sim.control.laws import DensityEstimator, ReelLimits
from tether_sim.control.model import DesignModel, rhs
from tether_sim.control.periodic import periodic_optimum
from tether_sim.control.robust import REGION, RobustLaw
from tether_sim.control.uncertainty import DensityHistory, band_pairs, run_case, schedule_floor
from tether_sim.core.physics import TetherConfig, drag_parameter
from tether_sim.core.simulation import Simulation
from tether_sim.errors import ParameterError

REPO = Path(__file__).resolve().parent.parent
H = math.radians(2.0)

# The worst density history found by `benchmarks/control_montecarlo.py` for the robust law (per orbit: day,
# night, kg/m^3; the last pair holds).  Kept here so the suite re-checks the worst case on every run.
WORST_HISTORY = np.array([[0.9125, 1.1375], [0.9125, 0.8], [1.25, 0.8], [1.25, 0.8], [1.25, 1.25], [1.1375, 0.8],
                          [0.8, 1.25], [0.8, 1.25]]) * 1e-9


def params(**kw):
    return RunConfig.from_mapping(load_scenario("paper_fig4", kw))


def state(psi=0.0, theta=0.5, rate=0.0, length=1000.0):
    return SimpleNamespace(psi_rad=psi, theta_rad=theta, theta_rate_rad_s=rate, length_m=length, length_rate_m_s=0.0)


# --- design model ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("theta_r_deg", [20.0, 39.0, 61.0])
def test_linearisation_matches_finite_differences_of_c1(theta_r_deg):
    m = DesignModel(math.radians(theta_r_deg), H)
    a, bu, bw = m.continuous()
    th_r, c_r, e = m.theta_r_rad, m.c_ref, 1e-6

    def f(d, w, mu, v):  # theta'' of (C1) in the design coordinates
        return rhs(th_r + d, w, c_r * math.exp(mu), v)

    assert abs(f(0, 0, 0, 0)) < 1e-15  # theta_r is the equilibrium at lam = w
    assert (f(e, 0, 0, 0) - f(-e, 0, 0, 0)) / (2 * e) == pytest.approx(a[1, 0], abs=1e-8)
    assert (f(0, e, 0, 0) - f(0, -e, 0, 0)) / (2 * e) == pytest.approx(a[1, 1], abs=1e-8)
    assert (f(0, 0, e, 0) - f(0, 0, -e, 0)) / (2 * e) == pytest.approx(bw[1, 0], abs=1e-8)  # density
    assert (f(0, 0, -e, 0) - f(0, 0, e, 0)) / (2 * e) == pytest.approx(a[1, 2], abs=1e-8)  # log length
    assert (f(0, 0, 0, e) - f(0, 0, 0, -e)) / (2 * e) == pytest.approx(bu[1, 0], abs=1e-8)
    assert m.p2 == pytest.approx(3.0 - m.c_ref**2 / 3.0, rel=1e-14)  # Eq. (6)


def test_zero_order_hold_equals_scipy_integration_of_the_held_input():
    m = DesignModel(math.radians(39.0), H)
    a_c, bu_c, bw_c = m.continuous()
    a, bu, bw, _ = m.discrete()
    x0, v, w = np.array([0.03, -0.01, 0.05]), 0.07, -0.2
    sol = solve_ivp(lambda t, x: a_c @ x + (bu_c[:, 0] * v + bw_c[:, 0] * w), (0, H), x0, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(a @ x0 + bu[:, 0] * v + bw[:, 0] * w, sol.y[:, -1], atol=1e-12)


def test_uncertainty_bound_holds_on_random_points_of_the_region():
    m = DesignModel(math.radians(39.0), H)
    f = m.uncertainty_bound(*REGION)
    rng = np.random.default_rng(1)
    for _ in range(2000):
        d, w, mu, v = (rng.uniform(-r, r) for r in REGION)
        err = m.linearisation_error(d, w, mu, v)
        assert abs(err) <= f[0] * abs(d) + f[1] * abs(w) + f[2] * abs(mu) + f[3] * abs(v) + 1e-12


# --- H-infinity synthesis -------------------------------------------------------------------------------------
def _plant():
    m = DesignModel(math.radians(39.0), H)
    a, bu, bw, _ = m.discrete()
    c1 = np.array([[10.0, 0, 0], [0, 1.0, 0], [0, 0, 0.01], [0, 0, 0]])
    d12 = np.array([[0.0], [0.0], [0.0], [1.0]])
    return a, bw, bu, c1, np.zeros((4, 1)), d12


def test_hinf_gain_achieves_gamma_by_an_independent_norm_and_riccati():
    a, b1, b2, c1, d11, d12 = _plant()
    g_min = min_gamma(a, b1, b2, c1, d11, d12)
    assert g_min is not None
    res = hinf_state_feedback(a, b1, b2, c1, d11, d12, 1.2 * g_min)
    assert res is not None
    # the closed loop's H-infinity norm (slycot AB13DD) is below gamma, and close to the optimum
    norm = closed_loop_norm(a, b1, b2, c1, d11, d12, res.gain)
    assert g_min * 0.9 < norm < 1.2 * g_min
    assert np.max(np.abs(np.linalg.eigvals(a + b2 @ res.gain))) < 1.0
    # the same Riccati solution from scipy's DARE solver (a different algorithm), to 1e-8 relative
    b = np.hstack([b1, b2])
    r = np.diag([-(1.2 * g_min) ** 2, 1.0])
    x_sc = solve_discrete_are(a, b, c1.T @ c1, r)
    np.testing.assert_allclose(res.riccati, x_sc, rtol=1e-8, atol=1e-10)
    # just below the optimum no gain exists
    assert hinf_state_feedback(a, b1, b2, c1, d11, d12, 0.98 * g_min) is None


@pytest.mark.slow  # several seconds: `make test` only
def test_robust_design_is_certified_for_the_norm_bounded_uncertainty():
    law = RobustLaw(params(controller="robust"))
    d = law.design
    assert d.result.norm < d.result.gamma  # the scaled closed loop meets gamma: robust for every Delta_1 bound
    assert d.gamma_min < 2.0
    assert math.degrees(d.model.theta_r_rad) == pytest.approx(math.degrees(math.asin(2.95 * 0.8 / (3 * 1.25))),
                                                              abs=1e-9)
    # the equilibrium C_i of the held angle is below the guard for every density of the band
    assert d.model.c_ref < 2.95


# --- limits and the C_i guard ---------------------------------------------------------------------------------
def test_reel_rate_and_length_limits():
    lim = ReelLimits.from_params(params(controller_max_reel_rate_m_s=0.2, controller_min_length_m=500.0,
                                        controller_max_length_m=2000.0))
    assert lim.clip(5.0, 1500.0) == 0.2
    assert lim.clip(-5.0, 1500.0) == -0.2
    assert lim.clip(0.05, 1500.0) == 0.05
    for bad in (math.nan, math.inf, -math.inf):
        assert lim.clip(bad, 1500.0) == 0.0
    # near the top: the step (of the longest duration) ends exactly at the limit, never beyond
    u = lim.clip(0.2, 1999.0)
    assert 0 < u < 0.2 and 1999.0 + u * lim.dt_s == pytest.approx(2000.0, abs=1e-9)
    assert lim.clip(0.2, 2000.0) == 0.0


def test_c_guard_never_shortens_into_c_ge_3():
    p = params(controller_min_length_m=100.0)
    lim = ReelLimits.from_params(p)
    cfg = TetherConfig.from_params(p)
    guard = lim.guard_length_m()
    # the guard length is where C_i (physics.drag_parameter, Eq. 2) at the band's densest air is the cap
    c = drag_parameter(cfg.drag_coefficient * cfg.area_m2 / (cfg.mass_kg * guard), 1.25e-9, cfg.orbit_radius_m)
    assert c == pytest.approx(2.95, rel=1e-12)
    for length in (guard + 50.0, guard + 1.0, guard, guard - 10.0):
        u = lim.clip(-0.2, length)
        end = length + u * lim.dt_s
        assert end >= min(length, guard) - 1e-9  # never shortens below the guard
        assert lim.drag_parameter(1.25e-9, max(end, length if u >= 0 else end)) < 3.0
    # below the guard the reel deploys, whatever the law asks
    assert lim.clip(-0.2, guard - 10.0) > 0
    # a denser estimate than the band raises the guard
    assert lim.guard_length_m(2e-9) > guard


@pytest.mark.slow  # several seconds: `make test` only
@pytest.mark.slow
def test_closed_loop_respects_the_guard_when_the_law_pulls_in():
    # theta_r = 60 deg asks for 941 m at night: the guard stops the retrieval where C_i(rho_max) = 2.95 (996 m)
    res, _ = run_case("robust", {"orbits": 3.0, "controller_theta_ref_deg": 60.0})
    lim = ReelLimits.from_params(params())
    assert res.length_m.min() == pytest.approx(lim.guard_length_m(), abs=0.2)  # reached, not passed
    assert res.length_m.min() >= lim.guard_length_m() - 1e-6
    assert np.max(lim.drag_parameter(1.25e-9, res.length_m)) <= 2.95 + 1e-9
    assert np.max(np.abs(res.length_rate_m_s)) <= 0.2 + 1e-12


def test_bad_controller_parameters_are_one_line_errors():
    with pytest.raises(ParameterError, match="controller_min_length_m"):
        ReelLimits.from_params(params(controller_min_length_m=3000.0, controller_max_length_m=2000.0))
    with pytest.raises(ParameterError, match="controller"):
        make_controller("pid", params())
    with pytest.raises(ParameterError, match="controller_max_drag_parameter"):
        params(controller_max_drag_parameter=3.0)
    with pytest.raises(ParameterError, match="controller_theta_ref_deg"):
        RobustLaw(params(controller_theta_ref_deg=85.0))


def test_density_estimator_recovers_the_density_of_every_step():
    sim_p = params(orbits=2.0)
    res, _ = run_case("robust", {"orbits": 2.0})
    cfg = TetherConfig.from_params(sim_p)
    k_rho = drag_parameter(cfg.drag_coefficient * cfg.area_m2 / cfg.mass_kg, 1.0, cfg.orbit_radius_m)
    est = DensityEstimator(k_rho, cfg.omega_rad_s)
    law = make_controller("robust", sim_p)
    errs = []
    for i in range(res.psi.size - 1):
        e = est.update(res.psi[i], res.theta[i], res.theta_prime[i], res.length_m[i])
        est.hold(res.length_rate_m_s[i + 1])  # the rate held over step i
        if e is not None:
            true = 1.1177e-9 if law.is_day(res.psi[i - 1]) else 1.04e-9
            errs.append(abs(e / true - 1))
    assert max(errs) < 2e-3
    assert np.median(errs) < 2e-4


# --- closed-loop bounds on the library's integrator -----------------------------------------------------------
@pytest.mark.slow
def test_paper_fig4_robust_bounds_over_100_orbits():
    open_res, open_m = run_case("none", {"orbits": 100.0})
    assert open_res.crossings[0].orbit == pytest.approx(8.5806, abs=1e-4)  # the paper case is unchanged
    assert open_m["pp_deg"] > 100.0
    res, m = run_case("robust", {"orbits": 100.0})
    assert m["crossings"] == 0 and res.slack_events == []
    assert m["pp_deg"] < 5.0  # measured 0.26 deg
    assert m["max_after_deg"] < 75.0
    assert m["max_deg"] < 75.0
    assert m["peak_rate_m_s"] <= 0.2 + 1e-12
    assert res.orbit[-1] == pytest.approx(100.0, abs=1e-9)


def test_paper_fig4_rupp_keeps_it_bounded_but_not_within_5_deg():
    res, m = run_case("rupp", {"orbits": 30.0})
    assert m["crossings"] == 0
    assert m["peak_rate_m_s"] <= 0.2 + 1e-12
    assert 5.0 < m["pp_deg"] < 8.0  # the day/night step of theta_0 (6.6 deg) stays: the length is held


# Reduced uncertainty set: the corners of the band (the largest day/night steps) and the worst history; the
# control bounds, measured as in the Monte Carlo (docs/control.md).
# (0.85625e-9, 1.25e-9): a dense pair whose schedule lies on the edge of (P1)'s band (found by `--grid 9`;
# SCHEDULE_BAND keeps the band inside the region, so the schedule is kept rather than
# falling back to the (H3) law, 5.22 deg)
@pytest.mark.parametrize("day,night", [(0.8e-9, 0.8e-9), (1.25e-9, 1.25e-9), (0.8e-9, 1.25e-9), (1.25e-9, 0.8e-9),
                                       (0.85625e-9, 1.25e-9)])
def test_band_corners_robust_within_the_bounds(day, night):
    res, m = run_case("robust", {"orbits": 12.0, "rho_day_kg_m3": day, "rho_night_kg_m3": night})
    assert m["crossings"] == 0
    assert m["peak_rate_m_s"] <= 0.2 + 1e-12
    assert m["max_after_deg"] < 75.0
    assert m["pp_deg"] < (0.5 if day == night else 5.0)  # measured 0.0 / 0.0 / 4.5 / 2.5 / 1.5 deg
    lim = ReelLimits.from_params(params())
    assert np.max(lim.drag_parameter(1.25e-9, res.length_m)) <= 2.95 + 1e-9  # the C_i guard holds throughout


# --- the periodic schedule (P1) -------------------------------------------------------------------------------
def _corner_schedule(day=0.8e-9, night=1.25e-9, rate=0.2):
    cfg = TetherConfig.from_params(params())
    k_rho = float(drag_parameter(cfg.drag_coefficient * cfg.area_m2 / cfg.mass_kg, 1.0, cfg.orbit_radius_m))
    return cfg, k_rho, schedule_floor(day, night, {"controller_max_reel_rate_m_s": rate})


@pytest.mark.slow
def test_periodic_schedule_of_the_corner_is_periodic_feasible_and_within_5_deg():
    cfg, k_rho, sched = _corner_schedule()
    assert sched is not None
    assert sched.pp_deg < 5.0  # measured 3.60 deg
    assert sched.residual < 1e-8
    assert np.max(np.abs(sched.u_m_s)) <= 0.2 + 1e-15
    length = np.exp(sched.x[:, 2])
    assert length.min() >= 996.0 * (1 - 1e-9) and length.max() <= 3000.0
    # independent: integrate (C1) with the held rates by scipy (DOP853, rtol 1e-11) over the orbit; the
    # schedule's RK4 step maps agree to 1e-8 at every step end, and the orbit closes on itself
    y = sched.x[0].copy()
    for k in range(sched.u_m_s.size):
        u, c_l = sched.u_m_s[k], k_rho * sched.rho_kg_m3[0 if k < sched.n_day else 1]

        def f(_psi, z, u=u, c_l=c_l):
            length_k = math.exp(z[2])
            lam = u / (cfg.omega_rad_s * length_k)
            return [z[1], rhs(z[0], z[1], c_l / length_k, lam), lam]

        y = solve_ivp(f, (0.0, sched.h_rad[k]), y, method="DOP853", rtol=1e-11, atol=1e-13).y[:, -1]
        assert np.max(np.abs(y - sched.x[k + 1])) < 1e-8
    assert np.max(np.abs(y - sched.x[0])) < 1e-7


def _law_run(orbits, **kw):
    p = params(orbits=orbits, controller="robust", **kw)
    sim = Simulation(p)
    law = make_controller("robust", sim.params)
    return sim.run(controller=law), law


def test_schedule_is_solved_once_for_a_constant_pair_and_never_for_a_small_step_or_a_varying_density():
    _, law = _law_run(4.0, rho_day_kg_m3=0.8e-9, rho_night_kg_m3=1.25e-9)
    assert law.schedule is not None and law.schedule_solves == 1  # at the first night, then tracked
    assert max(law.rho_spread.values()) < 1e-2
    _, law = _law_run(4.0)  # paper_fig4: a 7.5 % step, the (H3) law alone
    assert law.schedule is None and law.schedule_solves == 0
    _, law = _law_run(3.0, density_model="nrlmsis_track")  # ~20 % within an arc: not two-level
    assert law.schedule is None and law.schedule_solves == 0
    assert max(law.rho_spread.values()) > 0.05
    _, law = _law_run(3.0, rho_day_kg_m3=0.8e-9, rho_night_kg_m3=1.25e-9, controller_periodic=False)
    assert law.schedule is None and law.schedule_solves == 0


def test_periodic_schedule_with_impossible_or_far_limits():
    cfg = TetherConfig.from_params(params())
    k_rho = float(drag_parameter(cfg.drag_coefficient * cfg.area_m2 / cfg.mass_kg, 1.0, cfg.orbit_radius_m))
    psi1 = cfg.shadow[0]
    args = (k_rho, cfg.omega_rad_s, 0.8e-9, 1.25e-9, 2 * psi1, 2 * math.pi - 2 * psi1, H, 0.2)
    assert periodic_optimum(*args, 2000.0, 1500.0, math.radians(39.0)) is None  # no length fits both limits
    # theta_guess's equilibrium length (~1245 m) far below a 2000 m minimum: the start is clamped to the limits
    # (it raised in HiGHS's bounds before), and a result is a schedule within them or None, never a violation
    far = periodic_optimum(*args, 2000.0, 3000.0, math.radians(39.0), max_iter=40)
    assert far is None or (far.residual < 1e-3 and np.exp(far.x[:, 2]).min() >= 2000.0 * (1 - 1e-9))
    unconverged = periodic_optimum(*args, 996.0, 3000.0, math.radians(39.0), max_iter=1)
    assert unconverged is None  # one iteration from the equilibrium is not periodic


def test_periodic_schedule_needs_the_whole_rate():
    # the same search with 10 % less rate does not reach 5 deg at the corner (docs/control.md: 7.4 deg at 0.18 m/s,
    # or no schedule inside the region)
    _, _, sched = _corner_schedule(rate=0.18)
    assert sched is None or sched.pp_deg > 5.0


@pytest.mark.slow  # two 8-orbit closed loops: `make test` only
def test_worst_history_robust_no_worse_than_classical():
    _, rob = run_case("robust", {"orbits": 8.0}, history=WORST_HISTORY)
    _, cls = run_case("rupp", {"orbits": 8.0}, history=WORST_HISTORY)
    assert rob["crossings"] == 0
    assert rob["max_after_deg"] < 75.0
    assert rob["pp_deg"] < cls["pp_deg"]  # measured 28.0 vs 40.0 deg
    assert rob["max_after_deg"] < cls["max_after_deg"]


def test_density_history_model_switches_per_orbit():
    psi1 = TetherConfig.from_params(RunConfig.from_mapping({})).shadow[0]
    m = DensityHistory(psi1, [[1.0, 2.0], [3.0, 4.0]])
    assert m.density(-psi1 + 0.1) == 1.0 and m.density(psi1 + 0.1) == 2.0
    assert m.density(2 * math.pi - psi1 + 0.1) == 3.0 and m.density(2 * math.pi + psi1 + 0.1) == 4.0
    assert m.density(40.0) == 4.0  # past the history the last pair holds
    assert band_pairs(3).shape == (11, 2)


@pytest.mark.slow  # several seconds: `make test` only
# --- CLI ------------------------------------------------------------------------------------------------------
@pytest.mark.subprocess
def test_cli_simulate_controller_robust_json_and_csv(tmp_path):
    out = tmp_path / "run.csv"
    proc = subprocess.run([sys.executable, "-m", "tether_sim.cli.main", "simulate", "--controller", "robust",
                           "--orbits", "6", "--json", "--csv", str(out)], capture_output=True, text=True,
                          timeout=120, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(proc.stdout)
    assert rep["first_crossing"] is None
    assert rep["controller"]["name"] == "robust" and rep["controller"]["pp_deg"] < 5.0
    header = out.read_text().splitlines()[0].split(",")
    assert "length_m" in header and "length_rate_m_s" in header
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert np.max(np.abs(data[:, header.index("length_rate_m_s")])) <= 0.2 + 1e-12
    bad = subprocess.run([sys.executable, "-m", "tether_sim.cli.main", "simulate", "--controller", "pid"],
                         capture_output=True, text=True, timeout=60, cwd=REPO)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "controller" in bad.stderr
