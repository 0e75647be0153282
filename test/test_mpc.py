"""The receding-horizon min-max law (M1) of control/mpc.py: its plan honours the limits and the information
structure, and on a varying density history it holds the angle better than the robust law."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tether_sim.config.scenario import load_scenario
from tether_sim.control import mpc
from tether_sim.control.mpc import MinMaxMPCLaw
from tether_sim.control.periodic import _simulate
from tether_sim.control.uncertainty import run_case
from tether_sim.core.simulation import Simulation

HISTORY = np.array([[0.9125, 1.1375], [0.9125, 0.8], [1.25, 0.8]]) * 1e-9


@pytest.mark.slow
def test_plan_is_non_anticipative_within_limits_and_consistent_with_the_model():
    p = load_scenario("paper_fig4", {"controller": "mpc", "orbits": 2.0})
    law = MinMaxMPCLaw(Simulation(p).params)
    psi = law.snap_psi(law.grid.psi_start + 3 * law.grid.arc(0)[3])
    x_now = np.array([math.radians(40.0), 0.0, math.log(1100.0)])
    plan = law._solve(x_now, psi, 1.0e-9)
    assert plan is not None
    u, xs, n0 = plan["u"], plan["x"], plan["n0"]
    assert u.shape[0] == 4
    # every branch agrees on the rest of this arc and the next arc's first step (they cannot know more)
    assert np.all(u[:, : n0 + 1] == u[0, : n0 + 1])
    assert np.max(np.abs(u)) <= law.limits.max_rate_m_s + 1e-12
    # the stored states are the model's own trajectory of the stored rates (the tracked reference)
    h = np.full(n0, law.grid.arc(law.grid.arc_index(psi))[3])
    ref = _simulate(x_now, u[0, :n0], np.full(n0, law.k_rho * 1.0e-9), h, law.omega)
    assert np.max(np.abs(ref - xs[0, : n0 + 1])) < 1e-12


@pytest.mark.slow
def test_mpc_beats_the_robust_law_on_a_varying_history():
    extra = {"orbits": 2.3}
    _, m_mpc = run_case("mpc", extra, history=HISTORY)
    _, m_rob = run_case("robust", extra, history=HISTORY)
    assert m_mpc["crossings"] == 0 and m_mpc["peak_rate_m_s"] <= 0.2 + 1e-12
    assert m_mpc["pp_deg"] < m_rob["pp_deg"]


def test_non_anticipativity_ties_the_scenarios_that_share_their_past():
    # 3 future arcs (8 scenarios, the first arc the most significant bit) of 2 planning steps, this arc 3
    sizes = [3, 2, 2, 2]
    triples = mpc._non_anticipativity(8, sizes)
    assert {(s, k) for s, t, k in triples if t == 0 and k <= 3} == {(s, k) for s in range(1, 8) for k in range(4)}
    # the rest of arc 1 (4) and arc 2's first step (5): equal within each half (the same arc-1 density);
    # the rest of arc 2 (6) and arc 3's first (7): within each pair; arc 3's rest (8) is free
    for k in (4, 5):
        assert {(s, t) for s, t, j in triples if j == k} == {(1, 0), (2, 0), (3, 0), (5, 4), (6, 4), (7, 4)}
    for k in (6, 7):
        assert {(s, t) for s, t, j in triples if j == k} == {(1, 0), (3, 2), (5, 4), (7, 6)}
    assert not [k for _, _, k in triples if k >= 8]
    # only the first steps when the plan may know the next arc's successor in it
    old = mpc.NON_ANTICIPATIVE_ARC
    try:
        mpc.NON_ANTICIPATIVE_ARC = False
        assert sorted({k for _, _, k in mpc._non_anticipativity(8, sizes)}) == [0, 1, 2, 3, 5, 7]
    finally:
        mpc.NON_ANTICIPATIVE_ARC = old


def test_the_terminal_amplitude_is_that_of_the_free_libration_of_the_model():
    # (M2) against the design model (C1) itself: from theta_eq + delta at rest, the reel still, the angle
    # swings by delta about theta_eq, and a quarter period later theta' / p is delta (linear, 2 % at 0.01 rad)
    p = load_scenario("paper_fig4", {"controller": "mpc", "orbits": 2.0})
    law = MinMaxMPCLaw(Simulation(p).params)
    c_l = law.k_rho * 1.0e-9
    lam = math.log(1100.0)
    th_eq, _, freq = (float(v[0]) for v in mpc._equilibrium(np.array([lam]), np.array([c_l])))
    assert math.isclose(math.sin(th_eq), c_l / 1100.0 / 3.0, rel_tol=1e-12)
    delta = 0.01
    n = 400
    h = np.full(n, 2.0 * math.pi / freq / n)  # one linear period
    xs = _simulate(np.array([th_eq + delta, 0.0, lam]), np.zeros(n), np.full(n, c_l), h, law.omega)
    assert np.max(np.abs(xs[:, 0] - th_eq)) == pytest.approx(delta, rel=0.02)
    assert abs(xs[n // 4, 1]) / freq == pytest.approx(delta, rel=0.02)
    old = mpc.TERMINAL
    try:
        mpc.TERMINAL = "amplitude"
        e = mpc._terminal(xs[None, [0, n // 4]], np.array([c_l]))
        assert e[0] == pytest.approx(abs(xs[n // 4, 0] - th_eq) + abs(xs[n // 4, 1]) / freq, rel=1e-12)
    finally:
        mpc.TERMINAL = old


def test_the_compiled_step_maps_are_the_vectorised_step_maps_of_the_jacobians_to_the_bit():
    """The rollouts (control/kernels.py) and the step map the SLPs linearise (periodic._step) are one model."""
    from tether_sim.control import periodic
    from tether_sim.control.kernels import _simulate as compiled

    rng = np.random.default_rng(6)
    for n in (1, 7, 150):
        x0 = np.array([rng.uniform(0.2, 1.2), rng.normal(0.0, 0.05), math.log(rng.uniform(900.0, 1200.0))])
        u, c_l, h = rng.uniform(-0.2, 0.2, n), rng.uniform(600.0, 1500.0, n), rng.uniform(0.01, 0.04, n)
        xs = compiled(x0, u, c_l, h, 1.2e-3)
        x = x0[None, :]
        for k in range(n):
            x = periodic._step(x, u[k:k + 1], c_l[k:k + 1], h[k:k + 1], 1.2e-3)
            assert np.array_equal(xs[k + 1], x[0]), k
