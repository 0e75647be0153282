"""The warm-started LPs of control/lp.py against scipy's linprog (HiGHS, cold) on the same LPs.

Independent check: the optimum's objective of each LP of a sequence (one SLP-like family: the same
sparsity, drifting coefficients and bounds) equals linprog's to 1e-9, from a warm basis and cold.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import sparse
from scipy.optimize import linprog

from tether_sim.control.lp import WarmLP


def _family(k: int, n: int = 40) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(k)
    base = np.random.default_rng(0)
    a_ub = sparse.random(30, n, density=0.2, random_state=1, format="csr")
    a_ub.data += 0.05 * rng.standard_normal(a_ub.data.size)
    a_eq = sparse.random(8, n, density=0.3, random_state=2, format="csr")
    x0 = base.uniform(-0.5, 0.5, n)  # a point inside the bounds: the LPs are feasible
    b_ub = a_ub @ x0 + 1.0 + 0.1 * rng.uniform(0, 1, 30)
    b_eq = a_eq @ x0
    cost = base.standard_normal(n) + 0.1 * rng.standard_normal(n)
    lo, hi = np.full(n, -1.0), np.full(n, 1.0)
    lo[::7] = -np.inf  # free below: the infinite bounds reach HiGHS as its infinity
    return cost, a_ub, b_ub, a_eq, b_eq, lo, hi


def test_warm_started_lps_reach_linprogs_optimum():
    warm = WarmLP(10.0)
    for k in range(4):
        cost, a_ub, b_ub, a_eq, b_eq, lo, hi = _family(k)
        got = warm.solve(cost, a_ub, b_ub, a_eq, b_eq, lo, hi)
        ref = linprog(cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=b_eq, bounds=np.column_stack([lo, hi]),
                      method="highs")
        assert got.status == 0 and ref.status == 0
        assert abs(cost @ got.x - ref.fun) < 1e-9 * max(1.0, abs(ref.fun))
        assert np.all(a_ub @ got.x <= b_ub + 1e-8) and np.allclose(a_eq @ got.x, b_eq, atol=1e-8)


def test_an_infeasible_lp_is_reported_and_the_next_starts_cold():
    warm = WarmLP(10.0)
    cost, a_ub, b_ub, a_eq, b_eq, lo, hi = _family(0)
    assert warm.solve(cost, a_ub, b_ub, a_eq, b_eq, lo, hi).status == 0
    bad = warm.solve(cost, a_ub, b_ub - 1e3, a_eq, b_eq, lo, hi)
    assert bad.status != 0
    again = warm.solve(cost, a_ub, b_ub, a_eq, b_eq, lo, hi)
    ref = linprog(cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=b_eq, bounds=np.column_stack([lo, hi]), method="highs")
    assert again.status == 0 and abs(cost @ again.x - ref.fun) < 1e-9 * max(1.0, abs(ref.fun))


def test_cold_lps_are_linprogs_own():
    cold = WarmLP(10.0, warm=False)
    cost, a_ub, b_ub, a_eq, b_eq, lo, hi = _family(1)
    got = cold.solve(cost, a_ub, b_ub, a_eq, b_eq, lo, hi)
    ref = linprog(cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=b_eq, bounds=np.column_stack([lo, hi]), method="highs")
    assert got.status == 0 and np.array_equal(got.x, ref.x)


@pytest.mark.slow  # ~1 s of LP runs on purpose
def test_the_time_limit_is_each_lps_own():
    """HiGHS counts its time limit on the instance's whole run time: a long SLP must not starve its late LPs."""
    limit = 0.25
    warm = WarmLP(limit)
    rng = np.random.default_rng(3)
    n = 1500
    a_ub = sparse.random(1000, n, density=0.005, random_state=4, format="csr")
    spent, k = 0.0, 0
    while spent < 3 * limit:  # LPs of ~10-50 ms each, solved until the instance ran three limits in total
        warm._basis = None  # cold: each LP takes its full time
        got = warm.solve(rng.standard_normal(n), a_ub, np.ones(1000), sparse.csr_matrix((0, n)), np.zeros(0),
                         -np.ones(n), np.ones(n))
        assert got.status == 0, f"LP {k} failed after {spent:.3f} s of runs"
        spent = warm._highs.getRunTime()
        k += 1
