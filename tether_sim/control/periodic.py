"""The periodic reel-rate schedule of least libration under a day/night density step (no ROS).

For a density that is rho_d on the day arc and rho_n on the night arc of every
orbit, find the orbit-periodic solution of the in-plane design model (C1),

    theta'' = C cos theta - 3 sin theta cos theta - 2 (l'/l)(1 + theta'),  C = k_rho rho / l,   (C1)

whose angle has the smallest peak to peak over the orbit, with the reel rate
|dl/dt| <= ``max_rate_m_s`` held over each step of the simulator's schedule
(the arcs cut into equal steps <= ``step_rad``) and the length within
[``min_length_m``, ``max_length_m``] at every step end:

    minimise   max_k theta_k - min_k theta_k
    subject to x_{k+1} = F_k(x_k, u_k)  (C1 over step k, RK4),  x_N = x_0,
               |u_k| <= u_max,  l_min <= l_k <= l_max                                          (P1)

with x = (theta, theta', ln l).  (P1) is solved by sequential linear
programming: linearise the step maps about the current schedule (finite
differences, all steps at once), solve the LP of the perturbation in a trust
region (HiGHS through :func:`scipy.optimize.linprog`; the periodicity as an L1
penalty so every LP is feasible), keep the step when the nonlinear merit
(peak to peak + 50 x periodicity residual) falls.  It is a local method: the
result is the best schedule near the start guess (the equilibrium at
``theta_guess_rad``), not a certificate of the global optimum.

This is the minimum the reel can do against a known, repeating density step
(the worst case of a constant day/night pair is its own periodic solution):
at the corners of the density band (0.8e-9 and 1.25e-9 kg/m^3 at 160 km, 0.2 m/s)
the least peak to peak found is 3.6 deg (day thin) and 2.45 deg (day dense), and
it needs all of the rate: at 0.18 m/s the same search finds 7.4 and 6.9 deg
(:func:`tether_sim.control.uncertainty.schedule_floor`, with the robust law's band
|theta - theta_r| <= 0.1 rad and C_i guard).
:class:`~tether_sim.control.robust.RobustLaw` tracks this schedule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import sparse
from scipy.optimize import linprog

from tether_sim.control.kernels import RK4_SUBSTEPS, _simulate
from tether_sim.control.model import rhs
from tether_sim.core.reel import ReelActuator
from tether_sim.core.schedule import steps_in

__all__ = ["PeriodicOrbit", "periodic_optimum", "step_state"]

LP_TIME_LIMIT_S = 30.0
"""HiGHS time limit per LP, a safeguard only (a timed-out LP counts as failed): the LPs take ~50 ms, and a
limit that can be reached would make the schedule depend on the machine's load (the controller node and the
library must compute the same schedule)."""
MAX_RESIDUAL = 1e-3
"""A result further than this from periodic (|x_N - x_0|_1) is no schedule."""
GOOD_ENOUGH_RAD = 1e-4
"""Stop once the merit is below this (0.006 deg peak to peak): a near-constant density needs no more."""
PERIODIC_PENALTY = 50.0
"""Merit weight of the periodicity residual |x_N - x_0|_1 against the peak to peak (rad)."""


@dataclass(frozen=True)
class PeriodicOrbit:
    """A periodic schedule of (P1): day arc first (from the dawn), then the night arc."""

    x: np.ndarray
    """(N + 1, 3): theta (rad), theta' (1/rad), ln(l / 1 m) at the step starts; x[N] closes the orbit."""
    u_m_s: np.ndarray
    """(N,): the reel rate held over each step, m/s."""
    h_rad: np.ndarray
    """(N,): the step lengths in Psi."""
    n_day: int
    """Steps of the day arc (the first ``n_day`` of the N)."""
    rho_kg_m3: tuple[float, float]
    """(day, night) densities the schedule was computed for."""
    iterations: int
    command_m_s: np.ndarray | None = None
    """(N,): the reel command of each step whose mean rate through the reel (R1) is ``u_m_s`` (None: an ideal reel,
    the command is the rate)."""

    @property
    def feedforward_m_s(self) -> np.ndarray:
        """(N,): what to command at each step: :attr:`command_m_s`, or the rate itself for an ideal reel."""
        return self.u_m_s if self.command_m_s is None else self.command_m_s

    @property
    def n_night(self) -> int:
        """Steps of the night arc."""
        return int(self.u_m_s.size - self.n_day)

    @property
    def pp_deg(self) -> float:
        """Peak to peak of theta over the orbit, deg."""
        return float(np.degrees(np.ptp(self.x[:-1, 0])))

    @property
    def residual(self) -> float:
        """|x_N - x_0|_1: how far the schedule is from periodic (rad, 1/rad, log length)."""
        return float(np.abs(self.x[-1] - self.x[0]).sum())

    def index(self, day: bool, fraction: float) -> int:
        """The step of the schedule at ``fraction`` (0..1) of the day or night arc."""
        n = self.n_day if day else self.n_night
        j = min(max(int(round(fraction * n)), 0), n - 1)
        return j if day else self.n_day + j


def _step(x: np.ndarray, u: np.ndarray, c_l: np.ndarray, h: np.ndarray, omega: float) -> np.ndarray:
    """F_k of (P1) for arrays of states ``x`` (..., 3): RK4 on (C1), ``c_l`` = k_rho rho (C times l)."""
    hh = h / RK4_SUBSTEPS

    def f(y: np.ndarray) -> np.ndarray:
        length = np.exp(y[..., 2])
        lam_rate = u / (omega * length)
        dd = rhs(y[..., 0], y[..., 1], c_l / length, lam_rate)
        return np.stack([y[..., 1], dd, lam_rate], axis=-1)

    for _ in range(RK4_SUBSTEPS):
        k1 = f(x)
        k2 = f(x + 0.5 * hh[..., None] * k1)
        k3 = f(x + 0.5 * hh[..., None] * k2)
        k4 = f(x + hh[..., None] * k3)
        x = x + hh[..., None] / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def step_state(x0: tuple[float, float, float], rate_m_s: float, c_l: float, h_rad: float,
               omega: float) -> tuple[float, float, float]:
    """x = (theta, theta', ln l) after one step of (C1) (F_k of (P1)): the rate ``rate_m_s`` held over ``h_rad``
    of Psi, ``c_l`` = k_rho rho (C times l)."""
    xs = _simulate(np.asarray(x0, float), np.array([rate_m_s]), np.array([c_l]), np.array([h_rad]), omega)
    return float(xs[1, 0]), float(xs[1, 1]), float(xs[1, 2])


def _merit(xs: np.ndarray, band: tuple[float, float]) -> float:
    th = xs[:-1, 0]
    excess = max(0.0, float(th.max()) - band[1], band[0] - float(th.min()))
    return float(np.ptp(th) + PERIODIC_PENALTY * (np.abs(xs[-1] - xs[0]).sum() + excess))


@dataclass(frozen=True)
class _LP:
    """What the LPs of one (P1) solve share: variable indices, cost, band rows, sparsity of the equality rows.

    Variables: dx_0..dx_n (3 (n + 1)), du (n), t_hi, t_lo, periodicity slack s+ (3), s- (3), band excess e.
    """

    n: int
    iu: int
    it: int
    nv: int
    cost: np.ndarray
    band: sparse.csr_matrix
    band_rhs: list[float]
    rows_d: np.ndarray
    cols_d: np.ndarray
    rows_p: np.ndarray
    cols_p: np.ndarray
    vals_p: np.ndarray


def _lp_structure(n: int, theta_band_rad: tuple[float, float]) -> _LP:
    """The LP of a schedule of ``n`` steps, all but the step maps' Jacobians and the bounds."""
    iu, it = 3 * (n + 1), 4 * n + 3
    ie = it + 8
    nv = ie + 1
    cost = np.zeros(nv)
    cost[it], cost[it + 1] = 1.0, -1.0
    cost[it + 2:] = PERIODIC_PENALTY
    # rows: theta_k + dtheta_k <= t_hi and >= t_lo (k < n); t_hi - e <= band hi, -t_lo - e <= -band lo
    kk = np.arange(n)
    band = sparse.coo_matrix((np.concatenate([np.ones(n), -np.ones(n), -np.ones(n), np.ones(n), [1, -1, -1, -1]]),
                              (np.concatenate([kk, kk, n + kk, n + kk, [2 * n, 2 * n, 2 * n + 1, 2 * n + 1]]),
                               np.concatenate([3 * kk, np.full(n, it), 3 * kk, np.full(n, it + 1),
                                               [it, ie, it + 1, ie]]))),
                             shape=(2 * n + 2, nv)).tocsr()
    band_rhs = [theta_band_rad[1] if math.isfinite(theta_band_rad[1]) else 1e3,
                -theta_band_rad[0] if math.isfinite(theta_band_rad[0]) else 1e3]
    # dynamics rows: dx_{k+1} - A_k dx_k - b_k du_k = 0, then the periodicity dx_n - dx_0 - s+ + s- = x_0 - x_n
    rows_d = np.repeat(np.arange(3 * n), 5)
    cols_d = np.empty((n, 3, 5), dtype=int)
    cols_d[:, :, 0] = 3 * (kk[:, None] + 1) + np.arange(3)[None, :]
    cols_d[:, :, 1:4] = 3 * kk[:, None, None] + np.arange(3)[None, None, :]
    cols_d[:, :, 4] = iu + kk[:, None]
    rows_p = np.repeat(np.arange(3 * n, 3 * n + 3), 4)
    cols_p = np.array([[3 * n + i, i, it + 2 + i, it + 5 + i] for i in range(3)]).ravel()
    vals_p = np.tile([1.0, -1.0, -1.0, 1.0], 3)
    return _LP(n, iu, it, nv, cost, band, band_rhs, rows_d, cols_d, rows_p, cols_p, vals_p)


def _start_guess(k_rho: float, rho_day: float, rho_night: float, n: int, n_day: int, max_rate_m_s: float,
                 min_length_m: float, max_length_m: float, theta_guess_rad: float,
                 start: PeriodicOrbit | None) -> tuple[np.ndarray, np.ndarray]:
    """(x_0, u) to start from: ``start``'s schedule when it has the same steps, else the equilibrium guess."""
    if start is not None and start.u_m_s.size == n and start.n_day == n_day:
        return start.x[0].copy(), np.clip(start.feedforward_m_s, -max_rate_m_s, max_rate_m_s)
    length = k_rho * math.sqrt(rho_day * rho_night) / (3.0 * math.sin(theta_guess_rad))
    length = min(max(length, min_length_m), max_length_m)
    return np.array([theta_guess_rad, 0.0, math.log(length)]), np.zeros(n)


def _jacobians(xs: np.ndarray, u: np.ndarray, c_l: np.ndarray, h: np.ndarray,
               omega: float) -> tuple[np.ndarray, np.ndarray]:
    """(A_k, b_k) of every step map at once by finite differences: the base point and 4 perturbations."""
    eps_x, eps_u = 1e-6, 1e-5
    xp = np.repeat(xs[:-1, None, :], 5, axis=1)
    xp[:, 1:4, :] += eps_x * np.eye(3)
    up = np.repeat(u[:, None], 5, axis=1)
    up[:, 4] += eps_u
    fx = _step(xp, up, c_l[:, None], h[:, None], omega)
    a_k = np.transpose((fx[:, 1:4, :] - fx[:, :1, :]) / eps_x, (0, 2, 1))  # (n, 3, 3): d x_{k+1} / d x_k
    b_k = (fx[:, 4, :] - fx[:, 0, :]) / eps_u                                # (n, 3)
    return a_k, b_k


def _reel_means(reel: ReelActuator, c: np.ndarray, dt_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(R1) on a periodic command: the mean rate of each step and its derivatives by this step's and the last one's
    command (finite differences).  The reel reaches each command within the step (the ramp of a full reversal,
    0.4 m/s at 0.05 m/s^2, is 8 s of a ~30 s step, then ~10 lag times), so the last command is its start rate."""
    eps = 1e-7

    def mean(prev: float, cmd: float, dt: float) -> float:
        reel.reset(prev)
        return reel.apply(cmd, dt)

    u, g_c, g_p = np.empty(c.size), np.empty(c.size), np.empty(c.size)
    for k in range(c.size):
        prev, cmd, dt = float(c[k - 1]), float(c[k]), float(dt_s[k])
        u[k] = mean(prev, cmd, dt)
        g_c[k] = (mean(prev, cmd + eps, dt) - u[k]) / eps
        g_p[k] = (mean(prev + eps, cmd, dt) - u[k]) / eps
    return u, g_c, g_p


def _solve_lp(lp: _LP, xs: np.ndarray, u: np.ndarray, a_k: np.ndarray, b_k: np.ndarray, radius: float,
              lam_lo: float, lam_hi: float, max_rate_m_s: float,
              reel_grad: tuple[np.ndarray, np.ndarray] | None = None) -> Any:
    """The LP of the perturbation about (``xs``, ``u``) in the trust region ``radius`` (scipy's result).

    With ``reel_grad`` = (d mean / d command, d mean / d last command) of :func:`_reel_means`, ``u`` are the
    commands and the step maps take their mean rate through the reel."""
    n, iu, it, nv = lp.n, lp.iu, lp.it, lp.nv
    vals_d = np.empty((n, 3, 5))
    vals_d[:, :, 0] = 1.0
    vals_d[:, :, 1:4] = -a_k
    vals_d[:, :, 4] = -b_k if reel_grad is None else -b_k * reel_grad[0][:, None]
    parts = [(vals_d.ravel(), lp.rows_d, lp.cols_d.ravel()), (lp.vals_p, lp.rows_p, lp.cols_p)]
    if reel_grad is not None:  # the last step's command enters this step's mean rate (periodic: step -1 is n - 1)
        kk = np.repeat(np.arange(n), 3)
        parts.append(((-b_k * reel_grad[1][:, None]).ravel(), np.arange(3 * n), iu + (kk - 1) % n))
    a_eq = sparse.coo_matrix((np.concatenate([v for v, _, _ in parts]),
                              (np.concatenate([r for _, r, _ in parts]), np.concatenate([c for _, _, c in parts]))),
                             shape=(3 * n + 3, nv)).tocsr()
    b_eq = np.concatenate([np.zeros(3 * n), xs[0] - xs[-1]])
    b_ub = np.concatenate([-xs[:-1, 0], xs[:-1, 0], lp.band_rhs])
    lo = np.full(nv, -np.inf)
    hi = np.full(nv, np.inf)
    lo[:3], hi[:3] = -radius, radius                                         # trust region on the start
    lo[2:iu:3], hi[2:iu:3] = np.maximum(lam_lo - xs[:, 2], lo[2:iu:3]), np.minimum(lam_hi - xs[:, 2], hi[2:iu:3])
    # the start's length: within the limits, at most the trust radius away (a start outside them moves in)
    lo[2] = min(max(-radius, lam_lo - xs[0, 2]), radius)
    hi[2] = max(min(radius, lam_hi - xs[0, 2]), -radius)
    lo[iu:it] = np.maximum(-max_rate_m_s - u, -4.0 * radius)                 # the rate limit, trust region
    hi[iu:it] = np.minimum(max_rate_m_s - u, 4.0 * radius)
    lo[it + 2:] = 0.0
    return linprog(lp.cost, A_ub=lp.band, b_ub=b_ub, A_eq=a_eq, b_eq=b_eq, bounds=np.column_stack([lo, hi]),
                   method="highs", options={"time_limit": LP_TIME_LIMIT_S})


def _is_schedule(xs: np.ndarray, min_length_m: float, max_length_m: float) -> bool:
    """Whether ``xs`` is a schedule: finite, periodic and within the length limits."""
    lengths = np.exp(xs[:, 2])
    return bool(np.all(np.isfinite(xs)) and np.abs(xs[-1] - xs[0]).sum() <= MAX_RESIDUAL
                and lengths.min() >= min_length_m * (1 - 1e-9) and lengths.max() <= max_length_m * (1 + 1e-9))


def periodic_optimum(k_rho: float, omega: float, rho_day: float, rho_night: float, day_arc_rad: float,
                     night_arc_rad: float, step_rad: float, max_rate_m_s: float, min_length_m: float,
                     max_length_m: float, theta_guess_rad: float, max_iter: int = 60,
                     start: PeriodicOrbit | None = None,
                     theta_band_rad: tuple[float, float] = (-math.inf, math.inf),
                     reel: ReelActuator | None = None) -> PeriodicOrbit | None:
    """Solve (P1) from the equilibrium at ``theta_guess_rad`` (or from ``start``); None when none was found.

    ``k_rho`` = C l / rho (m^4/kg), ``omega`` the orbit rate (rad/s).  The start guess holds theta at
    ``theta_guess_rad`` at the geometric-mean density with the reel still; ``start`` (an earlier schedule on
    the same arcs) warm-starts a re-solve after the densities change.  ``theta_band_rad`` keeps the angle
    within (lo, hi) (an L1 penalty like the periodicity): without it a small day/night step has schedules of
    ~0 peak to peak at many mean angles, and the search drifts among them.

    ``reel`` (a lagging, acceleration-limited reel (R1), its parameters only are read): the variables are the
    commands, |command| <= ``max_rate_m_s``, and every step holds the mean rate (R1) makes of its command after
    the last one, so the schedule pays for the travel each reversal loses (the result's ``command_m_s``).
    """
    n_day, n_night = steps_in(day_arc_rad, step_rad), steps_in(night_arc_rad, step_rad)
    n = n_day + n_night
    h = np.concatenate([np.full(n_day, day_arc_rad / n_day), np.full(n_night, night_arc_rad / n_night)])
    c_l = k_rho * np.concatenate([np.full(n_day, rho_day), np.full(n_night, rho_night)])
    x0, u = _start_guess(k_rho, rho_day, rho_night, n, n_day, max_rate_m_s, min_length_m, max_length_m,
                         theta_guess_rad, start)
    if not 0.0 < min_length_m <= max_length_m:
        return None  # no length satisfies both (the C_i guard asks for more tether than there is)
    lam_lo, lam_hi = math.log(min_length_m), math.log(max_length_m)
    lag = None if reel is None or reel.passthrough else reel.fresh()
    dt_s = h / omega

    def through_reel(cmd: np.ndarray) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
        if lag is None:
            return cmd, None
        mean, g_c, g_p = _reel_means(lag, cmd, dt_s)
        return mean, (g_c, g_p)

    u_mean, grad = through_reel(u)  # u: the commands (the rates themselves for an ideal reel)
    xs = _simulate(x0, u_mean, c_l, h, omega)
    best = _merit(xs, theta_band_rad)
    radius = 0.05
    lp = _lp_structure(n, theta_band_rad)
    iterations = 0
    for iterations in range(1, max_iter + 1):  # noqa: B007 (the count is reported)
        a_k, b_k = _jacobians(xs, u_mean, c_l, h, omega)
        res = _solve_lp(lp, xs, u, a_k, b_k, radius, lam_lo, lam_hi, max_rate_m_s, grad)
        if res.status != 0:
            radius *= 0.5
        else:
            x0_new = xs[0] + res.x[:3]
            u_new = np.clip(u + res.x[lp.iu:lp.it], -max_rate_m_s, max_rate_m_s)
            mean_new, grad_new = through_reel(u_new)
            xs_new = _simulate(x0_new, mean_new, c_l, h, omega)
            merit = _merit(xs_new, theta_band_rad)
            if merit < best - 1e-9:
                gain = best - merit
                xs, u, best = xs_new, u_new, merit
                u_mean, grad = mean_new, grad_new
                radius = min(1.5 * radius, 0.2)
                if best < GOOD_ENOUGH_RAD or (gain < 1e-6 and radius >= 0.2):
                    break
            else:
                radius *= 0.5
        if radius < 1e-4:
            break
    # a schedule only when it is one: periodic and within the limits (else the search found none from here)
    if not _is_schedule(xs, min_length_m, max_length_m):
        return None
    return PeriodicOrbit(xs, u_mean, h, n_day, (float(rho_day), float(rho_night)), iterations,
                         None if lag is None else u)
