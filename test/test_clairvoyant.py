"""The clairvoyant bound (P2) of control/clairvoyant.py and the adversary of control/adversary.py.

Independent checks: the bound's schedule is replayed in the library's RK8 closed loop (not the RK4 model
it was optimised on) and must give the same peak to peak; the adversary's reported score is re-evaluated
by a fresh run.
"""

from __future__ import annotations

import numpy as np
import pytest

from tether_sim.control.adversary import Adversary, score, to_history
from tether_sim.control.clairvoyant import clairvoyant_bound
from tether_sim.control.uncertainty import run_case

HISTORY = np.array([[0.9125, 1.1375], [0.9125, 0.8], [1.25, 0.8]]) * 1e-9


@pytest.mark.slow
def test_bound_is_achievable_within_limits_and_never_worse_than_the_law():
    extra = {"orbits": 2.2, "controller_max_reel_rate_m_s": 0.2}
    res, m = run_case("robust", extra, history=HISTORY)
    b = clairvoyant_bound(HISTORY, res.length_rate_m_s[1:], extra, max_iter=4)
    assert abs(b.start_pp_deg - m["pp_deg"]) < 1e-4  # (P2)'s RK4 model reproduces the law's run
    assert b.pp_deg <= b.start_pp_deg + 1e-9
    assert abs(b.replay_pp_deg - b.pp_deg) < 1e-4  # achievable in the real integrator
    assert np.max(np.abs(b.u_m_s)) <= 0.2 + 1e-12
    lengths = np.exp(b.x[:, 2])
    assert lengths.min() >= 100.0 - 1e-6 and lengths.max() <= 3000.0 + 1e-6


def test_adversary_reports_a_history_in_the_band_and_its_true_score():
    adv = Adversary("none", orbits=3, extra={"orbits": 3.0})
    r = adv.search(popsize=1, maxiter=1, seed=3)
    assert r.history.shape == (3, 2)
    assert np.all(r.history >= 0.8e-9 * (1 - 1e-12)) and np.all(r.history <= 1.25e-9 * (1 + 1e-12))
    _, m = run_case("none", {"orbits": 3.0}, history=r.history)
    assert r.score_deg == score(m)
    # no member of the start population scores higher than the result
    for z in (np.tile([1.0, 0.0], 3), np.tile([0.0, 1.0], 3)):
        _, mz = run_case("none", {"orbits": 3.0}, history=to_history(z, 0.8e-9, 1.25e-9))
        assert score(mz) <= r.score_deg + 1e-9
    assert r.evaluations >= 6
