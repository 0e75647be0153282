"""Feedback designed for a periodic schedule (P1): the periodic LQR along the orbit (no ROS).

The deviation dx = x - x*_k from the schedule's state (theta, theta', ln l) follows the linearised step maps of
(P1), dx_{k+1} = A_k dx_k + b_k du_k.  On a schedule that holds the reel at its rate limit for most of the orbit
a reel-rate correction is possible only in the few steps off the limit, so a constant gain (the H-infinity gain
of (C3) about theta_r) spends its effort where it is clipped and corrects too little where it is not.  The
periodic LQR minimises

    J = sum_k dx_k' Q dx_k + R du_k^2,   Q = diag(1/THETA_SCALE^2, 1/RATE_SCALE^2, 1/LENGTH_SCALE^2),
        R = 1 / u_max^2   (Bryson's rule: each term 1 at its scale)                                     (T1)

with b_k = 0 on the steps where the schedule's rate is at the limit (no authority the feedback can count on),
so its gains on the free steps anticipate the saturated arcs after them.  The gains K_k are the periodic
solution of the backward Riccati recursion

    P_k = Q + A_k' P_{k+1} (A_k - b_k K_k),   K_k = (R + b_k' P_{k+1} b_k)^-1 b_k' P_{k+1} A_k           (T2)

iterated over whole orbits until P_0 settles (RICCATI_ORBITS at most), and du_k = -K_k dx_k.
"""

from __future__ import annotations

import numpy as np

from tether_sim.control.entry import EntryPlan
from tether_sim.control.periodic import PeriodicOrbit, _jacobians

__all__ = ["THETA_SCALE_RAD", "periodic_lqr", "plan_lqr"]

THETA_SCALE_RAD = float(np.radians(0.1))
"""Angle deviation of (T1) that costs as much as the full reel rate: 0.1 deg, a fiftieth of the 5 deg goal."""
RATE_SCALE = 0.01
"""theta' deviation (dtheta/dPsi) of (T1): the rate at which 0.1 deg builds up in a sixth of a radian of Psi."""
LENGTH_SCALE = 0.01
"""ln l deviation of (T1): 1 % of length."""
RICCATI_ORBITS = 20
"""Most orbits of the backward recursion (T2) (it settles to 1e-9 of P in a few)."""
SATURATED = 1.0 - 1e-6
"""A step whose rate is within this fraction of the limit counts as saturated (b_k = 0 in (T2))."""


def _riccati_pass(a_k: np.ndarray, b_k: np.ndarray, p: np.ndarray, q: np.ndarray, r: float,
                  gains: np.ndarray, ps: np.ndarray | None = None) -> np.ndarray:
    """One backward pass of (T2) from P_H = ``p`` over the steps of (``a_k``, ``b_k``): fills ``gains`` (and
    ``ps``, P_k), returns P_0."""
    for k in range(a_k.shape[0] - 1, -1, -1):
        a, b = a_k[k], b_k[k]
        pb = p @ b
        kk = (pb @ a) / (r + float(b @ pb))
        gains[k] = kk
        p = q + a.T @ p @ (a - np.outer(b, kk))
        p = 0.5 * (p + p.T)
        if ps is not None:
            ps[k] = p
    return p


def _weights(max_rate_m_s: float) -> tuple[np.ndarray, float]:
    """(Q, R) of (T1)."""
    return np.diag([1.0 / THETA_SCALE_RAD**2, 1.0 / RATE_SCALE**2, 1.0 / LENGTH_SCALE**2]), 1.0 / max_rate_m_s**2


def _free(rate_m_s: np.ndarray, max_rate_m_s: float) -> np.ndarray:
    """1 on the steps whose rate is off the limit, 0 on the saturated ones (b_k = 0 there in (T2))."""
    return np.asarray(np.abs(rate_m_s) < SATURATED * max_rate_m_s, dtype=float)


def periodic_lqr(orbit: PeriodicOrbit, k_rho: float, omega: float, max_rate_m_s: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The gains K_k of (T2) for every step of ``orbit``, (N, 3) (du_k = -K_k dx_k, m/s per unit of dx), and the
    periodic P_k at the step starts, (N, 3, 3)."""
    n = orbit.u_m_s.size
    rho = np.where(np.arange(n) < orbit.n_day, orbit.rho_kg_m3[0], orbit.rho_kg_m3[1])
    a_k, b_k = _jacobians(orbit.x, orbit.u_m_s, k_rho * rho, orbit.h_rad, omega)
    b_k = b_k * _free(orbit.feedforward_m_s, max_rate_m_s)[:, None]
    q, r = _weights(max_rate_m_s)
    p = q.copy()
    gains = np.zeros((n, 3))
    ps = np.zeros((n, 3, 3))
    for _ in range(RICCATI_ORBITS):
        p_new = _riccati_pass(a_k, b_k, p, q, r, gains, ps)
        settled = np.max(np.abs(p_new - p)) <= 1e-9 * np.max(np.abs(p_new))
        p = p_new
        if settled:
            break
    return gains, ps


def plan_lqr(plan: EntryPlan, p_end: np.ndarray, omega: float, max_rate_m_s: float) -> np.ndarray:
    """The gains of (T2) along an entry plan (E2), (H, 3), from the schedule's periodic P at the plan's end."""
    a_k, b_k = _jacobians(plan.x, plan.rate_m_s, plan.c_l, plan.h_rad, omega)
    b_k = b_k * _free(plan.u_m_s, max_rate_m_s)[:, None]
    q, r = _weights(max_rate_m_s)
    gains = np.zeros((plan.u_m_s.size, 3))
    _riccati_pass(a_k, b_k, p_end, q, r, gains)
    return gains
