"""The adaptive Taylor kernel of the in-plane rigid tether with its mass and drag and the drag at the
subsatellite's altitude (core/integrators/rigid_tether_taylor.py), the library run on it and the Stepper taking
the very same steps (lockstep: equal to the bit).

Checked against scipy's DOP853 at rtol 1e-13 on Eq. (1') of core/tether.py written out here (theta, theta', l;
tether.moment for F1; the integration restarted at every crossing of the horizontal, where |cos theta| has its
kink): theta within 1e-11 rad over 3 orbits, the crossings within 1e-10 rad.  Against the library's RK8 path:
within 1e-12 rad up to the first crossing; after a crossing with tether drag the fixed-step RK8 integrates
across the kink of |cos theta| and strays from the reference by up to ~2e-8 rad, the Taylor steps (cut at the
crossing) stay within 1e-11.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tether_sim.core import tether as tt
from tether_sim.core.integrators import extended_taylor
from tether_sim.core.integrators import f1_radau_tableau as radau
from tether_sim.core.integrators import rigid_tether_taylor as rtt
from tether_sim.core.results import Crossing
from tether_sim.core.simulation import Simulation

_LAM, _ = tt.DYNEEMA[1.0e-3]
_MM1 = {"tether_diameter_m": 1.0e-3, "tether_linear_density_kg_m": _LAM, "tether_drag_coefficient": 2.2}
CASES: dict[str, dict[str, Any]] = {
    "mass": {"tether_linear_density_kg_m": 5e-4},
    "drag": {"tether_diameter_m": 1e-3},
    "subsatellite": {"drag_altitude": "subsatellite"},
    "all": {**_MM1, "drag_altitude": "subsatellite"},
    "deploy": {**_MM1, "drag_altitude": "subsatellite", "length_rate_m_s": 0.05, "length_max_m": 3000.0},
    "retrieve_exp": {**_MM1, "drag_altitude": "subsatellite", "length_rate_m_s": -0.05,
                     "length_law": "exponential", "length_min_m": 300.0},
}


def _rhs(_t: float, y: np.ndarray, la: float, lb: float, d0: float, wy: float, kap: float, dt: float,
         mu: float) -> list[float]:
    """Eq. (1') with l' = la + lb l: I'/I of a tether paid out at the main body, E_s, 2 F1 |cos| cos."""
    th, w, ln = y
    ld = la + lb * ln
    c, s = math.cos(th), math.sin(th)
    k_i = 1.0 + mu * ln / 3.0
    half_ii = ld / ln * (1.0 + mu * ln / 2.0) / k_i
    x = kap * ln * c
    drag = d0 * abs(wy) * wy * math.exp(x) * c / ln + dt * abs(wy) * wy * abs(c) * c * tt.moment(1, x)
    return [w, -2.0 * half_ii * (1.0 + w) - 3.0 * s * c + drag / k_i, ld]


def _horizontal(_t: float, y: np.ndarray, *_a: float) -> float:
    return math.cos(y[0])


def _scipy_run(sim: Simulation) -> tuple[np.ndarray, np.ndarray]:
    """(theta at every sample, crossing Psi) by DOP853 arc by arc, restarted at every crossing."""
    pa, pb, qs, y0 = sim.extended_schedule()
    first = np.flatnonzero(sim._arc_first_steps).tolist() + [pa.size]
    theta = [y0[0]]
    crossings: list[float] = []
    y = y0[[0, 1, 4]].copy()
    for s, j in zip(first[:-1], first[1:]):
        q = qs[s]
        args = (q[0], q[1], q[2], q[3], q[7], q[8], q[9])
        t0, grid = pa[s], pb[s:j]
        direction = 0.0
        while True:
            ev = _horizontal
            ev.terminal, ev.direction = True, direction  # type: ignore[attr-defined]
            sol = solve_ivp(_rhs, (t0, pb[j - 1]), y, method="DOP853", rtol=1e-13, atol=1e-15, args=args,
                            events=ev, dense_output=True)
            stop = sol.t_events[0][0] if sol.status == 1 else math.inf
            theta += [sol.sol(p)[0] for p in grid[(grid >= t0) & (grid < stop)]]
            if sol.status != 1:
                y = sol.y[:, -1]
                break
            crossings.append(stop)
            y, t0 = sol.y_events[0][0], stop
            direction = math.copysign(1.0, math.sin(y[0]) * y[1])  # the next crossing turns cos back
    return np.array(theta), np.array(crossings)


def _lockstep(sim: Simulation) -> tuple[Any, np.ndarray, list[float], float]:
    res = sim.run()
    st = sim.stepper()
    rows = [st._row()]
    psis: list[float] = []
    while not st.done:
        a, b = st.peek()
        psis += [e.psi_rad for e in st.advance(sim.model.step_density(a, b)) if isinstance(e, Crossing)]
        rows.append(st._row())
    return res, np.array(rows), psis, st.max_abs_theta


@pytest.mark.parametrize("name", list(CASES))
def test_against_scipy_rk8_and_the_stepper(name: str) -> None:
    sim = Simulation.from_scenario("paper_fig4", orbits=3.0, **CASES[name])
    assert sim.taylor_kernel is rtt and sim.extended_taylor
    res, rows, psis, max_abs = _lockstep(sim)
    # the Stepper (the ROS simulator's lockstep path) equals the library run to the bit
    for col, arr in ((1, res.theta), (2, res.theta_prime), (5, res.length_m), (7, res.tension_n)):
        assert np.array_equal(rows[:, col], arr), col
    assert psis == [c.psi_rad for c in res.crossings] and max_abs == res.max_abs_theta
    assert np.all(res.phi == 0.0)
    ref_theta, ref_x = _scipy_run(sim)
    assert np.max(np.abs(res.theta - ref_theta)) < 1e-11
    x = np.array([c.psi_rad for c in res.crossings])
    assert x.size == ref_x.size and (x.size == 0 or np.max(np.abs(x - ref_x)) < 1e-10)
    rk8 = Simulation.from_scenario("paper_fig4", orbits=3.0, **CASES[name])
    rk8.extended_taylor = False
    rr = rk8.run()
    k = np.searchsorted(res.psi, x[0]) if x.size else res.psi.size
    assert np.max(np.abs(res.theta[:k] - rr.theta[:k])) < 1e-12
    assert np.max(np.abs(rr.theta - res.theta)) < 1e-7
    assert np.max(np.abs(res.length_m - rr.length_m) / rr.length_m) < 1e-13
    xr = np.array([c.psi_rad for c in rr.crossings])
    assert xr.size == x.size and (x.size == 0 or np.max(np.abs(xr - x)) < 1e-7)


def test_the_f1_rules_and_their_bounds() -> None:
    """ALPHA + BETA X + W_END exp(X) + sum w_i exp(u_i X) within 1e-15 of tether.moment's F1(X) (both rounded;
    the rule is within 4e-16 of the exact F1) up to each rule's bound (nodes_for), X of both signs; the rules
    exact for the moments int u u^m du = 1 / (m + 2), m <= 2 J + 2."""
    for x in np.concatenate([np.linspace(-rtt.X_MAX, rtt.X_MAX, 56), [1e-9, -1e-9]]):
        nj = rtt.nodes_for(abs(float(x)))
        assert radau.FREE_MIN <= nj <= rtt.NODES_MAX
        r = nj - radau.FREE_MIN
        u, w = radau.NODES[r, :nj], radau.WEIGHTS[r, :nj]
        rule = radau.ALPHA[r] + radau.BETA[r] * x + radau.W_END[r] * math.exp(x) + float(np.sum(w * np.exp(u * x)))
        exact = tt.moment(1, float(x))
        assert abs(rule - exact) < 1e-15 * exact, x
        for m in range(2 * nj + 3):
            mom = radau.W_END[r] + float(np.sum(w * u**m)) + (radau.ALPHA[r] if m == 0 else 0.0)
            mom += radau.BETA[r] if m == 1 else 0.0
            assert abs(mom - 1.0 / (m + 2)) < 1e-15, (nj, m)
    assert rtt.nodes_for(0.0) == -1


def test_dispatch_of_the_kernels() -> None:
    """In the plane with a tether term and densities constant on the arcs (two-level, NRLMSIS day and night):
    this kernel; the paper's drag: extended_taylor; out of the plane, a smooth blend, NRLMSIS along the track
    (a density per step), a 36-40 km tether at H = 22 km (|X| > X_MAX): RK8; the defaults: the paper's Taylor
    kernel, not the extended model."""
    assert not Simulation.from_scenario("paper_fig4").extended
    assert Simulation.from_scenario("deploy_160km", orbits=0.2).taylor_kernel is extended_taylor
    base = {"orbits": 0.2, **CASES["all"]}
    assert Simulation.from_scenario("paper_fig4", **base).taylor_kernel is rtt
    assert Simulation.from_scenario("paper_fig4", density_model="nrlmsis", **base).taylor_kernel is rtt
    for kw in ({"initial_phi_deg": 5.0}, {"initial_phi_rate_rad_s": 1e-4}, {"density_model": "smooth"},
               {"density_model": "nrlmsis_track"}, {"tether_length_m": 36e3, "length_max_m": 40e3}):
        sim = Simulation.from_scenario("paper_fig4", **{**base, **kw})
        assert sim.taylor_kernel is None and not sim.extended_taylor, kw


def test_a_state_set_out_of_the_plane_takes_rk8_steps() -> None:
    """The Stepper leaves this in-plane kernel for the RK8 steps when phi is set from outside."""
    sim = Simulation.from_scenario("paper_fig4", orbits=0.1, **CASES["all"])
    st = sim.stepper()
    a, b = st.peek()
    st.advance(sim.model.step_density(a, b))
    st.phi = 0.01
    while not st.done:
        a, b = st.peek()
        st.advance(sim.model.step_density(a, b))
    assert st._et_rk8 and st.phi != 0.0


def test_a_slack_tether_with_mass_falls_back_to_rk8_on_both_paths() -> None:
    """A tether with mass swung to slack (test_slack's start): the Taylor steps stop before the step whose
    sample has T <= 0, RK8 locates the event there, and the Stepper gives the same bits and event."""
    omega = Simulation.from_scenario("paper_fig4").config.omega_rad_s
    swing = {"orbits": 0.2, "tether_linear_density_kg_m": 0.005, "initial_theta_deg": 0.0,
             "initial_theta_rate_rad_s": -2.0 * omega}
    sim = Simulation.from_scenario("paper_fig4", **swing)
    assert sim.taylor_kernel is rtt
    res = sim.run()
    assert len(res.slack_events) == 1 and res.tension_n[-1] <= 0.0 and np.all(res.tension_n[:-1] > 0.0)
    st = sim.stepper()
    rows = [st._row()]
    while not st.done:
        a, b = st.peek()
        st.advance(sim.model.step_density(a, b))
        rows.append(st._row())
    arr = np.array(rows)
    assert st.slack is not None and st.slack.psi_rad == res.slack_events[0].psi_rad
    assert np.array_equal(arr[:, 1], res.theta) and np.array_equal(arr[:, 0], res.psi)
    rk8 = Simulation.from_scenario("paper_fig4", **swing)
    rk8.extended_taylor = False
    assert abs(rk8.run().slack_events[0].psi_rad - res.slack_events[0].psi_rad) < 1e-11
