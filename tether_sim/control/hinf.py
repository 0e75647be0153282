"""Discrete-time H-infinity state feedback by the game Riccati equation (python-control / slycot).

For the sampled plant

    x_{k+1} = A x_k + B1 w_k + B2 u_k,    z_k = C1 x_k + D11 w_k + D12 u_k,

a static state feedback u_k = K x_k with ||T_zw||_inf < gamma exists when the
discrete algebraic Riccati equation with the indefinite weight

    X = A'XA + C1'C1 - L' R^-1 L,   R = D'D + diag(-gamma^2 I, 0) + B'XB,
    L = B'XA + D'C1,   B = [B1 B2],  D = [D11 D12]                        (H1)

has a stabilising solution X >= 0 with R22 = D12'D12 + B2'XB2 > 0 and
R11 - R12 R22^-1 R21 < 0 (the disturbance player's block is negative: the
game has a saddle point).  The state-feedback gain is the minimiser of the
quadratic form after the maximising w is substituted (u is chosen before w is
revealed, so it must not use w):

    K = -(R22 - R21 R11^-1 R12)^-1 (L2 - R21 R11^-1 L1).                   (H2)

This is the Riccati approach of the worst-case frame (Riccati inequality of
the robust H-infinity problem, applied with equality); (H1) is solved by
:func:`control.dare` (slycot's SG02AD, which accepts the indefinite R), and
every gain is checked a posteriori by computing the closed-loop H-infinity
norm with :func:`control.norm` (slycot AB13DD), an independent algorithm.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

__all__ = ["HinfResult", "hinf_state_feedback", "min_gamma", "closed_loop_norm"]


@dataclass(frozen=True)
class HinfResult:
    """An H-infinity state-feedback synthesis: gamma, gain, Riccati solution and the measured closed-loop norm."""
    gamma: float
    gain: np.ndarray
    """K of (H2), shape (n_u, n_x): u = K x."""
    riccati: np.ndarray
    norm: float
    """The closed-loop ||T_zw||_inf measured by control.norm (must be < gamma)."""


def closed_loop_norm(a: np.ndarray, b1: np.ndarray, b2: np.ndarray, c1: np.ndarray, d11: np.ndarray,
                     d12: np.ndarray, k: np.ndarray, dt: float = 1.0) -> float:
    """||T_zw||_inf of the loop closed by u = K x (discrete, sampling ``dt``), by control.norm."""
    sys = control.ss(a + b2 @ k, b1, c1 + d12 @ k, d11, dt)
    return float(control.norm(sys, p="inf"))


def hinf_state_feedback(a: np.ndarray, b1: np.ndarray, b2: np.ndarray, c1: np.ndarray, d11: np.ndarray,
                        d12: np.ndarray, gamma: float) -> HinfResult | None:
    """Solve (H1) at ``gamma``; the gain (H2), or None when gamma is not achievable."""
    nw = b1.shape[1]
    b = np.hstack([b1, b2])
    d = np.hstack([d11, d12])
    r = d.T @ d
    r[:nw, :nw] -= gamma**2 * np.eye(nw)
    q = c1.T @ c1
    s = c1.T @ d
    try:
        x, _, _ = control.dare(a, b, q, r, s, method="slycot")
    except Exception:  # no stabilising solution (eigenvalues on the unit circle, singular pencil)
        return None
    x = 0.5 * (x + x.T)
    if not np.all(np.isfinite(x)) or np.min(np.linalg.eigvalsh(x)) < -1e-9 * max(1.0, np.max(np.abs(x))):
        return None
    rr = r + b.T @ x @ b
    ll = b.T @ x @ a + d.T @ c1
    r11, r12, r21, r22 = rr[:nw, :nw], rr[:nw, nw:], rr[nw:, :nw], rr[nw:, nw:]
    if np.max(np.linalg.eigvalsh(r11)) >= 0:
        return None  # the disturbance block must be negative definite for the saddle point
    schur_u = r22 - r21 @ np.linalg.solve(r11, r12)
    if np.min(np.linalg.eigvalsh(0.5 * (schur_u + schur_u.T))) <= 0:
        return None
    k = -np.linalg.solve(schur_u, ll[nw:] - r21 @ np.linalg.solve(r11, ll[:nw]))
    if np.max(np.abs(np.linalg.eigvals(a + b2 @ k))) >= 1.0:
        return None
    norm = closed_loop_norm(a, b1, b2, c1, d11, d12, k)
    if not norm < gamma * (1 + 1e-6):
        return None
    return HinfResult(float(gamma), k, x, norm)


def min_gamma(a: np.ndarray, b1: np.ndarray, b2: np.ndarray, c1: np.ndarray, d11: np.ndarray, d12: np.ndarray,
              lo: float = 1e-3, hi: float = 1e4, rel_tol: float = 1e-3) -> float | None:
    """Smallest achievable gamma of (H1) by bisection on a log scale (None: not even ``hi``)."""
    if hinf_state_feedback(a, b1, b2, c1, d11, d12, hi) is None:
        return None
    while hi / lo > 1 + rel_tol:
        mid = (lo * hi) ** 0.5
        if hinf_state_feedback(a, b1, b2, c1, d11, d12, mid) is None:
            lo = mid
        else:
            hi = mid
    return hi
