"""Whole runs on the Taylor kernels: one trajectory (either step rule) and batches of them (numba, no ROS).

A two-level density takes the adaptive steps of :mod:`tether_sim.core.integrators.taylor_adaptive`, a smooth
blend the fixed steps of :func:`tether_sim.core.integrators.taylor.run_fixed`.

The slack tether on the paper's model (:func:`slack_in_step`, :func:`first_slack`): the tension of Eq. (E3)
with phi = 0 and a constant length is T = m omega^2 l g with

    g = (1 + theta')^2 + 3 cos^2(theta) - 1 + C sin(theta),

and the first zero of g is the slack event.  A step is certified taut without integrating when
min(g(start), g(end)) > h^2 M / 8, M a bound on |g''| from Eq. (1) (the error bound of the linear
interpolant); any other step is bisected on fresh Taylor steps from its start, left half first, until each
piece is certified or narrower than the resolution (g'' M bound below SLACK_TOL), and the first piece where g
falls to 0 gives the root by the Illinois method on the same fresh steps (|dPsi| < 1e-15 (1 + |Psi|)).  So a
dip of g deeper than SLACK_TOL anywhere in a step is found, and the event carries the integrator's accuracy.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from tether_sim.core.integrators.taylor import (
    MAX_CROSSINGS_BATCH,
    ORDER_MAX,
    day_weight,
    order_for,
    run_fixed,
    taylor_step,
)
from tether_sim.core.integrators.taylor_adaptive import run_adaptive

# numba keys the disk cache of a function on its own file's stamp only: after a change to a kernel called from
# here (taylor.py, taylor_adaptive.py), clear __pycache__/*.nbi and *.nbc, or these run the cached old code

__all__ = ["run", "run_batch", "run_batch_threads", "tension_ratio", "slack_in_step", "first_slack", "SLACK_TOL"]

SLACK_TOL = 1e-10
"""Depth of a dip of g = T / (m omega^2 l) between two integration points below which the slack search stops
looking (a tension that dips to -1e-10 m omega^2 l and recovers inside one piece may pass as taut)."""
_SLACK_PIECES = 16  # a step with g <= 0 at its end is cut to pieces of h/16 before the root is polished
_SLACK_STACK = 128


@njit(cache=True)
def run(theta: float, w: float, psi0: float, psi_end: float, psi1: float, c_day: float, c_night: float,
        width: float, step: float, record: bool, out_psi: np.ndarray, out_theta: np.ndarray,
        out_w: np.ndarray, x_psi: np.ndarray, x_theta: np.ndarray, x_w: np.ndarray
        ) -> tuple[int, int, float, float, float]:
    """Integrate one trajectory from ``psi0`` to ``psi_end`` (rad).

    Writes the samples to ``out_*`` when ``record`` (index 0 is the initial state; then every point of the
    schedule: each arc between switches cut into :func:`~tether_sim.core.schedule.steps_in` equal intervals
    <= ``step``) and up to
    ``len(x_psi)`` horizontal crossings to ``x_*``.
    Returns (samples written, crossings found, theta, theta', max |theta|).  A two-level density
    (``width`` 0: C constant on each arc) takes adaptive steps (:func:`run_adaptive`, same samples); a smooth
    blend the schedule's fixed steps (:func:`run_fixed`), each with the density at its midpoint.
    """
    if width == 0.0:
        return run_adaptive(theta, w, psi0, psi_end, psi1, c_day, c_night, step, record, out_psi, out_theta,
                            out_w, x_psi, x_theta, x_w)
    return run_fixed(theta, w, psi0, psi_end, psi1, c_day, c_night, width, step, record, out_psi, out_theta,
                     out_w, x_psi, x_theta, x_w)


@njit(cache=True)
def _batch_one(k: int, theta0: np.ndarray, w0: np.ndarray, psi0: np.ndarray, psi_end: np.ndarray,
               psi1: np.ndarray, c_day: np.ndarray, c_night: np.ndarray, width: np.ndarray, step: np.ndarray,
               first_psi: np.ndarray, n_cross: np.ndarray, theta_end: np.ndarray, w_end: np.ndarray,
               max_abs: np.ndarray) -> None:
    """Trajectory ``k`` of a batch: the very :func:`run` of a single trajectory, without samples."""
    dummy = np.empty(1)
    x_psi = np.empty(MAX_CROSSINGS_BATCH)
    x_theta = np.empty(MAX_CROSSINGS_BATCH)
    x_w = np.empty(MAX_CROSSINGS_BATCH)
    _, nx, th, w, mx = run(theta0[k], w0[k], psi0[k], psi_end[k], psi1[k], c_day[k], c_night[k], width[k],
                           step[k], False, dummy, dummy, dummy, x_psi, x_theta, x_w)
    first_psi[k] = x_psi[0] if nx > 0 else np.nan
    n_cross[k] = nx
    theta_end[k] = th
    w_end[k] = w
    max_abs[k] = mx


@njit(cache=True)
def run_batch(theta0: np.ndarray, w0: np.ndarray, psi0: np.ndarray, psi_end: np.ndarray, psi1: np.ndarray,
              c_day: np.ndarray, c_night: np.ndarray, width: np.ndarray, step: np.ndarray,
              first_psi: np.ndarray, n_cross: np.ndarray, theta_end: np.ndarray, w_end: np.ndarray,
              max_abs: np.ndarray) -> None:
    """:func:`run` over many parameter sets, one after another (safe inside worker processes and threads)."""
    for k in range(theta0.shape[0]):
        _batch_one(k, theta0, w0, psi0, psi_end, psi1, c_day, c_night, width, step, first_psi, n_cross,
                   theta_end, w_end, max_abs)


@njit(cache=True, parallel=True)
def run_batch_threads(theta0: np.ndarray, w0: np.ndarray, psi0: np.ndarray, psi_end: np.ndarray,
                      psi1: np.ndarray, c_day: np.ndarray, c_night: np.ndarray, width: np.ndarray,
                      step: np.ndarray, first_psi: np.ndarray, n_cross: np.ndarray, theta_end: np.ndarray,
                      w_end: np.ndarray, max_abs: np.ndarray) -> None:
    """:func:`run_batch` spread over the machine's cores by numba threads (same results, element by element).

    Call it from one thread at a time: numba's default threading layer is not re-entrant.
    """
    for k in prange(theta0.shape[0]):
        _batch_one(k, theta0, w0, psi0, psi_end, psi1, c_day, c_night, width, step, first_psi, n_cross,
                   theta_end, w_end, max_abs)


@njit(cache=True)
def tension_ratio(theta: float, w: float, c: float) -> float:
    """g = T / (m omega^2 l) on the paper's model: Eq. (E3) with phi = 0, l' = 0 (> 0: taut)."""
    ct = math.cos(theta)
    return (1.0 + w) * (1.0 + w) + 3.0 * ct * ct - 1.0 + c * math.sin(theta)


@njit(cache=True)
def _g_second_bound(w0: float, w1: float, c: float, h: float) -> float:
    """A bound M on |g''| over a step (' = d/dPsi, Eq. 1: |theta''| <= |C| + 3, so |theta'| <= W on the step)."""
    a = abs(c) + 3.0
    ww = max(abs(w0), abs(w1)) + a * abs(h)
    return 2.0 * a * a + 2.0 * (1.0 + ww) * ww * (abs(c) + 6.0) + a * (abs(c) + 6.0) + ww * ww * (abs(c) + 12.0)


@njit(cache=True)
def _state_at(theta: float, w: float, c: float, x: float, u: np.ndarray, s: np.ndarray, co: np.ndarray,
              cx: np.ndarray, xs: np.ndarray) -> tuple[float, float, float]:
    """(theta, theta', max |theta|) a fresh Taylor step of length ``x`` from (theta, theta') reaches."""
    if x == 0.0:
        return theta, w, abs(theta)
    th, ww, _, mx = taylor_step(theta, w, c, x, order_for(x), 0.0, u, s, co, cx, cx, cx, xs, xs, xs, 0,
                                abs(theta))
    return th, ww, mx


@njit(cache=True)
def _polish(theta: float, w: float, c: float, lo: float, hi: float, glo: float, ghi: float, u: np.ndarray,
            s: np.ndarray, co: np.ndarray, cx: np.ndarray, xs: np.ndarray) -> float:
    """The zero of g in [lo, hi] (g(lo) > 0 >= g(hi)): Illinois on fresh Taylor steps from the step start."""
    side = 0
    x = hi
    for _ in range(100):
        x = (lo * ghi - hi * glo) / (ghi - glo) if ghi != glo else 0.5 * (lo + hi)
        if not lo < x < hi:
            x = 0.5 * (lo + hi)
        th, ww, _ = _state_at(theta, w, c, x, u, s, co, cx, xs)
        gx = tension_ratio(th, ww, c)
        if gx <= 0.0:
            hi, ghi = x, gx
            if side == 1:
                glo *= 0.5
            side = 1
        else:
            lo, glo = x, gx
            if side == -1:
                ghi *= 0.5
            side = -1
        if gx == 0.0 or hi - lo < 1e-15 * (1.0 + abs(hi)):
            break
    return hi


@njit(cache=True)
def slack_in_step(theta: float, w: float, c: float, h: float, theta1: float, w1: float
                  ) -> tuple[float, float, float, float]:
    """The first slack point of a paper-model step of length ``h`` with constant C from (theta, theta') to
    (theta1, w1): (offset, theta, theta', max |theta| up to there), or offset -1 when the step stays taut.

    The offset is the first zero of g (:func:`tension_ratio`, not past h); 0 when the step starts slack."""
    g0 = tension_ratio(theta, w, c)
    if not g0 > 0.0:
        return 0.0, theta, w, abs(theta)
    g1 = tension_ratio(theta1, w1, c)
    m = _g_second_bound(w, w1, c, h)
    if min(g0, g1) > h * h * m / 8.0:
        return -1.0, theta, w, 0.0  # certified taut: the usual case, no integration
    u = np.empty(ORDER_MAX + 2)
    s = np.empty(ORDER_MAX + 2)
    co = np.empty(ORDER_MAX + 2)
    cx = np.empty(2)
    xs = np.empty(1)
    stack = np.empty((_SLACK_STACK, 4))
    stack[0, 0], stack[0, 1], stack[0, 2], stack[0, 3] = 0.0, h, g0, g1
    top = 1
    piece = h / _SLACK_PIECES
    while top > 0:
        top -= 1
        lo, hi, glo, ghi = stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3]
        width = hi - lo
        bound = width * width * m / 8.0
        if ghi <= 0.0 and (width <= piece or top + 2 >= _SLACK_STACK):
            x = _polish(theta, w, c, lo, hi, glo, ghi, u, s, co, cx, xs)
            th, ww, mx = _state_at(theta, w, c, x, u, s, co, cx, xs)
            return x, th, ww, mx
        if ghi > 0.0 and (min(glo, ghi) > bound or bound < SLACK_TOL or top + 2 >= _SLACK_STACK):
            continue  # taut on this piece (or any dip shallower than SLACK_TOL)
        mid = lo + 0.5 * width
        th, ww, _ = _state_at(theta, w, c, mid, u, s, co, cx, xs)
        gm = tension_ratio(th, ww, c)
        stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3] = mid, hi, gm, ghi  # right half later
        stack[top + 1, 0], stack[top + 1, 1], stack[top + 1, 2], stack[top + 1, 3] = lo, mid, glo, gm
        top += 2
    return -1.0, theta, w, 0.0


@njit(cache=True)
def first_slack(psi: np.ndarray, theta: np.ndarray, w: np.ndarray, n: int, psi1: float, c_day: float,
                c_night: float, width: float) -> tuple[int, float, float, float, float]:
    """The slack event of a recorded paper-model run (the samples of :func:`run`; each interval's C as the run
    took it, the density at its midpoint): (index of the sample starting the step that holds it, offset from
    there, theta, theta', max |theta| of the run up to the event), or index -1 when the tether stays taut.

    The screen of :func:`slack_in_step` written out for any C between c_day and c_night (g = base + C sin theta,
    each sample's sin and cos once); a step it cannot certify goes to :func:`slack_in_step` with its own C."""
    c_lo, c_hi = min(c_day, c_night), max(c_day, c_night)
    c_abs = max(abs(c_day), abs(c_night))
    ct = math.cos(theta[0])
    base1 = (1.0 + w[0]) * (1.0 + w[0]) + 3.0 * ct * ct - 1.0
    sin1 = math.sin(theta[0])
    for i in range(n - 1):
        base0, sin0 = base1, sin1
        ct = math.cos(theta[i + 1])
        base1 = (1.0 + w[i + 1]) * (1.0 + w[i + 1]) + 3.0 * ct * ct - 1.0
        sin1 = math.sin(theta[i + 1])
        h = psi[i + 1] - psi[i]
        g_lo = min(base0 + (c_lo if sin0 > 0.0 else c_hi) * sin0, base1 + (c_lo if sin1 > 0.0 else c_hi) * sin1)
        if g_lo > h * h * _g_second_bound(w[i], w[i + 1], c_abs, h) / 8.0:
            continue
        c = c_night + (c_day - c_night) * day_weight(psi[i] + 0.5 * h, psi1, width)
        x, th, ww, _ = slack_in_step(theta[i], w[i], c, h, theta[i + 1], w[i + 1])
        if x >= 0.0:
            return i, x, th, ww, _max_abs_to(psi, theta, w, i, x, psi1, c_day, c_night, width)
    return -1, 0.0, 0.0, 0.0, 0.0


@njit(cache=True)
def _max_abs_to(psi: np.ndarray, theta: np.ndarray, w: np.ndarray, k: int, x: float, psi1: float, c_day: float,
                c_night: float, width: float) -> float:
    """max |theta| from the start to ``x`` past sample ``k``: the samples and the turning points between them."""
    u = np.empty(ORDER_MAX + 2)
    s = np.empty(ORDER_MAX + 2)
    co = np.empty(ORDER_MAX + 2)
    cx = np.empty(2)
    xs = np.empty(1)
    mx = 0.0
    for i in range(k + 1):
        mx = max(mx, abs(theta[i]))
        h = psi[i + 1] - psi[i] if i < k else x
        if i < k and w[i] * w[i + 1] >= 0.0:
            continue
        c = c_night + (c_day - c_night) * day_weight(psi[i] + 0.5 * (psi[i + 1] - psi[i]), psi1, width)
        mx = max(mx, _state_at(theta[i], w[i], c, h, u, s, co, cx, xs)[2])
    return mx
