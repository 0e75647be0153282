"""The compiled step maps of (C1): the rollouts of every reel-schedule plan (no ROS).

(P1) and (E2) of control/periodic.py and control/entry.py, (M1) of control/mpc.py, (P2) of control/clairvoyant.py
and (P3) of control/causal.py.  Their rollouts are sequential: an mpc plan makes ~1e4 short ones per 8-orbit run,
(P2) two of the whole history per SLP iteration, which in plain Python are ~30 % of an mpc run.  The arithmetic is that
of control/periodic.py's vectorised ``_step`` (used for the Jacobians), in the same order, so a rollout here and
``_step`` on one state give the same bits.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["RK4_SUBSTEPS", "_simulate"]

RK4_SUBSTEPS = 4
"""RK4 substeps per schedule step (2 deg): the step map to ~1e-10 rad, far below what the LP resolves."""


@njit(cache=True)
def _simulate(x0: np.ndarray, u: np.ndarray, c_l: np.ndarray, h: np.ndarray, omega: float) -> np.ndarray:
    """The states at every step end from ``x0`` on (C1): RK4_SUBSTEPS classical RK4 substeps per step, rate
    ``u`` (m/s) held over the step, ``c_l`` = k_rho rho (C times l), ``h`` the steps in Psi (rad)."""
    xs = np.empty((u.size + 1, 3))
    xs[0] = x0
    th, w, lam = x0[0], x0[1], x0[2]
    for k in range(u.size):
        uk, ck, hh = u[k], c_l[k], h[k] / RK4_SUBSTEPS
        for _ in range(RK4_SUBSTEPS):
            a1, b1, c1 = _f(th, w, lam, uk, ck, omega)
            a2, b2, c2 = _f(th + 0.5 * hh * a1, w + 0.5 * hh * b1, lam + 0.5 * hh * c1, uk, ck, omega)
            a3, b3, c3 = _f(th + 0.5 * hh * a2, w + 0.5 * hh * b2, lam + 0.5 * hh * c2, uk, ck, omega)
            a4, b4, c4 = _f(th + hh * a3, w + hh * b3, lam + hh * c3, uk, ck, omega)
            th += hh / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            w += hh / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
            lam += hh / 6.0 * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
        xs[k + 1, 0], xs[k + 1, 1], xs[k + 1, 2] = th, w, lam
    return xs


@njit(cache=True)
def _f(a: float, b: float, c: float, uk: float, ck: float, omega: float) -> tuple[float, float, float]:
    """(theta', theta'', (ln l)') of (C1) (control/model.py's ``rhs``, the same operations)."""
    length = math.exp(c)
    lr = uk / (omega * length)
    cos = math.cos(a)
    return b, ck / length * cos - 3.0 * math.sin(a) * cos - 2.0 * lr * (1.0 + b), lr
