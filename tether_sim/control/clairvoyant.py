"""The clairvoyant bound: the least peak to peak any reel schedule reaches knowing the whole density history.

For one density history (the densities of every step known in advance), the run's initial state, and the
simulator's step schedule, find the reel rates u_k held over each step::

    minimise   max_{k late} theta_k - min_{k late} theta_k       (late: from orbit SETTLE_ORBITS on)
    subject to x_{k+1} = F_k(x_k, u_k)  ((C1) over step k, the RK4 map of control/periodic.py),
               x_0 the run's initial state,  |u_k| <= u_max,  l_lo <= l_k <= l_max                  (P2)

with x = (theta, theta', ln l), the same limits as the laws (the rate, the length limits and the C_i guard
of :class:`~tether_sim.control.laws.ReelLimits`).  Like (P1), (P2) is solved by sequential linear
programming (HiGHS, each LP from the last one's basis, :class:`~tether_sim.control.lp.WarmLP`; multiple
shooting: every state is a variable, the linearised step maps are the equality rows, a trust region on the
rates), started from a law's own
schedule so that the result is never worse than that law.  It is local: the result is an achievable
peak to peak (the schedule is replayed in the library's integrator, :func:`replay`), an upper bound on
the true minimum of (P2), and so the regret law - bound is a lower bound on the true regret.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import sparse

from tether_sim.config.run_config import RunConfig
from tether_sim.config.scenario import load_scenario
from tether_sim.control.kernels import _simulate
from tether_sim.control.laws import ReelLimits
from tether_sim.control.lp import LPResult, WarmLP
from tether_sim.control.metrics import SETTLE_ORBITS, closed_loop_metrics
from tether_sim.control.periodic import _jacobians
from tether_sim.control.uncertainty import DensityHistory
from tether_sim.core.physics import TetherConfig
from tether_sim.core.results import SimResult
from tether_sim.core.simulation import Simulation

__all__ = ["ClairvoyantBound", "clairvoyant_bound", "replay", "Replay"]

LP_TIME_LIMIT_S = 60.0
LENGTH_PENALTY = 50.0


@dataclass
class ClairvoyantBound:
    """The best reel schedule that knows the whole density history, and its peak to peak."""
    pp_deg: float
    """Peak to peak after orbit SETTLE_ORBITS of the best schedule found, in (P2)'s RK4 model, deg."""
    u_m_s: np.ndarray
    """(n,) reel rate of each step."""
    x: np.ndarray
    """(n + 1, 3) states of the schedule."""
    start_pp_deg: float
    """The same for the starting schedule."""
    iterations: int
    replay_pp_deg: float = math.nan
    """Peak to peak of the schedule replayed in the library's integrator (:func:`replay`), deg."""


class Replay:
    """A 'law' that plays a fixed schedule, one rate per step (the clairvoyant schedule in the real plant)."""

    name = "replay"

    def __init__(self, u_m_s: np.ndarray):
        self.u = np.asarray(u_m_s, float)
        self.k = 0

    def __call__(self, state: Any) -> float:
        """The next reel rate of the schedule, m/s (the last one after its end)."""
        u = float(self.u[min(self.k, self.u.size - 1)])
        self.k += 1
        return u


def _setup(history: np.ndarray, overrides: Mapping[str, Any] | None, scenario: str
           ) -> tuple[Simulation, ReelLimits, float, np.ndarray, np.ndarray, np.ndarray]:
    params = RunConfig.from_mapping(load_scenario(scenario, {**(overrides or {}), "controller": "robust"}))
    model = DensityHistory(TetherConfig.from_params(params).shadow[0], history)
    sim = Simulation(params, model=model)
    lim = ReelLimits.from_params(sim.params)
    pa, pb = sim.schedule.intervals()
    rho = np.array([model.step_density(a, b) for a, b in zip(pa, pb)])
    cfg = sim.config
    k_rho = lim.k_rho
    return sim, lim, cfg.omega_rad_s, pb - pa, k_rho * rho, np.concatenate([[pa[0]], pb])


def replay(u_m_s: np.ndarray, history: np.ndarray, overrides: Mapping[str, Any] | None = None,
           scenario: str = "paper_fig4") -> tuple[SimResult, dict[str, float]]:
    """The schedule ``u_m_s`` played in the library's closed loop on ``history``: its result and metrics."""
    sim, *_ = _setup(history, overrides, scenario)
    res = sim.run(controller=Replay(u_m_s))
    return res, closed_loop_metrics(res)


def _merit(xs: np.ndarray, late_idx: np.ndarray, lam_lo: float, lam_hi: float) -> float:
    """Peak to peak of theta after orbit SETTLE_ORBITS plus the penalised length excess."""
    th = xs[late_idx, 0]
    viol = np.maximum(0.0, xs[:, 2] - lam_hi).sum() + np.maximum(0.0, lam_lo - xs[:, 2]).sum()
    return float(np.ptp(th) + LENGTH_PENALTY * viol)


@dataclass(frozen=True)
class _LP:
    """What the LPs of one (P2) solve share: dx_0..dx_n (nx), du (n) from ``iu``, t_hi and t_lo from ``it``."""

    n: int
    iu: int
    it: int
    nv: int
    cost: np.ndarray
    a_ub: sparse.csr_matrix
    rows_d: np.ndarray
    cols_d: np.ndarray


def _lp_structure(n: int, late_idx: np.ndarray) -> _LP:
    """The LP of ``n`` steps whose angles after the settling (``late_idx``) lie between t_lo and t_hi."""
    nx = 3 * (n + 1)
    iu, it = nx, nx + n
    nv = it + 2
    cost = np.zeros(nv)
    cost[it], cost[it + 1] = 1.0, -1.0
    m = late_idx.size
    rows = np.concatenate([np.arange(m), np.arange(m), m + np.arange(m), m + np.arange(m)])
    cols = np.concatenate([3 * late_idx, np.full(m, it), 3 * late_idx, np.full(m, it + 1)])
    vals = np.concatenate([np.ones(m), -np.ones(m), -np.ones(m), np.ones(m)])
    a_ub = sparse.coo_matrix((vals, (rows, cols)), shape=(2 * m, nv)).tocsr()
    kk = np.arange(n)
    rows_d = np.repeat(np.arange(3 * n), 5)
    cols_d = np.empty((n, 3, 5), dtype=int)
    cols_d[:, :, 0] = 3 * (kk[:, None] + 1) + np.arange(3)[None, :]
    cols_d[:, :, 1:4] = 3 * kk[:, None, None] + np.arange(3)[None, None, :]
    cols_d[:, :, 4] = iu + kk[:, None]
    return _LP(n, iu, it, nv, cost, a_ub, rows_d, cols_d)


def _solve_lp(warm: WarmLP, lp: _LP, xs: np.ndarray, u: np.ndarray, c_l: np.ndarray, h: np.ndarray, omega: float,
              late_idx: np.ndarray, lam_lo: float, lam_hi: float, max_rate_m_s: float, radius: float) -> LPResult:
    """The LP of the perturbation about (``xs``, ``u``) in the trust region ``radius`` (from ``warm``'s last basis)."""
    n, iu, it, nv = lp.n, lp.iu, lp.it, lp.nv
    a_k, b_k = _jacobians(xs, u, c_l, h, omega)
    vals_d = np.empty((n, 3, 5))
    vals_d[:, :, 0] = 1.0
    vals_d[:, :, 1:4] = -a_k
    vals_d[:, :, 4] = -b_k
    a_eq = sparse.coo_matrix((vals_d.ravel(), (lp.rows_d, lp.cols_d.ravel())), shape=(3 * n, nv)).tocsr()
    b_eq = np.zeros(3 * n)
    b_ub = np.concatenate([-xs[late_idx, 0], xs[late_idx, 0]])
    lo = np.full(nv, -np.inf)
    hi = np.full(nv, np.inf)
    lo[:3] = hi[:3] = 0.0  # the initial state is given
    lo[2:iu:3] = np.minimum(lam_lo - xs[:, 2], 0.0)
    hi[2:iu:3] = np.maximum(lam_hi - xs[:, 2], 0.0)
    lo[2], hi[2] = 0.0, 0.0
    lo[iu:it] = np.maximum(-max_rate_m_s - u, -radius)
    hi[iu:it] = np.minimum(max_rate_m_s - u, radius)
    return warm.solve(lp.cost, lp.a_ub, b_ub, a_eq, b_eq, lo, hi)


def clairvoyant_bound(history: np.ndarray, u_start_m_s: Sequence[float] | np.ndarray | None = None,
                      overrides: Mapping[str, Any] | None = None, scenario: str = "paper_fig4",
                      max_iter: int = 40, check: bool = True) -> ClairvoyantBound:
    """Solve (P2) for ``history`` ((orbits, 2) day/night densities), from ``u_start_m_s`` (default: reel still)."""
    sim, lim, omega, h, c_l, psi = _setup(np.asarray(history, float), overrides, scenario)
    n = h.size
    u = np.zeros(n) if u_start_m_s is None else np.clip(np.asarray(u_start_m_s, float)[:n], -lim.max_rate_m_s,
                                                          lim.max_rate_m_s)
    if u.size < n:
        u = np.concatenate([u, np.zeros(n - u.size)])
    x0 = np.array([sim.theta_start, sim.theta_prime_start, math.log(sim.length_start_m)])
    late = (psi - psi[0]) / (2.0 * math.pi) >= SETTLE_ORBITS - 1e-12
    late_idx = np.flatnonzero(late)
    lam_lo = math.log(max(lim.min_length_m, lim.guard_length_m()))
    lam_hi = math.log(lim.max_length_m)
    xs = _simulate(x0, u, c_l, h, omega)
    best = _merit(xs, late_idx, lam_lo, lam_hi)
    start_pp = math.degrees(float(np.ptp(xs[late_idx, 0])))
    lp = _lp_structure(n, late_idx)
    radius = 0.05
    iterations = 0
    warm = WarmLP(LP_TIME_LIMIT_S)
    for iterations in range(1, max_iter + 1):  # noqa: B007 (the count is reported)
        res = _solve_lp(warm, lp, xs, u, c_l, h, omega, late_idx, lam_lo, lam_hi, lim.max_rate_m_s, radius)
        if res.status != 0:
            radius *= 0.5
        else:
            u_new = np.clip(u + res.x[lp.iu:lp.it], -lim.max_rate_m_s, lim.max_rate_m_s)
            xs_new = _simulate(x0, u_new, c_l, h, omega)
            mer = _merit(xs_new, late_idx, lam_lo, lam_hi)
            if mer < best - 1e-9:
                gain = best - mer
                xs, u, best = xs_new, u_new, mer
                radius = min(1.5 * radius, 0.2)
                if gain < 1e-6:
                    break
            else:
                radius *= 0.5
        if radius < 1e-4:
            break
    out = ClairvoyantBound(math.degrees(float(np.ptp(xs[late_idx, 0]))), u, xs, start_pp, iterations)
    if check:
        out.replay_pp_deg = replay(u, history, overrides, scenario)[1]["pp_deg"]
    return out
