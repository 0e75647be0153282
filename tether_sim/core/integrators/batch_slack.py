"""The slack event in a batch of paper-model runs (numba, no ROS).

A batch member reports the slack tether as its single run does
(:func:`~tether_sim.core.integrators.taylor_run.first_slack` on the run's samples, as
:meth:`~tether_sim.core.simulation.Simulation.run`): it stops at the first zero of the tension ratio

    g = T / (m omega^2 l) = (1 + theta')^2 + 3 cos^2(theta) - 1 + C sin(theta)      (Eq. E3, phi = 0, l' = 0)

with its crossings up to there, the state there and max |theta| up to there.

The lanes of :mod:`~tether_sim.core.integrators.taylor_lanes` do not record samples.  Every adaptive step is
certified taut from its series instead (:func:`step_taut`, a few operations: the bound of the crossing
exclusion, for g); a member with a step the bound cannot certify (g may come within TAUT_MARGIN of 0 there)
is run again whole by :func:`single_with_slack`: the single run with its samples and their slack search.  So
every member equals its single run to the bit, slack or taut, and the rerun costs only the members that come
near a slack tether.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tether_sim.core.integrators.taylor import MAX_CROSSINGS_BATCH, TWO_PI
from tether_sim.core.integrators.taylor_adaptive import ADAPTIVE_ORDER
from tether_sim.core.integrators.taylor_run import first_slack, run

__all__ = ["TAUT_MARGIN", "step_taut", "single_with_slack"]

TAUT_MARGIN = 1e-9
"""Lower bound of g over a step above which the step is taut for the single run's search too (its fresh Taylor
steps and the lanes' polynomials agree to ~1e-16; the truncated sin and cos series to ~1e-17)."""


@njit(cache=True)
def _w_square_min(lo: float, hi: float) -> float:
    """min of (1 + w)^2 over lo <= w <= hi."""
    if lo <= -1.0 <= hi:
        return 0.0
    return min((1.0 + lo) * (1.0 + lo), (1.0 + hi) * (1.0 + hi))


@njit(cache=True)
def step_taut(u: np.ndarray, s: np.ndarray, co: np.ndarray, q: int, h: float, c: float, w1: float,
              reach_rad: float) -> bool:
    """True when g > TAUT_MARGIN on the whole adaptive step of column ``q`` (length ``h``, constant ``c``).

    ``u``, ``s``, ``co``: the series of theta, sin theta, cos theta (rows = orders, a column per lane, as
    :func:`~tether_sim.core.integrators.taylor_lanes.series_lanes` builds them); ``w1`` theta' at the step's end,
    ``reach_rad`` the step's :func:`~tether_sim.core.integrators.taylor_adaptive.reach`.  First bound (no loop):
    |theta - theta_0| <= reach bounds cos and sin, |theta''| <= |C| + 3/2 (Eq. 1) bounds theta' between both ends;
    second, when the first cannot tell: the reaches of the cos, sin and theta' series themselves.
    """
    w0 = u[1, q]
    s0 = s[0, q]
    c0 = co[0, q]
    ca = abs(c)
    a = ca + 1.5
    w_lo = 0.5 * (w0 + w1 - a * h)
    w_hi = 0.5 * (w0 + w1 + a * h)
    cos_lo = max(0.0, abs(c0) - reach_rad)
    g_lo = _w_square_min(w_lo, w_hi) + 3.0 * cos_lo * cos_lo - 1.0 + c * s0 - ca * reach_rad
    if g_lo > TAUT_MARGIN:
        return True
    n = ADAPTIVE_ORDER
    rw = n * abs(u[n, q])
    for k in range(n - 1, 1, -1):
        rw = rw * h + k * abs(u[k, q])
    rw *= h
    m = n - 2  # the sin and cos series hold orders 0 .. n - 2
    rs = abs(s[m, q])
    rc = abs(co[m, q])
    for k in range(m - 1, 0, -1):
        rs = rs * h + abs(s[k, q])
        rc = rc * h + abs(co[k, q])
    rs *= h
    rc *= h
    cos_lo = max(0.0, abs(c0) - min(rc, reach_rad))
    g_lo = (_w_square_min(max(w_lo, w0 - rw), min(w_hi, w0 + rw)) + 3.0 * cos_lo * cos_lo - 1.0 + c * s0
            - ca * min(rs, reach_rad))
    return g_lo > TAUT_MARGIN


@njit(cache=True)
def _cut(x_psi: np.ndarray, nx: int, psi_s: float) -> tuple[float, int]:
    """(first crossing, crossings) of those at or before ``psi_s`` among the first ``nx`` of ``x_psi``."""
    m = 0
    for j in range(min(nx, x_psi.shape[0])):
        if x_psi[j] <= psi_s:
            m += 1
    return (x_psi[0] if m > 0 else np.nan), m


@njit(cache=True)
def single_with_slack(theta: float, w: float, psi0: float, psi_end: float, psi1: float, c_day: float,
                      c_night: float, width: float, step: float) -> tuple[float, int, float, float, float, float]:
    """One trajectory as :meth:`Simulation.run` gives it on the paper's model: (first crossing Psi (NaN: none),
    crossings, theta, theta', max |theta|, slack Psi (NaN: taut)).

    With a slack event (the first zero of g, :func:`~tether_sim.core.integrators.taylor_run.first_slack`;
    Psi0 itself when g <= 0 at the start) the run ends there: crossings up to it, the state at it, max |theta|
    up to it.
    """
    span = max(psi_end - psi0, 0.0)
    m = int(math.ceil(span / step)) + 2 * (int(span / TWO_PI) + 2) + 2
    ps, th, ww = np.empty(m), np.empty(m), np.empty(m)
    xp, xt, xw = np.empty(MAX_CROSSINGS_BATCH), np.empty(MAX_CROSSINGS_BATCH), np.empty(MAX_CROSSINGS_BATCH)
    n, nx, th1, w1, mx = run(theta, w, psi0, psi_end, psi1, c_day, c_night, width, step, True, ps, th, ww, xp, xt,
                             xw)
    i, x, th_s, w_s, mx_s = first_slack(ps, th, ww, n, psi1, c_day, c_night, width)
    if i < 0:
        return (xp[0] if nx > 0 else np.nan), nx, th1, w1, mx, np.nan
    psi_s = ps[i] + x
    if nx > MAX_CROSSINGS_BATCH and xp[MAX_CROSSINGS_BATCH - 1] <= psi_s:  # more crossings before the event
        xp, xt, xw = np.empty(nx), np.empty(nx), np.empty(nx)
        run(theta, w, psi0, psi_end, psi1, c_day, c_night, width, step, False, ps, th, ww, xp, xt, xw)
    first, count = _cut(xp, nx, psi_s)
    return first, count, th_s, w_s, mx_s, psi_s
