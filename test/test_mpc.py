"""The receding-horizon min-max law (M1) of control/mpc.py: its plan honours the limits and the information
structure, and on a varying density history it holds the angle better than the robust law."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tether_sim.config.schema import load_scenario
from tether_sim.control.mpc import MinMaxMPCLaw
from tether_sim.control.periodic import _simulate
from tether_sim.control.uncertainty import run_case
from tether_sim.core.simulation import Simulation

HISTORY = np.array([[0.9125, 1.1375], [0.9125, 0.8], [1.25, 0.8]]) * 1e-9


@pytest.mark.slow
def test_plan_is_non_anticipative_within_limits_and_consistent_with_the_model():
    p = load_scenario("paper_fig4", {"controller": "mpc", "orbits": 2.0})
    law = MinMaxMPCLaw(Simulation(p).params)
    psi = law.snap_psi(law._edges[0] + 3 * (law._arc_of(law._edges[0])[3]))
    x_now = np.array([math.radians(40.0), 0.0, math.log(1100.0)])
    plan = law._solve(x_now, psi, 1.0e-9)
    assert plan is not None
    u, xs, n0 = plan["u"], plan["x"], plan["n0"]
    assert u.shape[0] == 4
    # every branch agrees on the rest of this arc and the next arc's first step (they cannot know more)
    assert np.all(u[:, : n0 + 1] == u[0, : n0 + 1])
    assert np.max(np.abs(u)) <= law.limits.max_rate_m_s + 1e-12
    # the stored states are the model's own trajectory of the stored rates (the tracked reference)
    h = np.full(n0, law._arc_of(psi)[3])
    ref = _simulate(x_now, u[0, :n0], np.full(n0, law.k_rho * 1.0e-9), h, law.omega)
    assert np.max(np.abs(ref - xs[0, : n0 + 1])) < 1e-12


@pytest.mark.slow
def test_mpc_beats_the_robust_law_on_a_varying_history():
    extra = {"orbits": 2.3}
    _, m_mpc = run_case("mpc", extra, history=HISTORY)
    _, m_rob = run_case("robust", extra, history=HISTORY)
    assert m_mpc["crossings"] == 0 and m_mpc["peak_rate_m_s"] <= 0.2 + 1e-12
    assert m_mpc["pp_deg"] < m_rob["pp_deg"]
