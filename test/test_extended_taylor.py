"""The adaptive Taylor kernel of the extended model (core/integrators/extended_taylor.py), the library run on it
and the Stepper taking the very same steps (lockstep: equal to the bit).

Checked against the library's RK8 path on the benchmark's extended run (tolerance 1e-11 rad: the two
integrators agree to ~3e-13 there) and against scipy's DOP853 at rtol 1e-13 on equations written out here
(E1, E2, l' = la + lb l with the paper's drag; tolerance 1e-10 rad), over arcs with a reel rate, an exponential
law and a wind of 0.93 R omega.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from tether_sim.core.integrators import extended as dynamics
from tether_sim.core.integrators import extended_taylor
from tether_sim.core.results import Crossing, SimResult, SlackEvent
from tether_sim.core.simulation import Simulation


def _run(y0: np.ndarray, pa: np.ndarray, pb: np.ndarray, qs: np.ndarray
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool, float]:
    out_y = np.empty((pa.size + 1, dynamics.NSTATE))
    out_t = np.empty(pa.size + 1)
    xs = [np.empty(32) for _ in range(3)]
    nx, taut, mx = extended_taylor.run(y0, pa, pb, qs, out_y, out_t, *xs)
    return out_y, out_t, xs[0][:nx].copy(), taut, mx


def test_equals_the_rk8_run_of_the_extended_model() -> None:
    """paper_fig4 with phi0 = 5 deg and a 1 cm/s deployment: every sample, T, crossing and max |theta|."""
    sim = Simulation.from_scenario("paper_fig4", initial_phi_deg=5.0, length_rate_m_s=0.01)
    assert sim.extended_taylor
    sim.extended_taylor = False  # the RK8 steps
    res = sim.run()
    pa, pb, qs, y0 = sim.extended_schedule()
    assert extended_taylor.supported(qs)
    out_y, out_t, x, taut, mx = _run(y0, pa, pb, qs)
    assert taut
    assert np.max(np.abs(out_y[:, 0] - res.theta)) < 1e-11
    assert np.max(np.abs(out_y[:, 2] - res.phi)) < 1e-11
    assert np.max(np.abs(out_y[:, 4] - res.length_m) / res.length_m) < 1e-12
    tension = out_t * sim.config.tension_scale_n_per_m
    assert np.max(np.abs(tension - res.tension_n) / np.abs(res.tension_n)) < 1e-9
    rk8 = np.array([c.psi_rad for c in res.crossings])
    assert x.size == rk8.size >= 1 and np.max(np.abs(x - rk8)) < 1e-11
    assert abs(mx - res.max_abs_theta) < 1e-11


def _rhs(_t: float, y: np.ndarray, la: float, lb: float, d0: float, wy: float) -> list[float]:
    th, w, ph, v, ln = y
    ld = la + lb * ln
    f = d0 * abs(wy) * wy
    wdd = (-2.0 * (ld / ln - math.tan(ph) * v) * (1.0 + w) - 3.0 * math.sin(th) * math.cos(th)
           + f * math.cos(th) / (ln * math.cos(ph)))
    vdd = (-2.0 * ld / ln * v - ((1.0 + w) ** 2 + 3.0 * math.cos(th) ** 2) * math.sin(ph) * math.cos(ph)
           - f * math.sin(ph) * math.sin(th) / ln)
    return [w, wdd, v, vdd, ld]


def _horizontal(_t: float, y: np.ndarray, *_args: float) -> float:
    return math.cos(y[0])


def test_against_scipy_on_a_reel_rate_an_exponential_law_and_a_wind() -> None:
    arcs = [(0.0, 2.0, 0.0, 0.002, 1500.0), (2.0, 4.5, -0.8, 0.0, 1700.0), (4.5, 7.0, 0.0, 0.0, 1500.0)]
    step = 0.05
    pa_l, pb_l, rows = [], [], []
    for a, b, la, lb, d0 in arcs:
        m = int(round((b - a) / step))
        edges = np.linspace(a, b, m + 1)
        for p, q in zip(edges[:-1], edges[1:]):
            pa_l.append(p)
            pb_l.append(q)
            rows.append(dynamics.make_q(la, lb, d0, wy=0.93, psi_a=p))
    pa, pb, qs = np.array(pa_l), np.array(pb_l), np.array(rows)
    y0 = np.array([1.45, 0.6, 0.2, -0.05, 1000.0])
    out_y, _, x, taut, _ = _run(y0, pa, pb, qs)
    assert taut
    y = y0.copy()
    ref = [y0]
    ref_x: list[float] = []
    for a, b, la, lb, d0 in arcs:
        t_eval = pb[(pb > a + 1e-12) & (pb <= b + 1e-12)]
        sol = solve_ivp(_rhs, (a, b), y, method="DOP853", rtol=1e-13, atol=1e-13, t_eval=t_eval,
                        events=_horizontal, args=(la, lb, d0, 0.93))
        ref.extend(sol.y.T)
        ref_x.extend(float(t) for t in sol.t_events[0])
        y = sol.y[:, -1]
    ref_y = np.array(ref)
    assert ref_y.shape == out_y.shape
    assert np.max(np.abs(out_y[:, 0] - ref_y[:, 0])) < 1e-10
    assert np.max(np.abs(out_y[:, 2] - ref_y[:, 2])) < 1e-10
    assert np.max(np.abs(out_y[:, 4] - ref_y[:, 4]) / ref_y[:, 4]) < 1e-12
    assert len(ref_x) >= 1 and x.size == len(ref_x)
    assert np.max(np.abs(x - np.array(ref_x))) < 1e-10


def test_supported_rows_and_a_slack_start() -> None:
    q = dynamics.make_q(0.0, 0.0, 1500.0)
    assert extended_taylor.supported(q[None, :])
    for kw in ({"kappa": 1e-4}, {"dt": 1.0}, {"mu": 1e-3}, {"wz_amp": 0.05}):
        assert not extended_taylor.supported(dynamics.make_q(0.0, 0.0, 1500.0, **kw)[None, :])
    # theta' = -1 (at rest in the inertial frame) at the horizontal, drag pulling inward: T < 0 at the start
    y0 = np.array([-math.pi / 2, -1.0, 0.0, 0.0, 1000.0])
    pa, pb = np.array([0.0]), np.array([0.05])
    _, out_t, _, taut, _ = _run(y0, pa, pb, q[None, :])
    assert not taut and out_t[0] < 0.0


def _stepped(sim: Simulation) -> tuple[np.ndarray, list[float], list[float], float]:
    """The Stepper's samples (psi, theta, theta', phi, phi', l, l', T), crossings, slack events, max |theta|."""
    st = sim.stepper()
    rows = [st._row()]
    cross: list[float] = []
    slack: list[float] = []
    while not st.done:
        a, b = st.peek()
        for e in st.advance(sim.model.step_density(a, b)):
            (cross if isinstance(e, Crossing) else slack).append(e.psi_rad)
        rows.append(st._row())
    return np.array(rows), cross, slack, st.max_abs_theta


def _assert_lockstep(sim: Simulation, res: SimResult) -> None:
    rows, cross, slack, mx = _stepped(sim)
    assert rows.shape[0] == res.psi.size
    for col, arr in enumerate([res.psi, res.theta, res.theta_prime, res.phi, res.phi_prime, res.length_m]):
        assert np.array_equal(rows[:, col], arr)
    assert np.array_equal(rows[:, 7], res.tension_n)
    assert cross == [c.psi_rad for c in res.crossings] and slack == [e.psi_rad for e in res.slack_events]
    assert mx == res.max_abs_theta


def test_the_library_run_takes_the_taylor_steps_and_the_stepper_the_same() -> None:
    """A reel law and phi: the library's run (Taylor) within 1e-12 rad of the RK8 steps, the Stepper equal to it
    to the bit (samples, T, crossings, max |theta|)."""
    sim = Simulation.from_scenario("paper_fig4", orbits=4, initial_phi_deg=5.0, length_rate_m_s=0.01)
    assert sim.extended_taylor
    res = sim.run()
    rk8 = Simulation.from_scenario("paper_fig4", orbits=4, initial_phi_deg=5.0, length_rate_m_s=0.01)
    rk8.extended_taylor = False
    ref = rk8.run()
    assert np.max(np.abs(res.theta - ref.theta)) < 1e-12 and np.max(np.abs(res.phi - ref.phi)) < 1e-12
    assert len(res.crossings) == len(ref.crossings)
    _assert_lockstep(sim, res)
    _assert_lockstep(rk8, ref)


def test_a_slack_step_is_the_rk8_steps_event_in_run_and_stepper() -> None:
    """T reaching 0 within the run: the RK8 steps from the step where the Taylor samples see T <= 0 locate the
    slack event (the run ends there, T = 0); the same event as the all-RK8 run, the Stepper equal to the bit."""
    kw = {"orbits": 3, "initial_phi_deg": 5.0, "initial_theta_rate_rad_s": 0.003}
    sim = Simulation.from_scenario("paper_fig4", **kw)
    assert sim.extended_taylor
    res = sim.run()
    rk8 = Simulation.from_scenario("paper_fig4", **kw)
    rk8.extended_taylor = False
    ref = rk8.run()
    assert len(res.slack_events) == len(ref.slack_events) == 1
    assert isinstance(res.slack_events[0], SlackEvent) and res.psi[-1] == res.slack_events[0].psi_rad
    assert abs(res.slack_events[0].psi_rad - ref.slack_events[0].psi_rad) < 1e-11
    assert res.tension_n[-1] <= 0.0 and np.all(res.tension_n[:-1] > 0.0)
    assert res.psi.size == ref.psi.size and np.max(np.abs(res.theta - ref.theta)) < 1e-11
    _assert_lockstep(sim, res)


def test_runs_the_taylor_steps_do_not_cover_take_rk8() -> None:
    """A density per step and an out-of-plane wind (msis on an inclined orbit, a co-rotating atmosphere), a smooth
    blend, a density gradient along the tether, a tether's mass or drag, beads: RK8 steps (the library's run and
    the Stepper alike)."""
    assert not Simulation.from_scenario("inclined_msis_2024", orbits=0.2).extended_taylor
    base = {"orbits": 0.2, "initial_phi_deg": 5.0}
    assert Simulation.from_scenario("paper_fig4", **base).extended_taylor
    for kw in ({"density_model": "smooth"}, {"drag_altitude": "subsatellite"}, {"tether_linear_density_kg_m": 0.01},
               {"tether_diameter_m": 0.001}, {"tether_model": "beads", "tether_segments": 1}):
        assert not Simulation.from_scenario("paper_fig4", **base, **kw).extended_taylor, kw
    assert Simulation.from_scenario("deploy_160km", orbits=0.2).extended_taylor
