"""The causal fork bound: the least worst-case peak to peak one reel schedule reaches on histories that share a past.

A causal law cannot tell density histories apart before they differ: on histories H_1..H_m that are equal
up to an arc, it commands the same rates up to and including that arc's first step (the step whose end
state is the first to carry the new density, :class:`~tether_sim.control.laws.DensityEstimator`).  The fork
problem is (P2) of :mod:`tether_sim.control.clairvoyant` for every history at once, with those rates shared::

    minimise   z
    subject to z >= max_{k late} theta_{i,k} - min_{k late} theta_{i,k}       for every history i,
               x_{i,k+1} = F_k(x_{i,k}, u_{i,k}; rho_{i,k}),  x_{i,0} = the run's initial state,
               |u_{i,k}| <= u_max,  l_lo <= l_{i,k} <= l_max,
               u_{i,k} = u_{1,k}  for k <= the fork's first step                                     (P3)

Its minimum is at most the worst case of ANY causal law over H_1..H_m, and at least every history's own
(P2) bound; its ratio to the largest (P2) bound of those histories is then the least ratio worst case / bound
a causal law can have on them.  (P3) is solved like (P2), by sequential LPs from a given schedule per history
(a law's own), so, like (P2), the result is a local optimum: an achievable worst case, an upper bound on the
true minimum of (P3).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import sparse

from tether_sim.control.clairvoyant import LENGTH_PENALTY, LP_TIME_LIMIT_S, _lp_structure, _setup, replay
from tether_sim.control.kernels import _simulate
from tether_sim.control.lp import WarmLP
from tether_sim.control.metrics import SETTLE_ORBITS
from tether_sim.control.periodic import _jacobians

__all__ = ["ForkBound", "fork_bound", "shared_steps"]


@dataclass
class ForkBound:
    """The best common-past schedules of (P3) and their peak to peak per history."""

    pp_deg: float
    """max over the histories of the peak to peak after orbit SETTLE_ORBITS, in (P3)'s RK4 model, deg."""
    pp_each_deg: list[float]
    u_m_s: np.ndarray
    """(m, n) reel rate of each history and step (equal over every common past)."""
    shared: list[tuple[int, int]]
    """(parent, common steps) of every history after the first (:func:`shared_steps`)."""
    start_pp_deg: float
    iterations: int
    replay_pp_deg: list[float]
    """Each history's schedule replayed in the library's integrator, deg (empty without ``check``)."""


def shared_steps(histories: Sequence[np.ndarray], overrides: Mapping[str, Any] | None = None,
                 scenario: str = "paper_fig4") -> list[tuple[int, int]]:
    """(parent, steps) of every history after the first: the earlier history it shares the longest past with,
    and the steps a causal law commands alike on the two (up to and including the first step whose density
    differs; every step when none does).  For histories that branch like a tree, equal rates with the parent
    give equal rates with every earlier history over their common past."""
    cls = [_setup(np.asarray(hh, float), overrides, scenario)[4] for hh in histories]
    out = []
    for i in range(1, len(cls)):
        best = (0, 0)
        for j in range(i):
            diff = np.flatnonzero(np.abs(cls[i] - cls[j]) > 1e-9 * np.abs(cls[j]))
            steps = int(diff[0]) + 1 if diff.size else int(cls[j].size)
            if steps > best[1]:
                best = (j, steps)
        out.append(best)
    return out


def _merits(xs: list[np.ndarray], late_idx: np.ndarray, lam_lo: float, lam_hi: float) -> float:
    worst = 0.0
    for x in xs:
        viol = np.maximum(0.0, x[:, 2] - lam_hi).sum() + np.maximum(0.0, lam_lo - x[:, 2]).sum()
        worst = max(worst, float(np.ptp(x[late_idx, 0]) + LENGTH_PENALTY * viol))
    return worst


def _fork_lp(warm: WarmLP, xs: list[np.ndarray], us: np.ndarray, cls: list[np.ndarray], h: np.ndarray,
             omega: float, late_idx: np.ndarray, lam_lo: float, lam_hi: float, umax: float, radius: float,
             shared: list[tuple[int, int]]) -> tuple[int, np.ndarray]:
    """One LP of (P3) about (``xs``, ``us``): (status, du of shape (m, n))."""
    m, n = us.shape
    one = _lp_structure(n, late_idx)
    per = one.nv
    nv = m * per + 1
    iz = m * per
    cost = np.zeros(nv)
    cost[iz] = 1.0
    # per history: its theta rows against its own t_hi, t_lo; then t_hi - t_lo - z <= 0
    a_ub = sparse.block_diag([one.a_ub] * m, format="csr")
    a_ub = sparse.hstack([a_ub, sparse.csr_matrix((a_ub.shape[0], 1))], format="csr")
    rz = sparse.coo_matrix((np.tile([1.0, -1.0, -1.0], m),
                            (np.repeat(np.arange(m), 3),
                             np.concatenate([[i * per + one.it, i * per + one.it + 1, iz] for i in range(m)]))),
                           shape=(m, nv)).tocsr()
    a_ub = sparse.vstack([a_ub, rz], format="csr")
    b_ub = np.concatenate([np.concatenate([-x[late_idx, 0], x[late_idx, 0]]) for x in xs] + [np.zeros(m)])
    eq_blocks, b_eq = [], []
    for i in range(m):
        a_k, b_k = _jacobians(xs[i], us[i], cls[i], h, omega)
        vals = np.empty((n, 3, 5))
        vals[:, :, 0] = 1.0
        vals[:, :, 1:4] = -a_k
        vals[:, :, 4] = -b_k
        eq_blocks.append(sparse.coo_matrix((vals.ravel(), (one.rows_d, one.cols_d.ravel() + i * per)),
                                           shape=(3 * n, nv)))
        b_eq.append(np.zeros(3 * n))
    for i, (j, steps) in enumerate(shared, start=1):  # du_i - du_j = u_j - u_i over the common past
        k = np.arange(steps)
        eq_blocks.append(sparse.coo_matrix((np.concatenate([np.ones(steps), -np.ones(steps)]),
                                            (np.concatenate([k, k]),
                                             np.concatenate([i * per + one.iu + k, j * per + one.iu + k]))),
                                           shape=(steps, nv)))
        b_eq.append(us[j, :steps] - us[i, :steps])
    lo = np.full(nv, -np.inf)
    hi = np.full(nv, np.inf)
    for i in range(m):
        b = i * per
        lo[b:b + 3] = hi[b:b + 3] = 0.0
        lo[b + 2:b + one.iu:3] = np.minimum(lam_lo - xs[i][:, 2], 0.0)
        hi[b + 2:b + one.iu:3] = np.maximum(lam_hi - xs[i][:, 2], 0.0)
        lo[b + 2] = hi[b + 2] = 0.0
        lo[b + one.iu:b + one.it] = np.maximum(-umax - us[i], -radius)
        hi[b + one.iu:b + one.it] = np.minimum(umax - us[i], radius)
    res = warm.solve(cost, a_ub, b_ub, sparse.vstack(eq_blocks, format="csr"), np.concatenate(b_eq), lo, hi)
    if res.status != 0:
        return res.status, np.zeros_like(us)
    return 0, np.array([res.x[i * per + one.iu:i * per + one.it] for i in range(m)])


def _tie(us: np.ndarray, shared: list[tuple[int, int]]) -> None:
    """Every history's rates equal to its parent's over their common past (in place)."""
    for i, (j, steps) in enumerate(shared, start=1):
        us[i, :steps] = us[j, :steps]


def fork_bound(histories: Sequence[np.ndarray], u_start_m_s: Sequence[np.ndarray] | np.ndarray,
               overrides: Mapping[str, Any] | None = None, scenario: str = "paper_fig4", max_iter: int = 60,
               check: bool = True) -> ForkBound:
    """Solve (P3) for ``histories`` (each (orbits, 2) day/night densities, equal in shape) from one start
    schedule per history (made equal over each common past: the earlier history's rates)."""
    hs = [np.asarray(hh, float) for hh in histories]
    setups = [_setup(hh, overrides, scenario) for hh in hs]
    sim, lim, omega, h, _, psi = setups[0]
    cls = [s[4] for s in setups]
    n = h.size
    shared = shared_steps(hs, overrides, scenario)
    umax = lim.max_rate_m_s
    us = np.zeros((len(hs), n))
    for i, u0 in enumerate(u_start_m_s):
        u0 = np.asarray(u0, float)[:n]
        us[i, :u0.size] = np.clip(u0, -umax, umax)
    _tie(us, shared)
    x0 = np.array([sim.theta_start, sim.theta_prime_start, math.log(sim.length_start_m)])
    late_idx = np.flatnonzero((psi - psi[0]) / (2.0 * math.pi) >= SETTLE_ORBITS - 1e-12)
    lam_lo = math.log(max(lim.min_length_m, lim.guard_length_m()))
    lam_hi = math.log(lim.max_length_m)
    xs = [_simulate(x0, us[i], cls[i], h, omega) for i in range(len(hs))]
    best = _merits(xs, late_idx, lam_lo, lam_hi)
    start_pp = math.degrees(max(float(np.ptp(x[late_idx, 0])) for x in xs))
    radius, it = 0.05, 0
    warm = WarmLP(LP_TIME_LIMIT_S)
    for it in range(1, max_iter + 1):  # noqa: B007 (the count is reported)
        status, du = _fork_lp(warm, xs, us, cls, h, omega, late_idx, lam_lo, lam_hi, umax, radius, shared)
        if status == 0:
            u_new = np.clip(us + du, -umax, umax)
            _tie(u_new, shared)
            xs_new = [_simulate(x0, u_new[i], cls[i], h, omega) for i in range(len(hs))]
            mer = _merits(xs_new, late_idx, lam_lo, lam_hi)
            if mer < best - 1e-9:
                gain, xs, us, best = best - mer, xs_new, u_new, mer
                radius = min(1.5 * radius, 0.2)
                if gain < 1e-6:
                    break
                continue
        radius *= 0.5
        if radius < 1e-4:
            break
    each = [math.degrees(float(np.ptp(x[late_idx, 0]))) for x in xs]
    rep = [replay(us[i], hs[i], overrides, scenario)[1]["pp_deg"] for i in range(len(hs))] if check else []
    return ForkBound(max(each), each, us, shared, start_pp, it, rep)
