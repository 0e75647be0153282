"""The entry manoeuvre onto a periodic schedule (P1): reel rates over whole orbits from a state off it (no ROS).

A law that starts tracking the periodic schedule of :mod:`tether_sim.control.periodic` does so from wherever the
transient before it left the tether, typically a degree and 1 % of length off.  Feedback alone takes two orbits
to close that, and on a schedule that needs the whole reel rate most of the orbit it cannot win the length back
within the saturated arcs.  The entry plan is the reel schedule over the next orbits (the schedule's own steps,
densities and limits) that ends on the periodic orbit and keeps the angle as close to the schedule's range as it
can on the way::

    minimise   sum_k max(0, theta_k - theta_max, theta_min - theta_k) + W_END |x_H - x*_{j0 + H}|_1
    subject to x_{k+1} = F_{j0 + k}(x_k, u_k)  ((C1) over step j0 + k of (P1), RK4),  x_0 = the state now,
               |u_k| <= u_max,  l_min <= l_k <= l_max,  k = 0 .. H - 1 (H steps: whole orbits)      (E2)

with [theta_min, theta_max] the schedule's range of angle and x* the schedule's states; H is two orbits of steps
(from a degree and 1 % off, one orbit at 0.2 m/s ends up to 1e-2 from the schedule, two end on it).  (E2) is solved
by the sequential linear programming of (P1) (linearised step maps, an LP in a trust region, a step kept when the
nonlinear merit falls), through the lagging reel (R1) as (P1) is when a reel is given: each step holds the mean
rate the reel makes of its command after the last one, the first step's after the command the reel has now.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.optimize import linprog

from tether_sim.control.kernels import _simulate
from tether_sim.control.periodic import LP_TIME_LIMIT_S, PeriodicOrbit, _jacobians, _reel_means
from tether_sim.core.reel import ReelActuator

__all__ = ["EntryPlan", "entry_plan"]

END_WEIGHT = 100.0
"""W_END of (E2): merit weight of the end's distance from the schedule against the summed angle excursion (rad)."""
MAX_END_RESIDUAL = 1e-3
"""A plan whose end is further than this from the schedule (|x_H - x*|_1) is no plan."""


@dataclass(frozen=True)
class EntryPlan:
    """A plan of (E2): the states at the step starts and the rate of each step, from ``psi_rad[0]`` on."""

    psi_rad: np.ndarray
    """(H + 1,): Psi at the step starts; the plan covers [psi_rad[0], psi_rad[H])."""
    x: np.ndarray
    """(H + 1, 3): theta (rad), theta' (1/rad), ln(l / 1 m); x[H] is on the schedule."""
    u_m_s: np.ndarray
    """(H,): the reel rate of each step, m/s."""
    excursion_rad: float
    """sum_k of the angle's excursion beyond the schedule's range (the first term of (E2))."""
    residual: float
    """|x_H - x*_{j0 + H}|_1."""
    phase: np.ndarray
    """(H,): the schedule's step at the same point of the orbit as each step of the plan."""
    rate_m_s: np.ndarray
    """(H,): the mean rate of each step through the reel (R1) (``u_m_s`` for an ideal reel), m/s."""
    c_l: np.ndarray
    """(H,): k_rho rho of each step (C times l)."""
    h_rad: np.ndarray
    """(H,): the step lengths in Psi."""

    def step(self, psi: float) -> int | None:
        """The plan's step that starts at ``psi`` (within 1e-6 rad), None outside the plan."""
        k = int(np.searchsorted(self.psi_rad, psi + 1e-6)) - 1
        if 0 <= k < self.u_m_s.size and abs(self.psi_rad[k] - psi) < 1e-6:
            return k
        return None


def _merit(xs: np.ndarray, target: np.ndarray, lo: float, hi: float) -> tuple[float, float, float]:
    th = xs[:-1, 0]
    exc = float(np.sum(np.maximum(0.0, np.maximum(th - hi, lo - th))))
    res = float(np.abs(xs[-1] - target).sum())
    return exc + END_WEIGHT * res, exc, res


def _solve_lp(xs: np.ndarray, u: np.ndarray, a_k: np.ndarray, b_k: np.ndarray, target: np.ndarray,
              lo_th: float, hi_th: float, radius: float, lam: tuple[float, float], u_max: float,
              reel_grad: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray | None:
    """One LP of (E2) about (``xs``, ``u``): (dx, du) in the trust region, or None when it fails.

    Variables: dx_0..dx_H (3 (H + 1)), du (H), excursion e (H), end slack s+ (3), s- (3)."""
    n = u.size
    iu, ie, isl = 3 * (n + 1), 4 * n + 3, 5 * n + 3
    nv = isl + 6
    cost = np.zeros(nv)
    cost[ie:isl] = 1.0
    cost[isl:] = END_WEIGHT
    kk = np.arange(n)
    rows = [np.repeat(np.arange(3 * n), 5), 3 * n + np.repeat(np.arange(3), 3)]
    cols = np.empty((n, 3, 5), dtype=int)
    cols[:, :, 0] = 3 * (kk[:, None] + 1) + np.arange(3)[None, :]
    cols[:, :, 1:4] = 3 * kk[:, None, None] + np.arange(3)[None, None, :]
    cols[:, :, 4] = iu + kk[:, None]
    vals = np.empty((n, 3, 5))
    vals[:, :, 0] = 1.0
    vals[:, :, 1:4] = -a_k
    vals[:, :, 4] = -b_k if reel_grad is None else -b_k * reel_grad[0][:, None]
    end_cols = np.array([[3 * n + i, isl + i, isl + 3 + i] for i in range(3)]).ravel()
    parts = [(vals.ravel(), rows[0], cols.ravel()), (np.tile([1.0, -1.0, 1.0], 3), rows[1], end_cols)]
    if reel_grad is not None:  # the last step's command enters this step's mean rate (step 0's is the reel's now)
        k1 = np.repeat(np.arange(1, n), 3)
        parts.append(((-b_k[1:] * reel_grad[1][1:, None]).ravel(), np.arange(3, 3 * n), iu + k1 - 1))
    a_eq = sparse.coo_matrix((np.concatenate([v for v, _, _ in parts]),
                              (np.concatenate([r for _, r, _ in parts]), np.concatenate([c for _, _, c in parts]))),
                             shape=(3 * n + 3, nv)).tocsr()
    b_eq = np.concatenate([np.zeros(3 * n), target - xs[-1]])
    # theta_k + dtheta_k - e_k <= hi, -(theta_k + dtheta_k) - e_k <= -lo
    a_ub = sparse.coo_matrix((np.concatenate([np.ones(n), -np.ones(n), -np.ones(n), -np.ones(n)]),
                              (np.concatenate([kk, kk, n + kk, n + kk]),
                               np.concatenate([3 * kk, ie + kk, 3 * kk, ie + kk]))), shape=(2 * n, nv)).tocsr()
    b_ub = np.concatenate([hi_th - xs[:-1, 0], xs[:-1, 0] - lo_th])
    lo = np.full(nv, -np.inf)
    hi = np.full(nv, np.inf)
    lo[:3], hi[:3] = 0.0, 0.0                                   # the start is the state now
    lo[5:iu:3], hi[5:iu:3] = lam[0] - xs[1:, 2], lam[1] - xs[1:, 2]
    lo[iu:ie] = np.maximum(-u_max - u, -4.0 * radius)
    hi[iu:ie] = np.minimum(u_max - u, 4.0 * radius)
    lo[ie:] = 0.0
    res = linprog(cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=b_eq, bounds=np.column_stack([lo, hi]),
                  method="highs", options={"time_limit": LP_TIME_LIMIT_S})
    return None if res.status != 0 else np.asarray(res.x)


def entry_plan(orbit: PeriodicOrbit, x0: tuple[float, float, float], j0: int, psi0: float, k_rho: float,
               omega: float, max_rate_m_s: float, min_length_m: float, max_length_m: float,
               orbits: int = 2, reel: ReelActuator | None = None, command_m_s: float = 0.0,
               max_iter: int = 30) -> EntryPlan | None:
    """Solve (E2) from ``x0`` at step ``j0`` of ``orbit`` (Psi ``psi0``) over ``orbits`` orbits; None when no plan ends
    on the schedule within MAX_END_RESIDUAL or the start is outside the length limits.

    ``reel`` (its parameters only are read): plan the commands through (R1), the reel now following
    ``command_m_s``; None: the commands are the rates."""
    n_orb = orbit.u_m_s.size
    idx = (j0 + np.arange(orbits * n_orb)) % n_orb
    h = orbit.h_rad[idx]
    rho = np.where(idx < orbit.n_day, orbit.rho_kg_m3[0], orbit.rho_kg_m3[1])
    c_l = k_rho * rho
    target = orbit.x[j0].copy()  # x* after whole orbits: the schedule is periodic
    lo_th, hi_th = float(orbit.x[:-1, 0].min()), float(orbit.x[:-1, 0].max())
    if not min_length_m * (1 - 1e-9) <= math.exp(x0[2]) <= max_length_m * (1 + 1e-9):
        return None
    lam = (math.log(min_length_m), math.log(max_length_m))
    u = np.clip(orbit.feedforward_m_s[idx], -max_rate_m_s, max_rate_m_s)
    start = np.asarray(x0, float)
    lag = None if reel is None or reel.passthrough else reel.fresh()

    def through_reel(cmd: np.ndarray) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
        if lag is None:
            return cmd, None
        mean, g_c, g_p = _reel_means(lag, np.concatenate([cmd, [command_m_s]]), np.concatenate([h, [1.0]]) / omega)
        return mean[:-1], (g_c[:-1], g_p[:-1])

    u_mean, grad = through_reel(u)
    xs = _simulate(start, u_mean, c_l, h, omega)
    best = _merit(xs, target, lo_th, hi_th)
    radius = 0.05
    for _ in range(max_iter):
        a_k, b_k = _jacobians(xs, u_mean, c_l, h, omega)
        sol = _solve_lp(xs, u, a_k, b_k, target, lo_th, hi_th, radius, lam, max_rate_m_s, grad)
        if sol is None:
            radius *= 0.5
        else:
            u_new = np.clip(u + sol[3 * (u.size + 1):4 * u.size + 3], -max_rate_m_s, max_rate_m_s)
            mean_new, grad_new = through_reel(u_new)
            xs_new = _simulate(start, mean_new, c_l, h, omega)
            merit = _merit(xs_new, target, lo_th, hi_th)
            if merit[0] < best[0] - 1e-9:
                gain = best[0] - merit[0]
                xs, u, best = xs_new, u_new, merit
                u_mean, grad = mean_new, grad_new
                radius = min(1.5 * radius, 0.2)
                if gain < 1e-6 and radius >= 0.2:
                    break
            else:
                radius *= 0.5
        if radius < 1e-4:
            break
    lengths = np.exp(xs[:, 2])
    # the LP holds the linearised lengths to the limits: the nonlinear ones may cross them by millimetres (the law's
    # clip holds the limits; 1e-5 of the C_i guard's length changes C_i by 1e-5)
    if (not np.all(np.isfinite(xs)) or best[2] > MAX_END_RESIDUAL or lengths.min() < min_length_m * (1 - 1e-5)
            or lengths.max() > max_length_m * (1 + 1e-5)):
        return None
    psi = psi0 + np.concatenate([[0.0], np.cumsum(h)])
    return EntryPlan(psi, xs, u, best[1], best[2], idx, u_mean, c_l, h)
