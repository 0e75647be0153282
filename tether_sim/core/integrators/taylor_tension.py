"""The tension inside one adaptive Taylor step of the extended model (numba, no ROS).

T / (m omega^2) of Eq. (E3) on the paper's drag form (a = (0, ay, 0)) is, from the step's state series,

    T = l (phi'^2 + cos^2(phi) (1 + theta')^2 + 3 cos^2(phi) cos^2(theta) - 1) - lb (la + lb l) - ay cos(phi) sin(theta)

(the expression of :func:`~tether_sim.core.integrators.extended_taylor` samples, with the same operations).
:func:`first_dip` finds a point of a step where T <= 0 even when T is positive at both ends and at every
sample: a bound first (each series' reach sum |x_k| h^k gives an interval of every factor, so an interval
of T: most steps stop there), and when it cannot certify the step, a scan: the series of T itself bounds
|T''|, and pieces left to right are certified by the error bound of the linear interpolant, halved until
certified, below the resolution TENSION_TOL (relative to l), or holding a point with T <= 0, whose zero is
then found by bisection.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from tether_sim.core.integrators.taylor_adaptive import reach

__all__ = ["TENSION_TOL", "first_dip", "tension_at", "tension_low"]

TENSION_TOL = 1e-10
"""Depth (relative to l) of a dip of T / (m omega^2) inside a piece below which the scan stops looking."""
_STACK = 64
_BUDGET = 4096  # evaluations per step at most (T hugging 0 over a long stretch): then the step passes as taut


@njit(cache=True)
def tension_at(x: np.ndarray, n: int, t: float, la: float, lb: float, ay: float, rw: int, rv: int, rl: int,
               rs: int, rc: int, rcp: int) -> float:
    """T / (m omega^2) at offset ``t`` from the step's polynomials (rows ``r*`` of ``x``: theta', phi', l,
    sin theta, cos theta, cos phi); the operations of the samples' evaluation, so the same bits."""
    a1, a3, a4 = x[rw, n], x[rv, n], x[rl, n]
    b0, b1, b3 = x[rs, n], x[rc, n], x[rcp, n]
    for k in range(n - 1, -1, -1):
        a1 = a1 * t + x[rw, k]
        a3 = a3 * t + x[rv, k]
        a4 = a4 * t + x[rl, k]
        b0 = b0 * t + x[rs, k]
        b1 = b1 * t + x[rc, k]
        b3 = b3 * t + x[rcp, k]
    one = 1.0 + a1
    return a4 * (a3 * a3 + b3 * b3 * one * one + 3.0 * b3 * b3 * b1 * b1 - 1.0) - lb * (la + lb * a4) - ay * b3 * b0


@njit(cache=True)
def _sq_min(v: float, d: float) -> float:
    """min of u^2 over |u - v| <= d."""
    m = abs(v) - d
    return m * m if m > 0.0 else 0.0


@njit(cache=True)
def tension_low(w: float, v: float, ln: float, s: float, c: float, cp: float, dw: float, dv: float, dl: float,
                ds: float, dc: float, dcp: float, la: float, lb: float, ay: float) -> float:
    """A lower bound of T / (m omega^2) over states within ``d*`` of (theta', phi', l, sin theta, cos theta,
    cos phi) (interval arithmetic on the expression of :func:`tension_at`)."""
    cp2 = _sq_min(min(abs(cp), 1.0), dcp)
    a_lo = _sq_min(v, dv) + cp2 * _sq_min(1.0 + w, dw) + 3.0 * cp2 * _sq_min(c, dc) - 1.0
    la_lo = (ln - dl) * a_lo if a_lo >= 0.0 else (ln + dl) * a_lo
    u0, u1 = max(cp - dcp, -1.0), min(cp + dcp, 1.0)  # cos(phi) sin(theta): its extremes at the box's corners
    z0, z1 = max(s - ds, -1.0), min(s + ds, 1.0)
    p_lo = min(min(u0 * z0, u0 * z1), min(u1 * z0, u1 * z1))
    p_hi = max(max(u0 * z0, u0 * z1), max(u1 * z0, u1 * z1))
    return la_lo - (lb * la + lb * lb * (ln + dl)) - max(ay * p_lo, ay * p_hi)


@njit(cache=True)
def _mul(p: np.ndarray, q: np.ndarray, n: int) -> np.ndarray:
    """The product of two series, orders 0 .. n."""
    out = np.zeros(n + 1)
    for k in range(n + 1):
        acc = 0.0
        for j in range(k + 1):
            acc += p[j] * q[k - j]
        out[k] = acc
    return out


@njit(cache=True)
def _curvature(x: np.ndarray, n: int, h: float, la: float, lb: float, ay: float, rv: int, rl: int, rs: int,
               rcp: int, ro2: int, rcc: int) -> float:
    """A bound on |T''| over [0, h]: the series of T (products of the state's series; orders below n, where
    the sin and cos series end), sum k (k - 1) |T_k| h^(k - 2)."""
    m = n - 1
    cp2 = _mul(x[rcp], x[rcp], m)
    a = _mul(x[rv], x[rv], m) + _mul(cp2, x[ro2], m) + 3.0 * _mul(cp2, x[rcc], m)
    a[0] -= 1.0
    t = _mul(x[rl], a, m) - lb * lb * x[rl, :m + 1] - ay * _mul(x[rcp], x[rs], m)
    b = m * (m - 1) * abs(t[m])
    for k in range(m - 1, 1, -1):
        b = b * h + k * (k - 1) * abs(t[k])
    return b


@njit(cache=True)
def _zero_in(x: np.ndarray, n: int, a: float, b: float, la: float, lb: float, ay: float, rw: int, rv: int,
             rl: int, rs: int, rc: int, rcp: int) -> float:
    """A zero of T in [a, b] (T(a) > 0 >= T(b)) by bisection: the point with T <= 0 next to it."""
    for _ in range(200):
        m = 0.5 * (a + b)
        if not a < m < b:
            break
        if tension_at(x, n, m, la, lb, ay, rw, rv, rl, rs, rc, rcp) > 0.0:
            a = m
        else:
            b = m
    return b


@njit(cache=True)
def first_dip(x: np.ndarray, n: int, h: float, la: float, lb: float, ay: float, rw: int, rv: int, rl: int,
              rs: int, rc: int, rcp: int, ro2: int, rcc: int) -> float:
    """An offset in (0, h) where T / (m omega^2) <= 0 on the step's polynomials (by :func:`tension_at`), the
    first the scan meets; ``h`` when the step is taut (or T <= 0 already at its start: no point inside).

    ``ro2``, ``rcc``: the rows of (1 + theta')^2 and cos^2 theta.  The scan cuts the step into pieces, left
    first: a piece is taut when min(T(a), T(b)) > e^2 M / 8 (e its width, M the bound of :func:`_curvature`:
    the error bound of the linear interpolant), else halved until that holds, e^2 M / 8 falls below
    TENSION_TOL l (any dip there is shallower), or an end has T <= 0.
    """
    if tension_low(x[rw, 0], x[rv, 0], x[rl, 0], x[rs, 0], x[rc, 0], x[rcp, 0], reach(x[rw], n, h),
                   reach(x[rv], n, h), reach(x[rl], n, h), reach(x[rs], n, h), reach(x[rc], n, h),
                   reach(x[rcp], n, h), la, lb, ay) > 0.0:
        return h  # the usual case: certified over the whole step
    t0 = tension_at(x, n, 0.0, la, lb, ay, rw, rv, rl, rs, rc, rcp)
    if not t0 > 0.0:
        return h
    curv = _curvature(x, n, h, la, lb, ay, rv, rl, rs, rcp, ro2, rcc) / 8.0
    tol = TENSION_TOL * abs(x[rl, 0])
    stack = np.empty((_STACK, 4))
    stack[0, 0], stack[0, 1], stack[0, 2] = 0.0, h, t0
    stack[0, 3] = tension_at(x, n, h, la, lb, ay, rw, rv, rl, rs, rc, rcp)
    top = 1
    budget = _BUDGET
    while top > 0 and budget > 0:
        top -= 1
        a, b, ta, tb = stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3]
        bound = (b - a) * (b - a) * curv
        if min(ta, tb) > bound or bound < tol or top + 2 > _STACK:
            continue  # taut on this piece (or any dip in it shallower than the resolution)
        if not tb > 0.0:  # T falls to 0 in this piece: no earlier piece holds a dip deeper than the resolution
            return _zero_in(x, n, a, b, la, lb, ay, rw, rv, rl, rs, rc, rcp)
        mid = a + 0.5 * (b - a)
        budget -= 1
        tm = tension_at(x, n, mid, la, lb, ay, rw, rv, rl, rs, rc, rcp)
        if not tm > 0.0:
            return _zero_in(x, n, a, mid, la, lb, ay, rw, rv, rl, rs, rc, rcp)
        stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3] = mid, b, tm, tb  # the right half later
        stack[top + 1, 0], stack[top + 1, 1], stack[top + 1, 2], stack[top + 1, 3] = a, mid, ta, tm
        top += 2
    return h
