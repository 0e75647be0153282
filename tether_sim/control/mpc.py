"""Receding-horizon min-max reel schedule (robust MPC) for a density that changes from arc to arc (no ROS).

Once per arc, as soon as the arc's density is measured (after its first step, :class:`DensityEstimator`),
the law plans the reel rates over the rest of this arc and the next two arcs on the design model (C1)
(the RK4 step maps of control/periodic.py) against every density of the next two arcs at the band's edges
(4 scenarios; the band widened to every density measured so far)::

    minimise   t_hi - t_lo + W_T sum_s e_s
    subject to x_{s,k+1} = F_k(x_{s,k}, u_{s,k}; rho_s,k),  x_{s,0} = the state now,
               t_lo <= theta_{s,k} <= t_hi  (and the extremes already reached after orbit 2),
               |u_{s,k}| <= u_max,  l_lo <= l_{s,k} <= l_max,
               u_{s,k} equal across scenarios where they cannot yet differ (non-anticipativity:
               the rest of this arc and the first step of the next for all; the rest of the next
               arc and the first step of the one after among the scenarios that share the next
               arc's density)                                                                  (M1)

    e_s >= |theta_{s,N} - theta_eq(l_{s,N}; rho_s,N)| + |theta'_{s,N}| / p,
    sin theta_eq = C_N / 3,  p = sqrt(3) cos theta_eq                                           (M2)

(M2) is the L1 amplitude of the free libration, linearised about the equilibrium of the scenario's last
density, that the plan hands on past its horizon (:func:`_terminal`; ``TERMINAL = "rate"``: |theta'_N|).

by at most SLP_ITERATIONS sequential LPs (HiGHS through :func:`scipy.optimize.linprog`) about the last plan, until a
step gains less than SLP_TOL_RAD.  Only this arc's steps and each future arc's first are executed before the next
plan, so the future arcs are planned on merged steps (FUTURE_BLOCK steps held at one rate after the first):
the LPs are ~2x smaller.  Between plans
the law holds the plan of the scenario that comes true (the measured density of each arc picks the branch
at the band edge nearest to it) plus TRACK_GAIN times the robust H-infinity feedback on the deviation from
that branch's state.  Before the first plan it is the robust law's (H3) feedback.  The C_i guard, the rate
and the length limits are those of every law (:class:`ReelLimits`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import sparse

from tether_sim.control.kernels import _simulate
from tether_sim.control.laws import StateLike
from tether_sim.control.lp import LPResult, WarmLP
from tether_sim.control.periodic import _jacobians
from tether_sim.control.robust import TRACK_GAIN, RobustLaw
from tether_sim.core.schedule import steps_in

__all__ = ["MinMaxMPCLaw"]

SLP_ITERATIONS = 15
"""Most SLP iterations of a plan.  The plans are not converged at 6: on the 4-orbit worst history of the band
(1.25e-9 by day, 0.8e-9 by night) 6 / 15 / 30 gave 6.64 / 3.64 / 3.64 deg peak to peak, on the 8-orbit one
7.71 / 6.56 deg at 6 / 15 (benchmarks/control_realistic.py, the history's clairvoyant bounds 2.34 and 4.82 deg)."""
SLP_TOL_RAD = 1e-5
"""An SLP step that improves the merit by less than this ends the plan's iterations (~6e-4 deg)."""
FUTURE_BLOCK = 4
"""Steps of a future arc merged into one planning step (after its first, which stays a step of its own)."""
TERMINAL_WEIGHT = 0.5
TERMINAL = "amplitude"
"""The terminal measure e_s (M2): "amplitude" the linearised free-libration amplitude about the equilibrium of the
scenario's last density at the end length, |theta_N - theta_eq(l_N)| + |theta'_N| / p, or "rate" |theta'_N|.
On the band's 8-orbit worst history of the rate's law (below) "amplitude" gave 6.14 against 7.09 deg."""
NON_ANTICIPATIVE_ARC = True
"""Whether the scenarios that share a future arc's density share their rates over all of it (not only its
successor's first step): the plan then knows no more in that arc than the law will (M1)."""
ARCS_AHEAD = 2
"""Future arcs of the horizon: 2^ARCS_AHEAD scenarios of the band's edges."""
LP_TIME_LIMIT_S = 30.0


class MinMaxMPCLaw(RobustLaw):
    """(M1) re-planned once per arc, tracked with the robust feedback between plans."""

    name = "mpc"

    def __init__(self, params: Mapping[str, Any]):
        super().__init__(params)
        self.rho_band = (float(self.params["controller_rho_min_kg_m3"]), float(self.params["controller_rho_max_kg_m3"]))

    def reset(self) -> None:
        """Start over: no plan, no density estimates."""
        super().reset()
        self.plan: dict[str, Any] | None = None
        self.plans = 0
        self._late_theta: list[float] = []

    def _horizon(self, psi: float) -> tuple[list[np.ndarray], int] | None:
        """Step lengths of the rest of this arc and of the next two arcs (fewer at the end of the run)."""
        e = self.grid.edges.tolist()
        a, b, n, h = self.grid.arc(self.grid.arc_index(psi))
        n0 = self.steps_to(psi, b)
        if n0 <= 0:
            return None
        parts = [np.full(n0, h)]
        i = e.index(b) if b in e else -1
        for j in range(ARCS_AHEAD):
            if i < 0 or i + j + 1 >= len(e):
                break
            lo, hi = e[i + j], e[i + j + 1]
            m = steps_in(hi - lo, self.step_rad)
            parts.append(np.full(m, (hi - lo) / m))
        return parts, n0

    def _solve(self, x_now: np.ndarray, psi: float, rho_now: float) -> dict[str, Any] | None:
        hz = self._horizon(psi)
        if hz is None:
            return None
        fine, n0 = hz
        parts = [fine[0], *(_coarsen(part, FUTURE_BLOCK) for part in fine[1:])]
        h = np.concatenate(parts)
        seen = [r for r in self.rho_hat.values() if math.isfinite(r)]
        lo_r, hi_r = min([self.rho_band[0], *seen]), max([self.rho_band[1], *seen])
        scen, c_l = _scenarios(parts, n0, rho_now, lo_r, hi_r, self.k_rho)
        n1 = parts[1].size if len(parts) > 1 else 0
        lim = self.limits
        umax = lim.max_rate_m_s
        lam_lo = math.log(max(lim.min_length_m, lim.guard_length_m(self.rho_guard())))
        lam_hi = math.log(lim.max_length_m)
        # the start guess: the robust feedback steering each scenario to its equilibrium length (l_r rho / rho_n)
        tree = _tree_lp(len(scen), [part.size for part in parts])
        u, xs = self._rollout(x_now, c_l, h, umax, tree.triples)
        u, xs = self._slp(tree, x_now, u, xs, c_l, h, umax, lam_lo, lam_hi, self._late_theta)
        if any(abs(u[sc, k] - u[t, k]) > 1e-9 for sc, t, k in tree.triples):
            return None  # no LP step made the branches agree where they must
        for sc, t, k in tree.triples:  # equal within the LP's tolerance: the very same rate
            u[sc, k] = u[t, k]
        # the plan step by step (the tracked reference): each merged step's rate held over its steps
        counts = np.concatenate([np.ones(n0, dtype=int), *(_block_counts(part.size, FUTURE_BLOCK)
                                                           for part in fine[1:])])
        u_f = np.repeat(u, counts, axis=1)
        c_f = np.repeat(c_l, counts, axis=1)
        h_f = np.concatenate(fine)
        xs_f = np.array([_simulate(x_now, u_f[s], c_f[s], h_f, self.omega) for s in range(tree.ns)])
        return {"u": u_f, "x": xs_f, "scen": scen, "n0": n0, "n1": int(counts[n0:n0 + n1].sum()), "psi": psi,
                "j": 0, "pp_deg": math.degrees(float(np.ptp(xs_f[:, 1:, 0])))}

    def _slp(self, tree: _Tree, x_now: np.ndarray, u: np.ndarray, xs: np.ndarray, c_l: np.ndarray, h: np.ndarray,
             umax: float, lam_lo: float, lam_hi: float, past: list[float]) -> tuple[np.ndarray, np.ndarray]:
        """At most SLP_ITERATIONS LPs about the plan (u, xs) in a trust region: the best plan found by the merit."""
        radius = 0.1
        # the start need not be non-anticipative: any LP step is better
        m_best = _merit(xs, past, lam_lo, lam_hi, c_l[:, -1]) + 1e3
        # cold LPs: from a warm basis these degenerate LPs give other optimal vertices (the same optimum to 1e-13,
        # rates up to the trust radius apart), whose plans hold the angle otherwise: on two 8-orbit worst
        # histories 7.18 against 6.41 and 6.54 against 6.57 deg (a warm LP takes ~0.4 of a cold one)
        warm = WarmLP(LP_TIME_LIMIT_S, warm=False)
        for _ in range(SLP_ITERATIONS):
            res = _solve_lp(warm, tree, xs, u, c_l, h, self.omega, lam_lo, lam_hi, umax, radius, past)
            if res.status != 0:
                radius *= 0.5
                continue
            du = np.array([res.x[s * tree.per + tree.nx:(s + 1) * tree.per] for s in range(tree.ns)])
            u_new = np.clip(u + du, -umax, umax)
            xs_new = np.array([_simulate(x_now, u_new[s], c_l[s], h, self.omega) for s in range(tree.ns)])
            m_new = _merit(xs_new, past, lam_lo, lam_hi, c_l[:, -1])
            if m_new < m_best - 1e-9:
                gain = m_best - m_new
                u, xs, m_best = u_new, xs_new, m_new
                radius = min(2.0 * radius, 0.4)
                if gain < SLP_TOL_RAD:
                    break
            else:
                radius *= 0.5
        return u, xs

    def _rollout(self, x_now: np.ndarray, c_l: np.ndarray, h: np.ndarray, umax: float,
                 triples: list[tuple[int, int, int]]) -> tuple[np.ndarray, np.ndarray]:
        """Rates and states of the H-infinity feedback on every scenario of the design model (the SLP start),
        non-anticipative: where the branches cannot differ yet they take the rate of the first that can."""
        ns, n = c_l.shape
        u = np.zeros((ns, n))
        xs = np.empty((ns, n + 1, 3))
        k = self._k
        lead = {(sc, j): t for sc, t, j in triples}
        for s in range(ns):
            x = x_now.copy()
            xs[s, 0] = x
            for j in range(n):
                lam = x[2] - math.log(self.l_ref * c_l[s, j] / (self.k_rho * self.rho_nominal))
                v = float(k[0] * (x[0] - self.theta_r) + k[1] * x[1] + k[2] * lam)
                u[s, j] = min(max(v * self.omega * math.exp(x[2]), -umax), umax)
                if (s, j) in lead:
                    u[s, j] = u[lead[s, j], j]
                x = _simulate(x, u[s, j:j + 1], c_l[s, j:j + 1], h[j:j + 1], self.omega)[1]
                xs[s, j + 1] = x
        return u, xs

    def _branch(self) -> int:
        """The plan's scenario to follow: 0 on this arc (all agree), then the one whose next-arc density is
        nearest (in log) to the last measured one (a plan normally ends at the next arc's first measurement)."""
        p = self.plan
        assert p is not None
        scen = p["scen"]
        if p["j"] <= p["n0"] or len(scen) == 1 or self.rho_last is None:
            return 0
        lo, hi = scen[0][0], scen[-1][0]
        a = 0 if abs(math.log(self.rho_last / lo)) <= abs(math.log(self.rho_last / hi)) else 1
        return a * (len(scen) // 2)

    def raw_rate(self, state: StateLike, theta_prime: float, day: bool) -> float:
        """The min-max plan's rate before the limits, m/s (re-planned when an arc's density is measured)."""
        psi = state.psi_rad
        if (psi - self.grid.psi_start) / (2.0 * math.pi) >= 2.0 - 1e-12:
            self._late_theta.append(state.theta_rad)
        x_now = np.array([state.theta_rad, theta_prime, math.log(state.length_m)])
        if len(self._arc_estimates) == 1 and self.rho_last is not None:  # this arc's density just measured
            plan = self._solve(x_now, psi, self.rho_last)
            if plan is not None:
                self.plan = plan
                self.plans += 1
        p = self.plan
        if p is None or p["j"] >= p["u"].shape[1]:
            self.plan = None
            x = (state.theta_rad - self.theta_r, theta_prime, math.log(state.length_m / self.l_ref))
            v = float(self._k[0] * x[0] + self._k[1] * x[1] + self._k[2] * x[2]) + self.feedforward(psi, day)
            return v * self.omega * state.length_m
        s = self._branch()
        j = p["j"]
        xr = p["x"][s, j]
        dx = (state.theta_rad - xr[0], theta_prime - xr[1], math.log(state.length_m) - xr[2])
        v = TRACK_GAIN * float(self._k[0] * dx[0] + self._k[1] * dx[1] + self._k[2] * dx[2])
        p["j"] = j + 1
        return float(p["u"][s, j]) + v * self.omega * state.length_m


def _block_counts(m: int, block: int) -> np.ndarray:
    """Steps in each planning step of an arc of ``m`` steps: its first alone, then ``block`` at a time."""
    if m <= 1:
        return np.ones(m, dtype=int)
    rest = m - 1
    return np.array([1] + [block] * (rest // block) + ([rest % block] if rest % block else []), dtype=int)


def _coarsen(part: np.ndarray, block: int) -> np.ndarray:
    """The planning steps of an arc's steps ``part`` (:func:`_block_counts`): their lengths."""
    counts = _block_counts(part.size, block)
    return np.add.reduceat(part, np.concatenate([[0], np.cumsum(counts)[:-1]]))


def _scenarios(parts: list[np.ndarray], n0: int, rho_now: float, lo_r: float, hi_r: float,
               k_rho: float) -> tuple[list[tuple[float, ...]], np.ndarray]:
    """(the scenarios' densities of the future arcs, C l of every scenario and step).

    Every combination of the band's edges over the future arcs, the first arc's the most significant binary
    digit of the scenario's index (so the scenarios that share the first j arcs are blocks of 2^(m - j));
    without a future arc the one scenario of the density now."""
    n = sum(part.size for part in parts)
    scen: list[tuple[float, ...]] = list(itertools.product((lo_r, hi_r), repeat=len(parts) - 1)) or [(rho_now,)]
    c_l = np.empty((len(scen), n))
    for s, arcs in enumerate(scen):
        c_l[s, :n0] = rho_now
        o = n0
        for part, r in zip(parts[1:], arcs):
            c_l[s, o:o + part.size] = r
            o += part.size
    c_l *= k_rho
    return scen, c_l


@dataclass(frozen=True)
class _Tree:
    """What the LPs of one (M1) plan share: sizes, variable offsets, cost, inequality rows, non-anticipativity.

    Per scenario s (offset s * per): dx_0..dx_n (nx = 3 (n + 1)), du (n); then t_hi, t_lo (it, it + 1) and
    the terminal-rate excess e_s (ie + s).
    """

    n: int
    ns: int
    nx: int
    per: int
    it: int
    ie: int
    nv: int
    cost: np.ndarray
    a_ub: sparse.csr_matrix
    triples: list[tuple[int, int, int]]
    """(s, t, k): u_s[k] = u_t[k]."""
    r_na: list[int]
    c_na: list[int]
    v_na: list[float]


def _tree_lp(ns: int, sizes: list[int]) -> _Tree:
    """The LP of a plan on ``ns`` scenarios whose arcs have ``sizes`` planning steps (this arc's rest first),
    all but the step maps' Jacobians and the bounds."""
    n = sum(sizes)
    nx = 3 * (n + 1)
    per = nx + n
    it = ns * per
    ie = it + 2
    nv = ie + ns
    cost = np.zeros(nv)
    cost[it], cost[it + 1] = 1.0, -1.0
    cost[ie:] = TERMINAL_WEIGHT
    # inequality rows: theta_{s,k} + d - t_hi <= 0, t_lo - theta - d <= 0 (the terminal rows: _terminal_rows)
    r_ub, c_ub, v_ub = [], [], []
    row = 0
    kk = np.arange(1, n + 1)
    for s in range(ns):
        base = s * per
        r_ub += [np.arange(row, row + n)] * 2 + [np.arange(row + n, row + 2 * n)] * 2
        c_ub += [base + 3 * kk, np.full(n, it), base + 3 * kk, np.full(n, it + 1)]
        v_ub += [np.ones(n), -np.ones(n), -np.ones(n), np.ones(n)]
        row += 2 * n
    a_ub = sparse.coo_matrix((np.concatenate(v_ub), (np.concatenate(r_ub), np.concatenate(c_ub))),
                             shape=(row, nv)).tocsr()
    triples = _non_anticipativity(ns, sizes)
    rn = len(triples)
    r_na = [i for i in range(rn) for _ in (0, 1)]
    c_na = [c for sc, t, k in triples for c in (sc * per + nx + k, t * per + nx + k)]
    v_na = [1.0, -1.0] * rn
    return _Tree(n, ns, nx, per, it, ie, nv, cost, a_ub, triples, r_na, c_na, v_na)


def _equilibrium(lam: np.ndarray, c_end: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(theta_eq, d theta_eq / d ln l, p) at the log lengths ``lam`` for C l = ``c_end``: sin theta_eq = C / 3 and
    the free-libration frequency p = sqrt(3) cos theta_eq per radian of orbit (the linearisation of (C1))."""
    s = np.clip(c_end / (3.0 * np.exp(lam)), 0.0, 0.99)
    th = np.arcsin(s)
    return th, -np.tan(th), math.sqrt(3.0) * np.cos(th)


def _terminal(xs: np.ndarray, c_end: np.ndarray) -> np.ndarray:
    """e_s of every scenario's end state (M2): the L1 free-libration amplitude, or |theta'_N|."""
    th_n, w_n, lam_n = xs[:, -1, 0], xs[:, -1, 1], xs[:, -1, 2]
    if TERMINAL == "rate":
        return np.asarray(np.abs(w_n))
    th_eq, _, p = _equilibrium(lam_n, c_end)
    return np.asarray(np.abs(th_n - th_eq) + np.abs(w_n) / p)


def _terminal_rows(tree: _Tree, xs: np.ndarray, c_end: np.ndarray) -> tuple[sparse.csr_matrix, np.ndarray]:
    """The terminal inequality rows about ``xs`` (M2): e_s above the measure linearised about the end states
    (theta_eq moves with the length by d theta_eq / d ln l; p is held at the guess's)."""
    n, ns, per, ie = tree.n, tree.ns, tree.per, tree.ie
    rows: list[list[tuple[int, float]]] = []
    rhs: list[float] = []
    for s in range(ns):
        th_c, w_c, lam_c = s * per + 3 * n, s * per + 3 * n + 1, s * per + 3 * n + 2
        th_n, w_n, lam_n = (float(v) for v in xs[s, -1])
        if TERMINAL == "rate":
            for sign in (1.0, -1.0):
                rows.append([(w_c, sign), (ie + s, -1.0)])
                rhs.append(-sign * w_n)
            continue
        th_eq, g, p = (float(v[0]) for v in _equilibrium(np.array([lam_n]), c_end[s:s + 1]))
        for s1 in (1.0, -1.0):
            for s2 in (1.0, -1.0):
                rows.append([(th_c, s1), (lam_c, -s1 * g), (w_c, s2 / p), (ie + s, -1.0)])
                rhs.append(-(s1 * (th_n - th_eq) + s2 * w_n / p))
    r = [i for i, row in enumerate(rows) for _ in row]
    c = [j for row in rows for j, _ in row]
    v = [a for row in rows for _, a in row]
    return sparse.coo_matrix((v, (r, c)), shape=(len(rows), tree.nv)).tocsr(), np.array(rhs)


def _non_anticipativity(ns: int, sizes: list[int]) -> list[tuple[int, int, int]]:
    """(s, t, k): u_s[k] = u_t[k] wherever scenario s cannot differ from t yet (M1): every scenario over this
    arc and the first step of the next; after that, the scenarios sharing the first j future arcs (a block of
    2^(m - j), led by its first) at the first step of arc j + 1, and with NON_ANTICIPATIVE_ARC over all of arc j."""
    n, n0 = sum(sizes), sizes[0]
    m = max(ns.bit_length() - 1, 0)
    triples = [(sc, 0, k) for sc in range(1, ns) for k in range(min(n0 + 1, n))]
    start = n0
    for j in range(1, m):
        nxt = start + sizes[j]  # arc j + 1's first step
        if nxt >= n:
            break
        block = 1 << (m - j)
        first = start + 1 if NON_ANTICIPATIVE_ARC else nxt
        triples += [(sc, sc - sc % block, k) for k in range(first, nxt + 1) for sc in range(ns) if sc % block]
        start = nxt
    return triples


def _merit(xs: np.ndarray, past: list[float], lam_lo: float, lam_hi: float, c_end: np.ndarray) -> float:
    """The plan's nonlinear merit: peak to peak (with the extremes of ``past``), the terminal measure (M2), the
    length excess."""
    th = xs[:, 1:, 0]
    top, bot = float(th.max()), float(th.min())
    if past:
        top, bot = max(top, max(past)), min(bot, min(past))
    e = _terminal(xs, c_end)
    viol = float(np.maximum(0.0, xs[:, :, 2] - lam_hi).sum() + np.maximum(0.0, lam_lo - xs[:, :, 2]).sum())
    return top - bot + TERMINAL_WEIGHT * float(e.sum()) + 50.0 * viol


def _equality_rows(tree: _Tree, xs: np.ndarray, u: np.ndarray, c_l: np.ndarray, h: np.ndarray,
                   omega: float) -> tuple[sparse.csr_matrix, np.ndarray]:
    """(A_eq, b_eq): every scenario's linearised step maps (finite differences), then non-anticipativity."""
    n, ns, nx, per = tree.n, tree.ns, tree.nx, tree.per
    rows_d, cols_d, vals_d = [], [], []
    for s in range(ns):
        base = s * per
        a_k, b_k = _jacobians(xs[s], u[s], c_l[s], h, omega)
        k = np.arange(n)
        cd = np.empty((n, 3, 5), dtype=int)
        cd[:, :, 0] = base + 3 * (k[:, None] + 1) + np.arange(3)[None, :]
        cd[:, :, 1:4] = base + 3 * k[:, None, None] + np.arange(3)[None, None, :]
        cd[:, :, 4] = base + nx + k[:, None]
        vd = np.empty((n, 3, 5))
        vd[:, :, 0] = 1.0
        vd[:, :, 1:4] = -a_k
        vd[:, :, 4] = -b_k
        rows_d.append(s * 3 * n + np.repeat(np.arange(3 * n), 5))
        cols_d.append(cd.ravel())
        vals_d.append(vd.ravel())
    rn = len(tree.triples)
    a_eq = sparse.coo_matrix((np.concatenate(vals_d + [np.array(tree.v_na)]),
                              (np.concatenate(rows_d + [ns * 3 * n + np.array(tree.r_na, dtype=int)]),
                               np.concatenate(cols_d + [np.array(tree.c_na, dtype=int)]))),
                             shape=(ns * 3 * n + rn, tree.nv)).tocsr()
    b_eq = np.zeros(ns * 3 * n + rn)
    # non-anticipativity: the guesses differ, the perturbations make them equal
    b_eq[ns * 3 * n:] = [u[t, k] - u[sc, k] for sc, t, k in tree.triples]
    return a_eq, b_eq


def _solve_lp(warm: WarmLP, tree: _Tree, xs: np.ndarray, u: np.ndarray, c_l: np.ndarray, h: np.ndarray,
              omega: float, lam_lo: float, lam_hi: float, umax: float, radius: float, past: list[float]) -> LPResult:
    """The LP of the perturbation about (``xs``, ``u``) in the trust region ``radius`` (from ``warm``'s last basis)."""
    ns, nx, per, it, ie, nv = tree.ns, tree.nx, tree.per, tree.it, tree.ie, tree.nv
    a_eq, b_eq = _equality_rows(tree, xs, u, c_l, h, omega)
    a_t, b_t = _terminal_rows(tree, xs, c_l[:, -1])
    a_ub = sparse.vstack([tree.a_ub, a_t], format="csr")
    b_ub = np.concatenate([*(np.concatenate([-xs[s, 1:, 0], xs[s, 1:, 0]]) for s in range(ns)), b_t])
    lo = np.full(nv, -np.inf)
    hi = np.full(nv, np.inf)
    for s in range(ns):
        base = s * per
        lo[base:base + 3] = hi[base:base + 3] = 0.0
        lo[base + 2:base + nx:3] = np.minimum(lam_lo - xs[s, :, 2], 0.0)
        hi[base + 2:base + nx:3] = np.maximum(lam_hi - xs[s, :, 2], 0.0)
        lo[base + 2] = hi[base + 2] = 0.0
        lo[base + nx:base + per] = np.maximum(-umax - u[s], -radius)
        hi[base + nx:base + per] = np.minimum(umax - u[s], radius)
    if past:
        hi[it + 1] = min(past)  # t_lo below the lowest angle already reached after orbit 2
        lo[it] = max(past)
    lo[ie:] = 0.0
    return warm.solve(tree.cost, a_ub, b_ub, a_eq, b_eq, lo, hi)
