"""The tension inside one Taylor step of the rigid tether kernel (numba, no ROS).

T / (m omega^2) of :mod:`~tether_sim.core.integrators.rigid_tether_taylor` (E3 in the orbit plane, the density
factor E = exp(kappa l cos theta) on the drag at the subsatellite) from the step's polynomials::

    T = l ((1 + theta')^2 + 3 cos^2(theta) - 1) - lb (la + lb l) + A E sin(theta)

:func:`tension` is the kernel's evaluation of a sample (so a zero found here is a sample's zero to the bit);
:func:`low` bounds T over a step and :func:`first_dip` finds a point of a step it does not certify where
T <= 0 even when T is positive at both ends, as
:func:`~tether_sim.core.integrators.taylor_tension.first_dip` does for the paper's drag: an interval bound from
each series' reach first, then the scan of pieces certified by the linear interpolant's error bound (|T''| from
the series of T), halved down to the resolution TENSION_TOL l, and bisection on a piece that holds T <= 0.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from tether_sim.core.integrators.taylor_tension import TENSION_TOL, _mul, tension_low

__all__ = ["tension", "low", "first_dip"]

_STACK = 64
_BUDGET = 4096  # evaluations per step at most (T hugging 0 over a long stretch): then the step passes as taut


@njit(cache=True, inline="always")  # inlined into the kernel's sample loops
def tension(r0: np.ndarray, r1: np.ndarray, r2: np.ndarray, r3: np.ndarray, r4: np.ndarray, r5: np.ndarray, n: int,
            h: float, la: float, lb: float, aa: float, out: np.ndarray) -> float:
    """The state at offset ``h`` into ``out`` (phi = phi' = 0) and T / (m omega^2) there, from the rows of
    theta, theta', sin, cos, l and E (``r0`` .. ``r5``).

    Each row as p(h) = P_even(h^2) + h P_odd(h^2) (n even), the twelve Horner chains side by side in one loop:
    half the latency of one Horner chain of degree n."""
    h2 = h * h
    e0, e1, e2, e3, e4, e5 = r0[n], r1[n], r2[n], r3[n], r4[n], r5[n]
    o0 = o1 = o2 = o3 = o4 = o5 = 0.0
    for k in range(n - 2, -1, -2):
        e0 = e0 * h2 + r0[k]
        o0 = o0 * h2 + r0[k + 1]
        e1 = e1 * h2 + r1[k]
        o1 = o1 * h2 + r1[k + 1]
        e2 = e2 * h2 + r2[k]
        o2 = o2 * h2 + r2[k + 1]
        e3 = e3 * h2 + r3[k]
        o3 = o3 * h2 + r3[k + 1]
        e4 = e4 * h2 + r4[k]
        o4 = o4 * h2 + r4[k + 1]
        e5 = e5 * h2 + r5[k]
        o5 = o5 * h2 + r5[k + 1]
    a0, a1, b0, b1, a4, e = e0 + h * o0, e1 + h * o1, e2 + h * o2, e3 + h * o3, e4 + h * o4, e5 + h * o5
    out[0], out[1], out[2], out[3], out[4] = a0, a1, 0.0, 0.0, a4
    one = 1.0 + a1
    return a4 * (one * one + 3.0 * b1 * b1 - 1.0) - lb * (la + lb * a4) + aa * e * b0


@njit(cache=True, inline="always")  # inlined into the kernel's step: one per step
def low(r1: np.ndarray, r2: np.ndarray, r3: np.ndarray, r4: np.ndarray, r5: np.ndarray, n: int, h: float,
        la: float, lb: float, aa: float) -> float:
    """A lower bound of T over a step of length ``h`` (rows of theta', sin, cos, l and E): interval arithmetic
    on each row's reach sum |x_k| h^k (the five sums side by side in one loop), taylor_tension.tension_low with
    phi = 0 and the drag term A E sin(theta) over the box of E and sin."""
    dw, ds, dc, dl, de = abs(r1[n]), abs(r2[n]), abs(r3[n]), abs(r4[n]), abs(r5[n])
    for k in range(n - 1, 0, -1):
        dw = dw * h + abs(r1[k])
        ds = ds * h + abs(r2[k])
        dc = dc * h + abs(r3[k])
        dl = dl * h + abs(r4[k])
        de = de * h + abs(r5[k])
    dw, ds, dc, dl, de = dw * h, ds * h, dc * h, dl * h, de * h
    bound = tension_low(r1[0], 0.0, r4[0], r2[0], r3[0], 1.0, dw, 0.0, dl, ds, dc, 0.0, la, lb, 0.0)
    z0, z1 = max(r2[0] - ds, -1.0), min(r2[0] + ds, 1.0)
    u0, u1 = r5[0] - de, r5[0] + de
    p_lo = min(min(u0 * z0, u0 * z1), min(u1 * z0, u1 * z1))
    p_hi = max(max(u0 * z0, u0 * z1), max(u1 * z0, u1 * z1))
    return bound + min(aa * p_lo, aa * p_hi)


@njit(cache=True)
def _curvature(r1: np.ndarray, r2: np.ndarray, r3: np.ndarray, r4: np.ndarray, r5: np.ndarray, n: int, h: float,
               lb: float, aa: float) -> float:
    """A bound on |T''| over [0, h]: the series of T (orders below n), sum k (k - 1) |T_k| h^(k - 2)."""
    m = n - 1
    one = r1[:m + 1].copy()
    one[0] += 1.0
    a = _mul(one, one, m) + 3.0 * _mul(r3, r3, m)
    a[0] -= 1.0
    t = _mul(r4, a, m) - lb * lb * r4[:m + 1] + aa * _mul(r5, r2, m)
    b = m * (m - 1) * abs(t[m])
    for k in range(m - 1, 1, -1):
        b = b * h + k * (k - 1) * abs(t[k])
    return b


@njit(cache=True)
def first_dip(r0: np.ndarray, r1: np.ndarray, r2: np.ndarray, r3: np.ndarray, r4: np.ndarray, r5: np.ndarray, n: int,
              h: float, la: float, lb: float, aa: float) -> float:
    """An offset in (0, h) where T <= 0 by :func:`tension` (rows as there), the first the scan
    meets; ``h`` when the step is taut (or T <= 0 already at its start).  For a step :func:`low` does not
    certify (the kernel asks only then).  The scan of
    :func:`~tether_sim.core.integrators.taylor_tension.first_dip`: a piece is taut when min(T(a), T(b)) >
    e^2 M / 8 (e its width, M the bound of :func:`_curvature`), else halved until that holds, e^2 M / 8 falls
    below TENSION_TOL l, or an end has T <= 0 (then bisection to the zero)."""
    out = np.empty(5)
    t0 = tension(r0, r1, r2, r3, r4, r5, n, 0.0, la, lb, aa, out)
    if not t0 > 0.0:
        return h
    curv = _curvature(r1, r2, r3, r4, r5, n, h, lb, aa) / 8.0
    tol = TENSION_TOL * abs(r4[0])
    stack = np.empty((_STACK, 4))
    stack[0, 0], stack[0, 1], stack[0, 2] = 0.0, h, t0
    stack[0, 3] = tension(r0, r1, r2, r3, r4, r5, n, h, la, lb, aa, out)
    top = 1
    budget = _BUDGET
    while top > 0 and budget > 0:
        top -= 1
        a, b, ta, tb = stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3]
        bound = (b - a) * (b - a) * curv
        if min(ta, tb) > bound or bound < tol or top + 2 > _STACK:
            continue  # taut on this piece (or any dip in it shallower than the resolution)
        if not tb > 0.0:
            break
        mid = a + 0.5 * (b - a)
        budget -= 1
        tm = tension(r0, r1, r2, r3, r4, r5, n, mid, la, lb, aa, out)
        if not tm > 0.0:
            b = mid
            break
        stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3] = mid, b, tm, tb  # the right half later
        stack[top + 1, 0], stack[top + 1, 1], stack[top + 1, 2], stack[top + 1, 3] = a, mid, ta, tm
        top += 2
    else:
        return h
    for _ in range(200):  # T(a) > 0 >= T(b): bisection, the point with T <= 0 next to the zero
        m = 0.5 * (a + b)
        if not a < m < b:
            break
        if tension(r0, r1, r2, r3, r4, r5, n, m, la, lb, aa, out) > 0.0:
            a = m
        else:
            b = m
    return b
