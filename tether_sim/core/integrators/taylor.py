"""Compiled kernels of the libration integrator (numba, no ROS).

Eq. (1) with Psi = omega t as the independent variable and ' = d/dPsi::

    theta'' = cos(theta) * (C - 3 sin(theta))

is integrated by a Taylor-series method: on each step the series of theta,
sin(theta) and cos(theta) are built by the standard recurrences for sin and
cos of a series, and the step's polynomial is a dense output: the samples
are its values, and the crossings of the local horizontal (cos theta = 0)
are its roots, found by bisection and Newton on the polynomial itself.

The samples of a run are those of :mod:`tether_sim.core.schedule` (every arc
between switches cut into equal intervals no longer than the requested step,
found with its compiled rule :func:`~tether_sim.core.schedule.arc_steps`);
steps never straddle a day/night switch.  Two step rules:

- two-level density (C constant on each arc): adaptive steps of order
  ADAPTIVE_ORDER whose length comes from the series itself (:func:`adaptive_h`,
  the last two coefficients), the last step of an arc cut to end exactly at
  the switch; the samples are the covering step's polynomial.  A step is
  scanned for crossings only when :func:`reach` (sum |u_k| h^k, a bound on
  how far theta can move in it) can take theta to a horizontal.
- smooth blend of the densities: every schedule interval is one step (order
  from :func:`order_for`: truncation term below 1e-17 for a convergence
  radius of 0.8 rad) with the density at its midpoint (the midpoint rule,
  second order in the step, across the blend).

A Psi within SNAP of a switch belongs to the arc that starts there (the
paper's half-open intervals).

Every function here is also callable from plain Python (the
:class:`~tether_sim.core.stepper.Stepper` of the ROS simulator steps with
:func:`adaptive_begin` / :func:`adaptive_to` or :func:`taylor_step`, so a ROS
run and a library run make the same arithmetic).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from tether_sim.core import physics
from tether_sim.core.physics import HALF_PI, SNAP, TWO_PI
from tether_sim.core.schedule import arc_steps

__all__ = ["TWO_PI", "HALF_PI", "SNAP", "order_for", "series", "poly", "day_weight", "taylor_step",
           "step_crossings", "run", "run_fixed", "run_adaptive", "run_batch", "run_batch_threads", "adaptive_begin",
           "adaptive_to", "may_cross", "reach"]
ORDER_MIN = 6
ORDER_MAX = 36
TRUNCATION_TOL = 1e-17
RADIUS_RAD = 0.8  # assumed radius of convergence of theta(Psi); near-separatrix value is ~pi/(2 sqrt 3)
MAX_CROSSINGS_BATCH = 4
_SAMPLES = 16  # interior samples of a step's polynomial near the horizontal (to catch a touch-and-return)


@njit(cache=True)
def order_for(h: float) -> int:
    """Taylor order whose truncation term (h / RADIUS)^n is below TRUNCATION_TOL."""
    r = abs(h) / RADIUS_RAD
    if r <= 1e-300:
        return ORDER_MIN
    if r >= 0.9:
        return ORDER_MAX
    n = int(math.ceil(math.log(TRUNCATION_TOL) / math.log(r)))
    return min(max(n, ORDER_MIN), ORDER_MAX)


@njit(cache=True)
def series(theta: float, w: float, c: float, n: int, u: np.ndarray, s: np.ndarray, co: np.ndarray) -> None:
    """Fill u[0..n] with the Taylor coefficients of theta(Psi) about the current Psi.

    Uses k s_k = sum_j j u_j c_{k-j}, k c_k = -sum_j j u_j s_{k-j} for the
    series of sin/cos(theta), and u_{k+2} = (C c_k - 3 (s*c)_k) / ((k+1)(k+2)).
    The interior terms of the three sums share one loop (s_k, c_k enter (s*c)_k only at its ends), so
    the three accumulations run side by side.
    """
    u[0] = theta
    u[1] = w
    s0 = math.sin(theta)
    c0 = math.cos(theta)
    s[0] = s0
    co[0] = c0
    u[2] = (c * c0 - 3.0 * (s0 * c0)) / 2.0
    for k in range(1, n - 1):
        ku = k * u[k]
        ss = ku * c0
        cc = ku * s0
        pp = 0.0
        for j in range(1, k):
            ju = j * u[j]
            cj = co[k - j]
            ss += ju * cj
            cc += ju * s[k - j]
            pp += s[j] * cj
        sk = ss / k
        ck = -cc / k
        s[k] = sk
        co[k] = ck
        pp += s0 * ck + sk * c0
        u[k + 2] = (c * ck - 3.0 * pp) / ((k + 1) * (k + 2))


@njit(cache=True)
def poly(u: np.ndarray, n: int, x: float) -> tuple[float, float]:
    """theta and theta' = dtheta/dPsi at offset x from the series' origin (Horner)."""
    th = u[n]
    dth = n * u[n]
    for k in range(n - 1, 0, -1):
        th = th * x + u[k]
        dth = dth * x + k * u[k]
    th = th * x + u[0]
    return th, dth


day_weight = njit(cache=True)(physics.day_weight)
"""physics.day_weight compiled (one source for the library, the kernels and the density node)."""


@njit(cache=True)
def day_weights(psi: np.ndarray, psi1: float, width: float, out: np.ndarray) -> None:
    """:func:`day_weight` of every element of ``psi`` into ``out`` (compiled loop, same bits)."""
    for i in range(psi.shape[0]):
        out[i] = day_weight(psi[i], psi1, width)


@njit(cache=True)
def horizontal_index(theta: float) -> float:
    """floor((theta - pi/2) / pi): changes by one at every local horizontal."""
    return math.floor((theta - HALF_PI) / math.pi)


@njit(cache=True)
def _root(u: np.ndarray, n: int, lo: float, hi: float, target: float) -> float:
    """Root of theta(x) = target on [lo, hi] (bracketed): bisection, then Newton polish."""
    flo = poly(u, n, lo)[0] - target
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        fm = poly(u, n, mid)[0] - target
        if (fm > 0.0) == (flo > 0.0):
            lo, flo = mid, fm
        else:
            hi = mid
        if hi - lo < 1e-6 * (abs(hi) + 1e-3):
            break
    x = 0.5 * (lo + hi)
    for _ in range(3):
        th, dth = poly(u, n, x)
        if dth == 0.0:
            break
        x -= (th - target) / dth
    return min(max(x, lo), hi) if lo <= x <= hi else 0.5 * (lo + hi)


@njit(cache=True)
def _turning_theta(u: np.ndarray, n: int, h: float) -> float:
    """theta at the root of theta'(x) = 0 on [0, h] (theta' changes sign there): bisection on the polynomial."""
    lo, hi = 0.0, h
    flo = poly(u, n, lo)[1]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        fm = poly(u, n, mid)[1]
        if (fm > 0.0) == (flo > 0.0):
            lo, flo = mid, fm
        else:
            hi = mid
    return poly(u, n, 0.5 * (lo + hi))[0]


@njit(cache=True)
def step_crossings(u: np.ndarray, n: int, h: float, th0: float, th1: float, out_x: np.ndarray,
                   out_th: np.ndarray, out_w: np.ndarray) -> int:
    """Crossings of the local horizontal (theta = pi/2 + k pi) inside one step.

    Roots of the step polynomial, not of samples; returns how many were
    written to ``out_*`` (offset from the step start, theta, theta').
    """
    k0 = horizontal_index(th0)
    k1 = horizontal_index(th1)
    near = min(abs(math.cos(th0)), abs(math.cos(th1))) < 0.5
    if k0 == k1 and not near:
        return 0
    m = 0
    prev_x = 0.0
    prev_k = k0
    for i in range(1, _SAMPLES + 1):
        x = h * i / _SAMPLES
        th = th1 if i == _SAMPLES else poly(u, n, x)[0]
        k = horizontal_index(th)
        if k != prev_k and m < out_x.shape[0]:
            # crossing the horizontal between the two indices (one per sample interval)
            target = HALF_PI + math.pi * max(k, prev_k)
            xr = _root(u, n, prev_x, x, target)
            out_x[m] = xr
            out_th[m] = target
            out_w[m] = poly(u, n, xr)[1]
            m += 1
        prev_x = x
        prev_k = k
    return m


FAST_PHASE_RAD = 0.5
"""Largest turn of theta per Taylor step (rad): a faster rotor is cut into substeps."""


@njit(cache=True)
def fast_substeps(w: float, h: float) -> int:
    """1 for every libration (|theta'| h <= FAST_PHASE_RAD), else the substeps that keep each turn below it."""
    if abs(w) * abs(h) <= FAST_PHASE_RAD:
        return 1
    return int(math.ceil((abs(w) + 2.0) * abs(h) / FAST_PHASE_RAD))


@njit(cache=True)
def taylor_step(theta: float, w: float, c: float, h: float, order: int, psi_a: float, u: np.ndarray,
                s: np.ndarray, co: np.ndarray, cx: np.ndarray, cth: np.ndarray, cw: np.ndarray,
                x_psi: np.ndarray, x_theta: np.ndarray, x_w: np.ndarray, nx: int,
                max_abs: float) -> tuple[float, float, int, float]:
    """One library step of Eq. (1) from ``psi_a`` with constant C: (theta, theta', crossings, max |theta|).

    Crossings are appended to ``x_*`` from index ``nx`` (the count goes on past their size).  A libration
    (|theta'| h <= FAST_PHASE_RAD) is one Taylor step of order ``order`` (:func:`order_for` of h, computed
    once per arc by the caller); a fast rotor is cut
    into substeps of the highest order, each turning theta by less than FAST_PHASE_RAD.
    """
    ns = fast_substeps(w, h)
    hs = h / ns
    n = order if ns == 1 else ORDER_MAX
    for j in range(ns):
        hj = h - j * hs if j + 1 == ns else hs
        series(theta, w, c, n, u, s, co)
        th1, w1 = poly(u, n, hj)
        m = step_crossings(u, n, hj, theta, th1, cx, cth, cw)
        for q in range(m):
            if nx < x_psi.shape[0]:
                x_psi[nx] = psi_a + j * hs + cx[q]
                x_theta[nx] = cth[q]
                x_w[nx] = cw[q]
            nx += 1
        if w * w1 < 0.0:  # a turning point inside the step: its |theta| may exceed both ends
            ext = abs(_turning_theta(u, n, hj))
            if ext > max_abs:
                max_abs = ext
        theta = th1
        w = w1
        if abs(theta) > max_abs:
            max_abs = abs(theta)
    return theta, w, nx, max_abs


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
def run_fixed(theta: float, w: float, psi0: float, psi_end: float, psi1: float, c_day: float, c_night: float,
              width: float, step: float, record: bool, out_psi: np.ndarray, out_theta: np.ndarray,
              out_w: np.ndarray, x_psi: np.ndarray, x_theta: np.ndarray, x_w: np.ndarray
              ) -> tuple[int, int, float, float, float]:
    """:func:`run` on the fixed steps of the schedule (each step one Taylor step of :func:`order_for` its length).

    The density of a step is the density at its midpoint; every step end is a sample.
    """
    u = np.empty(ORDER_MAX + 2)
    s = np.empty(ORDER_MAX + 2)
    co = np.empty(ORDER_MAX + 2)
    cx = np.empty(2)
    cth = np.empty(2)
    cw = np.empty(2)
    if record:
        out_psi[0] = psi0
        out_theta[0] = theta
        out_w[0] = w
    i = 1
    nx = 0
    max_abs = abs(theta)
    psi = psi0
    while psi < psi_end - SNAP:
        b, nsteps = arc_steps(psi, psi_end, psi1, step)
        h = (b - psi) / nsteps
        order = order_for(h)
        a = psi
        for j in range(nsteps):
            psi_a = a + j * h
            # the step's density: at its midpoint (exact on a two-level arc, second order across a blend)
            c = c_night + (c_day - c_night) * day_weight(psi_a + 0.5 * h, psi1, width)
            if abs(w) * abs(h) > FAST_PHASE_RAD:  # a fast rotor: substeps (taylor_step)
                theta, w, nx, max_abs = taylor_step(theta, w, c, h, order, psi_a, u, s, co, cx, cth, cw, x_psi,
                                                    x_theta, x_w, nx, max_abs)
            else:  # a libration: one step, written out here (the paper path's hot loop; taylor_step's ns = 1)
                series(theta, w, c, order, u, s, co)
                th1, w1 = poly(u, order, h)
                m = step_crossings(u, order, h, theta, th1, cx, cth, cw)
                for q in range(m):
                    if nx < x_psi.shape[0]:
                        x_psi[nx] = psi_a + cx[q]
                        x_theta[nx] = cth[q]
                        x_w[nx] = cw[q]
                    nx += 1
                if w * w1 < 0.0:  # a turning point inside the step: its |theta| may exceed both ends
                    ext = abs(_turning_theta(u, order, h))
                    if ext > max_abs:
                        max_abs = ext
                theta = th1
                w = w1
                if abs(theta) > max_abs:
                    max_abs = abs(theta)
            if record:
                out_psi[i] = a + (j + 1) * h if j + 1 < nsteps else b
                out_theta[i] = theta
                out_w[i] = w
                i += 1
        psi = b
    return i, nx, theta, w, max_abs


# --- adaptive steps (two-level density: C constant on every arc) -------------------------------------------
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
    log_rho = math.inf  # min of the two radii, in logs: one exp instead of two powers
    a = abs(u[n - 1])
    if a > 0.0:
        log_rho = -math.log(a) / (n - 1)
    b = abs(u[n])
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
    n = ADAPTIVE_ORDER
    x = st[AD_X]
    th0 = st[AD_TH0]
    w0 = st[AD_W0]
    series(th0, w0, st[AD_C], n, u, s, co)
    h = adaptive_h(u, n)
    if not x + h < b - SNAP:  # the last step of the arc (also a non-finite series: it ends the arc)
        h = b - x
        st[AD_XE] = b
    else:
        st[AD_XE] = x + h
    th1, w1, r = poly_reach(u, n, h)
    st[AD_TH1] = th1
    st[AD_W1] = w1
    if may_cross(th0, r):  # the exact exclusion: most steps stop here
        cx, cth, cw = cbuf[0], cbuf[1], cbuf[2]
        m = scan_crossings(u, n, h, th0, th1, cx, cth, cw)
        for q in range(m):
            if nx < x_psi.shape[0]:
                x_psi[nx] = x + cx[q]
                x_theta[nx] = cth[q]
                x_w[nx] = cw[q]
            nx += 1
    mx = st[AD_MAX]
    if w0 * w1 < 0.0 and abs(th0) + r > mx:  # a turning point inside the step that may set a new max |theta|
        mx = max(mx, abs(_turning_theta_newton(u, n, h, w0, w1)))
    st[AD_MAX] = max(mx, abs(th1))
    return nx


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
    u = np.empty(ORDER_MAX + 2)
    s = np.empty(ORDER_MAX + 2)
    co = np.empty(ORDER_MAX + 2)
    st = np.zeros(8)
    cbuf = np.empty((3, CROSS_ROOM))
    if record:
        out_psi[0] = psi0
        out_theta[0] = theta
        out_w[0] = w
    i = 1
    nx = 0
    st[AD_MAX] = abs(theta)
    psi = psi0
    while psi < psi_end - SNAP:
        b, nsteps = arc_steps(psi, psi_end, psi1, step)
        h = (b - psi) / nsteps
        c = c_night + (c_day - c_night) * day_weight(psi + 0.5 * h, psi1, 0.0)
        nx = adaptive_begin(st, u, s, co, cbuf, psi, theta, w, c, b, x_psi, x_theta, x_w, nx)
        j = 1  # the next sample of the arc (the samples of adaptive_to, evaluated step by step)
        while True:
            if record:
                xs = st[AD_X]
                xe = st[AD_XE]
                while j < nsteps:
                    p = psi + j * h
                    if p > xe:
                        break
                    th, wj = poly(u, ADAPTIVE_ORDER, p - xs)
                    out_psi[i] = p
                    out_theta[i] = th
                    out_w[i] = wj
                    i += 1
                    j += 1
            if st[AD_XE] >= b:
                break
            st[AD_X] = st[AD_XE]
            st[AD_TH0] = st[AD_TH1]
            st[AD_W0] = st[AD_W1]
            nx = adaptive_step(st, u, s, co, cbuf, b, x_psi, x_theta, x_w, nx)
        theta = st[AD_TH1]
        w = st[AD_W1]
        if record:
            out_psi[i] = b
            out_theta[i] = theta
            out_w[i] = w
            i += 1
        psi = b
    return i, nx, theta, w, st[AD_MAX]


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
