"""Adaptive Taylor steps for a two-level density (C constant on every arc; numba, no ROS).

Steps of order ADAPTIVE_ORDER whose length comes from the series itself (:func:`adaptive_h`, the last two
coefficients), the last step of an arc cut to end exactly at the switch; the samples are the covering step's
polynomial.  A step is scanned for crossings only when :func:`reach` (sum |u_k| h^k, a bound on how far theta
can move in it) can take theta to a horizontal.  The series, the polynomial and the root finding are those of
:mod:`tether_sim.core.integrators.taylor`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tether_sim.core.integrators.taylor import ORDER_MAX, _root, day_weight, horizontal_index, poly, series
from tether_sim.core.physics import HALF_PI, SNAP
from tether_sim.core.schedule import arc_steps

__all__ = ["ADAPTIVE_ORDER", "CROSS_ROOM", "STEP_MAX_RAD", "AD_X", "AD_XE", "AD_TH0", "AD_W0", "AD_TH1", "AD_W1",
           "AD_C", "AD_MAX", "adaptive_h", "reach", "poly_reach", "may_cross", "scan_crossings", "adaptive_step",
           "adaptive_finish", "adaptive_h_last", "adaptive_cut", "cut", "adaptive_close", "close",
           "adaptive_begin", "adaptive_to", "run_adaptive"]


ADAPTIVE_ORDER = 20
"""Taylor order of an adaptive step: the truncation term exp(-2 (n + 1)) ~ 6e-19 per step (see adaptive_h); at 19
the worst first crossing of the benchmark batch moves 3x further from a long double reference."""


_ADAPTIVE_SAFETY = math.exp(-2.0) * math.exp(-0.7 / (ADAPTIVE_ORDER - 1))


_SCAN = 16  # sample intervals of a step the crossing bound cannot exclude


CROSS_ROOM = 2 * _SCAN + 2  # crossings one adaptive step can hold (two per sample interval: touch and return)


STEP_MAX_RAD = 1.0
"""Longest adaptive step, rad: below the shortest half period of a libration (pi / sqrt(3) at C = 0), so a
step holds at most one turning point, and the crossing scan's intervals stay <= 1/16 rad."""


_LOG_STEP_MAX = math.log(STEP_MAX_RAD / _ADAPTIVE_SAFETY)


AD_X, AD_XE, AD_TH0, AD_W0, AD_TH1, AD_W1, AD_C, AD_MAX = 0, 1, 2, 3, 4, 5, 6, 7
"""Slots of an adaptive step's record (float64[8]): start and end Psi, state at both ends, its C, max |theta|."""


@njit(cache=True)
def adaptive_h(u: np.ndarray, n: int) -> float:
    """Step from the series' own convergence radius: rho = min(|u_m|^(-1/m), m = n-1, n); h = rho e^-2 e^(-0.7/(n-1)).

    The rule of Jorba & Zou (2005) as heyoka uses it: with h = rho / e^2 the truncation term (h / rho)^(n+1)
    is exp(-2 (n + 1)); the last two coefficients guard against a vanishing odd or even term.
    A series with both coefficients zero (a steady state) has no bound: STEP_MAX_RAD caps every step.
    """
    return adaptive_h_last(u[n - 1], u[n], n)


@njit(cache=True)
def adaptive_h_last(u_before_last: float, u_last: float, n: int) -> float:
    """:func:`adaptive_h` from the last two coefficients u_{n-1}, u_n themselves."""
    log_rho = math.inf  # min of the two radii, in logs: one exp instead of two powers
    a = abs(u_before_last)
    if a > 0.0:
        log_rho = -math.log(a) / (n - 1)
    b = abs(u_last)
    if b > 0.0:
        log_rho = min(log_rho, -math.log(b) / n)
    if log_rho > _LOG_STEP_MAX:
        return STEP_MAX_RAD
    return math.exp(log_rho) * _ADAPTIVE_SAFETY


@njit(cache=True)
def reach(u: np.ndarray, n: int, h: float) -> float:
    """sum_{k>=1} |u_k| h^k: a bound on |theta(x) - theta(0)| over 0 <= x <= h (exact for the polynomial)."""
    r = abs(u[n])
    for k in range(n - 1, 0, -1):
        r = r * h + abs(u[k])
    return r * h


@njit(cache=True)
def poly_reach(u: np.ndarray, n: int, h: float) -> tuple[float, float, float]:
    """theta(h), theta'(h) (as :func:`poly`) and :func:`reach` of h, in one pass over the coefficients."""
    th = u[n]
    dth = n * u[n]
    r = abs(u[n])
    for k in range(n - 1, 0, -1):
        th = th * h + u[k]
        dth = dth * h + k * u[k]
        r = r * h + abs(u[k])
    return th * h + u[0], dth, r * h


@njit(cache=True)
def may_cross(th0: float, reach_rad: float) -> bool:
    """False when a step starting at ``th0`` that moves theta by at most ``reach_rad`` meets no horizontal."""
    below = HALF_PI + math.pi * horizontal_index(th0)
    room = min(th0 - below, below + math.pi - th0)
    return not reach_rad * (1.0 + 1e-12) + 1e-14 < room


@njit(cache=True)
def scan_crossings(u: np.ndarray, n: int, h: float, th0: float, th1: float, out_x: np.ndarray,
                   out_th: np.ndarray, out_w: np.ndarray) -> int:
    """Crossings of the local horizontal inside one adaptive step that :func:`may_cross` did not exclude.

    The step is sampled at _SCAN intervals, and an interval where theta' changes sign without a change of
    :func:`horizontal_index` is checked at its turning point (a touch and return: two crossings).
    """
    k0 = horizontal_index(th0)
    m = 0
    xa = 0.0
    wa = poly(u, n, 0.0)[1]
    ka = k0
    for i in range(1, _SCAN + 1):
        xb = h * i / _SCAN
        tb, wb = poly(u, n, xb)
        if i == _SCAN:
            tb = th1
        kb = horizontal_index(tb)
        if kb != ka:
            target = HALF_PI + math.pi * max(ka, kb)
            xr = _root(u, n, xa, xb, target)
            if m < out_x.shape[0]:
                out_x[m] = xr
                out_th[m] = target
                out_w[m] = poly(u, n, xr)[1]
                m += 1
        elif wa * wb < 0.0:
            lo, hi = xa, xb
            flo = wa
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                fm = poly(u, n, mid)[1]
                if (fm > 0.0) == (flo > 0.0):
                    lo, flo = mid, fm
                else:
                    hi = mid
                if hi - lo < 1e-15 * (abs(hi) + 1.0):
                    break
            xt = 0.5 * (lo + hi)
            kt = horizontal_index(poly(u, n, xt)[0])
            if kt != ka and m + 1 < out_x.shape[0]:
                target = HALF_PI + math.pi * max(ka, kt)
                for (p, q) in ((xa, xt), (xt, xb)):
                    xr = _root(u, n, p, q, target)
                    out_x[m] = xr
                    out_th[m] = target
                    out_w[m] = poly(u, n, xr)[1]
                    m += 1
        xa, wa, ka = xb, wb, kb
    return m


@njit(cache=True)
def _turning_theta_newton(u: np.ndarray, n: int, h: float, w0: float, w1: float) -> float:
    """theta at the root of theta'(x) = 0 on [0, h] (w0, w1 of opposite signs): Newton kept in a bracket.

    Only the extremum's value is wanted, and it is second order in the root's error, so Newton
    iterations (the second derivative from the polynomial) stop at a relative step of 1e-10.
    """
    lo, hi = 0.0, h
    x = h * w0 / (w0 - w1)
    for _ in range(100):
        d1 = n * u[n]
        d2 = n * (n - 1) * u[n]
        for k in range(n - 1, 1, -1):
            d1 = d1 * x + k * u[k]
            d2 = d2 * x + k * (k - 1) * u[k]
        d1 = d1 * x + u[1]
        if d1 == 0.0:
            break
        if (d1 > 0.0) == (w0 > 0.0):
            lo = x
        else:
            hi = x
        xn = x - d1 / d2 if d2 != 0.0 else 0.5 * (lo + hi)
        if not lo <= xn <= hi:
            xn = 0.5 * (lo + hi)
        done = abs(xn - x) <= 1e-10 * abs(h) or hi - lo <= 1e-10 * abs(h)
        x = xn
        if done:
            break
    return poly(u, n, x)[0]


@njit(cache=True)
def adaptive_step(st: np.ndarray, u: np.ndarray, s: np.ndarray, co: np.ndarray, cbuf: np.ndarray, b: float,
                  x_psi: np.ndarray, x_theta: np.ndarray, x_w: np.ndarray, nx: int) -> int:
    """Build the step that starts at st[AD_X] from st[AD_TH0], st[AD_W0] with C = st[AD_C] (Eq. 1).

    Its length is :func:`adaptive_h`, cut to end exactly at ``b`` (the arc's end: a switch or the run's end);
    its end state, crossings (appended to ``x_*`` from ``nx``; the count goes on past their size) and
    max |theta| are written.  ``cbuf`` (3 x CROSS_ROOM) is scratch for the step's crossings.
    Returns the new crossing count.
    """
    series(st[AD_TH0], st[AD_W0], st[AD_C], ADAPTIVE_ORDER, u, s, co)
    return adaptive_finish(st, u, cbuf, b, x_psi, x_theta, x_w, nx)


@njit(cache=True)
def adaptive_finish(st: np.ndarray, u: np.ndarray, cbuf: np.ndarray, b: float, x_psi: np.ndarray,
                    x_theta: np.ndarray, x_w: np.ndarray, nx: int) -> int:
    """:func:`adaptive_step` once ``u`` holds the series of its start (the batch's lanes build four at once)."""
    h = adaptive_cut(st, adaptive_h(u, ADAPTIVE_ORDER), b)
    th1, w1, r = poly_reach(u, ADAPTIVE_ORDER, h)
    return adaptive_close(st, u, cbuf, h, th1, w1, r, x_psi, x_theta, x_w, nx)


@njit(cache=True)
def adaptive_cut(st: np.ndarray, h: float, b: float) -> float:
    """The step's length: ``h`` from st[AD_X], cut to end exactly at the arc's end ``b`` when it would reach it
    (also a non-finite ``h``: it ends the arc); st[AD_XE] set to the step's end."""
    h, st[AD_XE] = cut(st[AD_X], h, b)
    return h


@njit(cache=True, inline="always")
def cut(x: float, h: float, b: float) -> tuple[float, float]:
    """(length, end) of a step of length ``h`` from ``x`` cut to end exactly at the arc's end ``b`` when it would
    reach it (also a non-finite ``h``: it ends the arc)."""
    if not x + h < b - SNAP:
        return b - x, b
    return h, x + h


@njit(cache=True)
def adaptive_close(st: np.ndarray, u: np.ndarray, cbuf: np.ndarray, h: float, th1: float, w1: float, r: float,
                   x_psi: np.ndarray, x_theta: np.ndarray, x_w: np.ndarray, nx: int) -> int:
    """The rest of :func:`adaptive_finish` once the step's length and :func:`poly_reach` are known: end state,
    crossings, max |theta| (:func:`close`)."""
    st[AD_TH1] = th1
    st[AD_W1] = w1
    nx, st[AD_MAX] = close(u, cbuf, st[AD_X], h, st[AD_TH0], st[AD_W0], th1, w1, r, st[AD_MAX], x_psi, x_theta, x_w,
                           nx)
    return nx


@njit(cache=True, inline="always")
def close(u: np.ndarray, cbuf: np.ndarray, x: float, h: float, th0: float, w0: float, th1: float, w1: float,
          r: float, mx: float, x_psi: np.ndarray, x_theta: np.ndarray, x_w: np.ndarray, nx: int) -> tuple[int, float]:
    """(crossing count, max |theta|) after the step of length ``h`` from ``x`` (state th0, w0 to th1, w1, reach
    ``r``): its crossings appended to ``x_*`` from ``nx`` (the count goes on past their size), ``mx`` raised
    to its max |theta|.  ``cbuf`` (3 x CROSS_ROOM) is scratch for the step's crossings."""
    n = ADAPTIVE_ORDER
    if may_cross(th0, r):  # the exact exclusion: most steps stop here
        cx, cth, cw = cbuf[0], cbuf[1], cbuf[2]
        m = scan_crossings(u, n, h, th0, th1, cx, cth, cw)
        for q in range(m):
            if nx < x_psi.shape[0]:
                x_psi[nx] = x + cx[q]
                x_theta[nx] = cth[q]
                x_w[nx] = cw[q]
            nx += 1
    if w0 * w1 < 0.0 and abs(th0) + r > mx:  # a turning point inside the step that may set a new max |theta|
        mx = max(mx, abs(_turning_theta_newton(u, n, h, w0, w1)))
    return nx, max(mx, abs(th1))


@njit(cache=True)
def adaptive_begin(st: np.ndarray, u: np.ndarray, s: np.ndarray, co: np.ndarray, cbuf: np.ndarray, psi: float,
                   theta: float,
                   w: float, c: float, b: float, x_psi: np.ndarray, x_theta: np.ndarray, x_w: np.ndarray,
                   nx: int) -> int:
    """Start an arc (or restart after a state set from outside) at ``psi`` with C = ``c``: its first step."""
    st[AD_X] = psi
    st[AD_TH0] = theta
    st[AD_W0] = w
    st[AD_C] = c
    st[AD_MAX] = max(st[AD_MAX], abs(theta))
    return adaptive_step(st, u, s, co, cbuf, b, x_psi, x_theta, x_w, nx)


@njit(cache=True)
def adaptive_to(st: np.ndarray, u: np.ndarray, s: np.ndarray, co: np.ndarray, cbuf: np.ndarray, psi: float, b: float,
                x_psi: np.ndarray, x_theta: np.ndarray, x_w: np.ndarray, nx: int) -> tuple[float, float, int]:
    """(theta, theta', crossings) at ``psi`` on the arc ending at ``b``: steps on until one covers ``psi``.

    theta at ``psi`` is the covering step's polynomial (the samples of a fixed grid come from the steps, not
    the other way round); at the arc's end it is the last step's end state, which starts the next arc.
    """
    while psi > st[AD_XE] and st[AD_XE] < b:
        st[AD_X] = st[AD_XE]
        st[AD_TH0] = st[AD_TH1]
        st[AD_W0] = st[AD_W1]
        nx = adaptive_step(st, u, s, co, cbuf, b, x_psi, x_theta, x_w, nx)
    if psi >= b:
        return st[AD_TH1], st[AD_W1], nx
    th, w = poly(u, ADAPTIVE_ORDER, psi - st[AD_X])
    return th, w, nx


@njit(cache=True)
def run_adaptive(theta: float, w: float, psi0: float, psi_end: float, psi1: float, c_day: float, c_night: float,
                 step: float, record: bool, out_psi: np.ndarray, out_theta: np.ndarray, out_w: np.ndarray,
                 x_psi: np.ndarray, x_theta: np.ndarray, x_w: np.ndarray) -> tuple[int, int, float, float, float]:
    """:func:`run` of a two-level density (C constant on each arc) with adaptive steps cut at the switches.

    The samples (when ``record``) are those of :func:`run`: each arc cut into
    :func:`~tether_sim.core.schedule.steps_in` equal intervals <= ``step``, theta and theta' there from the
    polynomial of the adaptive step covering them.
    """
    n = ADAPTIVE_ORDER
    u = np.empty(ORDER_MAX + 2)
    s = np.empty(ORDER_MAX + 2)
    co = np.empty(ORDER_MAX + 2)
    cbuf = np.empty((3, CROSS_ROOM))
    if record:
        out_psi[0] = psi0
        out_theta[0] = theta
        out_w[0] = w
    i = 1
    nx = 0
    mx = abs(theta)
    psi = psi0
    # the steps of adaptive_begin / adaptive_step with the step's record in locals (the same operations in the
    # same order as the Stepper's, without a round trip through memory on the chain from one step to the next)
    while psi < psi_end - SNAP:
        b, nsteps = arc_steps(psi, psi_end, psi1, step)
        hs = (b - psi) / nsteps
        c = c_night + (c_day - c_night) * day_weight(psi + 0.5 * hs, psi1, 0.0)
        mx = max(mx, abs(theta))
        x = psi
        j = 1  # the next sample of the arc (the samples of adaptive_to, evaluated step by step)
        while True:
            series(theta, w, c, n, u, s, co)
            h, xe = cut(x, adaptive_h(u, n), b)
            th1, w1, r = poly_reach(u, n, h)
            nx, mx = close(u, cbuf, x, h, theta, w, th1, w1, r, mx, x_psi, x_theta, x_w, nx)
            if record:
                while j < nsteps:
                    p = psi + j * hs
                    if p > xe:
                        break
                    th, wj = poly(u, n, p - x)
                    out_psi[i] = p
                    out_theta[i] = th
                    out_w[i] = wj
                    i += 1
                    j += 1
            theta = th1
            w = w1
            if xe >= b:
                break
            x = xe
        if record:
            out_psi[i] = b
            out_theta[i] = theta
            out_w[i] = w
            i += 1
        psi = b
    return i, nx, theta, w, mx
