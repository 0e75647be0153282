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
steps never straddle a day/night switch.  Two step rules (the adaptive one in
:mod:`tether_sim.core.integrators.taylor_adaptive`, whole runs and batches in
:mod:`tether_sim.core.integrators.taylor_run`):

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
from numba import njit

from tether_sim.core import physics
from tether_sim.core.physics import HALF_PI, SNAP, TWO_PI
from tether_sim.core.schedule import arc_steps

__all__ = ["TWO_PI", "HALF_PI", "SNAP", "order_for", "series", "poly", "day_weight", "taylor_step", "step_crossings",
           "run_fixed"]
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
    the three accumulations run side by side; the step is latency-bound on the chain of these sums.
    """
    u[0] = theta
    u[1] = w
    s0 = math.sin(theta)
    c0 = math.cos(theta)
    s[0] = s0
    co[0] = c0
    u[2] = (c * c0 - 3.0 * (s0 * c0)) / 2.0
    sp = s0  # s_{k-1}, c_{k-1} in registers: the j = 1 term (1 * u_1 is u_1) needs them first
    cp = c0
    for k in range(1, n - 1):
        ku = k * u[k]
        ss = ku * c0
        cc = ku * s0
        pp = 0.0
        if k > 1:
            ss += w * cp
            cc += w * sp
            pp += s[1] * cp
        for j in range(2, k):
            ju = j * u[j]
            cj = co[k - j]
            ss += ju * cj
            cc += ju * s[k - j]
            pp += s[j] * cj
        sk = ss / k
        ck = -cc / k
        s[k] = sk
        co[k] = ck
        sp = sk
        cp = ck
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


