"""The periodic schedule (P1) through a lagging reel (control/periodic.py, ``reel=``): its commands, played through
the reel model (R1) of core/reel.py, give the schedule's rates and close the orbit; an ideal reel's schedule is
the one of the rates themselves, and the robust law never plans through a reel.

The orbit is closed by scipy's DOP853 on (C1) with the reel's mean rates (rtol 1e-11), independent of (P1)'s RK4
step maps; the reel's rates come from a fresh :class:`ReelActuator` played step after step with its own carry-over.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tether_sim.config.scenario import load_scenario
from tether_sim.control.adaptive import AdaptiveLaw
from tether_sim.control.entry import MAX_END_RESIDUAL, entry_plan
from tether_sim.control.model import rhs
from tether_sim.control.periodic import PeriodicOrbit, _jacobians, periodic_optimum, step_state
from tether_sim.control.robust import RobustLaw
from tether_sim.control.tracking import periodic_lqr
from tether_sim.core.reel import ReelActuator
from tether_sim.core.simulation import Simulation

REEL = {k: v for k, v in load_scenario("realistic").items() if k.startswith("reel_")}
DAY, NIGHT = 0.95e-9, 1.15e-9  # a step of ln 1.21: (P1) is tracked, and it converges in a few SLP iterations


def _laws(**kw):
    p = Simulation(load_scenario("paper_fig4", {"controller": "adaptive", **kw})).params
    ada = AdaptiveLaw(p)
    return ada, RobustLaw(p), ada._arcs(ada.psi_start + 0.5 * ada.step_rad)


def _through_reel(sched: PeriodicOrbit, reel: ReelActuator, omega: float) -> np.ndarray:
    """The mean rate of every step of the schedule's commands through ``reel``, from a periodic carry-over."""
    cmd = sched.feedforward_m_s
    reel.reset(float(cmd[-1]))
    reel.apply(float(cmd[-1]), float(sched.h_rad[-1]) / omega)
    return np.array([reel.apply(float(c), float(h) / omega) for c, h in zip(cmd, sched.h_rad)])


def _orbit_end(sched: PeriodicOrbit, rates: np.ndarray, k_rho: float, omega: float) -> np.ndarray:
    """(C1) over the orbit from the schedule's start with the held ``rates`` (DOP853)."""
    y = sched.x[0].copy()
    for k in range(rates.size):
        u, c_l = rates[k], k_rho * sched.rho_kg_m3[0 if k < sched.n_day else 1]

        def f(_psi, z, u=u, c_l=c_l):
            length = math.exp(z[2])
            lam = u / (omega * length)
            return [z[1], rhs(z[0], z[1], c_l / length, lam), lam]

        y = solve_ivp(f, (0.0, sched.h_rad[k]), y, method="DOP853", rtol=1e-11, atol=1e-13).y[:, -1]
    return y


def test_an_ideal_reel_plans_the_rates_themselves():
    ada, rob, arcs = _laws()
    assert ada.schedule_reel() is None  # the library's reel follows the command exactly
    lim = ada.limits
    args = (ada.k_rho, ada.omega, DAY, NIGHT, arcs[2], arcs[3], ada.step_rad, lim.max_rate_m_s,
            lim.guard_length_m(), lim.max_length_m, ada.theta_r)
    plain = periodic_optimum(*args)
    ideal = periodic_optimum(*args, reel=ReelActuator())
    assert plain is not None and ideal is not None
    assert np.array_equal(plain.x, ideal.x) and np.array_equal(plain.u_m_s, ideal.u_m_s)
    assert ideal.command_m_s is None and ideal.feedforward_m_s is ideal.u_m_s
    _, rob_real, _ = _laws(**REEL)
    assert rob_real.schedule_reel() is None  # the robust law tracks the rates whatever the reel


@pytest.mark.slow  # three (P1) solves and an orbit of DOP853: ~5 s unloaded, ~40 s at load 10
def test_a_lagging_reel_schedule_closes_through_the_reel_and_the_ideal_one_does_not():
    ada, rob, arcs = _laws(**REEL)
    reel = ada.schedule_reel()
    assert reel is not None and reel.tau_s == REEL["reel_lag_s"]
    lagged = ada.solve_schedule(DAY, NIGHT, arcs[2], arcs[3])
    ideal = rob.solve_schedule(DAY, NIGHT, arcs[2], arcs[3])
    assert lagged is not None and ideal is not None and lagged.command_m_s is not None
    assert np.max(np.abs(lagged.command_m_s)) <= ada.limits.max_rate_m_s + 1e-15
    rates = _through_reel(lagged, ReelActuator.from_params(ada.params), ada.omega)
    # (P1) takes a step's start rate as the last command: the reel reaches it to ~1e-8 m/s within a step
    assert np.max(np.abs(rates - lagged.u_m_s)) < 1e-6
    assert np.abs(_orbit_end(lagged, rates, ada.k_rho, ada.omega) - lagged.x[0]).sum() < 1e-6
    # the ideal reel's schedule loses the travel of its reversals in the real reel and leaves its orbit
    lost = _through_reel(ideal, ReelActuator.from_params(ada.params), ada.omega)
    assert np.max(np.abs(lost - ideal.u_m_s)) > 0.01
    gap = np.abs(_orbit_end(ideal, lost, ada.k_rho, ada.omega) - ideal.x[0]).sum()
    assert gap > 1e-4  # 3.7e-3 on the band's corner



@functools.lru_cache(maxsize=1)
def _schedule() -> tuple[AdaptiveLaw, PeriodicOrbit]:
    """The ideal reel's (P1) schedule of DAY/NIGHT for the adaptive law (solved once for this module's tests)."""
    ada, _, arcs = _laws()
    sched = ada.solve_schedule(DAY, NIGHT, arcs[2], arcs[3])
    assert sched is not None
    return ada, sched


def _c1_end(x0: np.ndarray, rates: np.ndarray, c_l: np.ndarray, h: np.ndarray, omega: float) -> np.ndarray:
    """(C1) from ``x0`` with each step's rate held (DOP853, rtol 1e-11): independent of the RK4 step maps."""
    y = np.asarray(x0, float)
    for u, cl, hh in zip(rates, c_l, h):
        def f(_psi, z, u=u, cl=cl):
            length = math.exp(z[2])
            lam = u / (omega * length)
            return [z[1], rhs(z[0], z[1], cl / length, lam), lam]

        y = solve_ivp(f, (0.0, hh), y, method="DOP853", rtol=1e-11, atol=1e-13).y[:, -1]
    return y


def test_step_state_is_one_step_of_c1():
    ada, sched = _schedule()
    x0, u, h = sched.x[5], float(sched.u_m_s[5]), float(sched.h_rad[5])
    c_l = ada.k_rho * DAY
    got = step_state((float(x0[0]), float(x0[1]), float(x0[2])), u, c_l, h, ada.omega)
    ref = _c1_end(x0, np.array([u]), np.array([c_l]), np.array([h]), ada.omega)
    assert np.max(np.abs(np.array(got) - ref)) < 1e-9  # RK4 with 4 substeps of a 2 deg step: ~1e-11


def test_entry_plan_ends_on_the_periodic_orbit():
    ada, sched = _schedule()
    j0 = sched.n_day + 10  # in the night arc, off the schedule by 0.5 deg, 0.02 in theta' and 0.5 % of length
    x0 = sched.x[j0] + np.array([math.radians(0.5), 0.02, 0.005])
    lim = ada.limits
    plan = entry_plan(sched, (float(x0[0]), float(x0[1]), float(x0[2])), j0, 1.0, ada.k_rho, ada.omega,
                      lim.max_rate_m_s, lim.guard_length_m(), lim.max_length_m)
    assert plan is not None and plan.residual <= MAX_END_RESIDUAL
    n = sched.u_m_s.size
    assert plan.u_m_s.size == 2 * n and np.array_equal(plan.phase, (j0 + np.arange(2 * n)) % n)
    assert np.max(np.abs(plan.u_m_s)) <= lim.max_rate_m_s + 1e-15
    assert plan.step(plan.psi_rad[3]) == 3 and plan.step(plan.psi_rad[-1]) is None
    # played by scipy from the same start, the plan's rates end on the schedule's state at the same phase
    end = _c1_end(x0, plan.u_m_s, plan.c_l, plan.h_rad, ada.omega)
    assert np.abs(end - sched.x[j0]).sum() < 2 * MAX_END_RESIDUAL
    # and the first orbit's angle leaves the schedule's range less than the start's offset suggests
    assert np.degrees(plan.excursion_rad) < 0.5 * n


def test_the_periodic_lqr_damps_the_deviation_the_free_orbit_keeps():
    ada, _, arcs = _laws()
    day, night = 0.8e-9, 1.25e-9  # the band's corner: (P1) needs the full rate for much of the orbit
    sched = ada.solve_schedule(day, night, arcs[2], arcs[3])
    assert sched is not None
    gains, ps = periodic_lqr(sched, ada.k_rho, ada.omega, ada.limits.max_rate_m_s)
    n = sched.u_m_s.size
    assert gains.shape == (n, 3) and ps.shape == (n, 3, 3)
    saturated = np.abs(sched.feedforward_m_s) >= 0.999999 * ada.limits.max_rate_m_s
    assert saturated.any() and not np.any(gains[saturated])  # no authority counted on at the limit
    rho = np.where(np.arange(n) < sched.n_day, day, night)
    a_k, b_k = _jacobians(sched.x, sched.u_m_s, ada.k_rho * rho, sched.h_rad, ada.omega)
    free, closed = np.eye(3), np.eye(3)
    for k in range(n):
        free = a_k[k] @ free
        closed = (a_k[k] - np.outer(b_k[k], gains[k])) @ closed
    # the libration about the schedule is undamped to first order; the LQR's orbit map contracts
    assert np.max(np.abs(np.linalg.eigvals(free))) > 0.99
    assert np.max(np.abs(np.linalg.eigvals(closed))) < 0.9
