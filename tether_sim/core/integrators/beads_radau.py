"""Radau IIA (order 5) for the bead tether (B1)-(B2), compiled, with Newton on its block-tridiagonal Jacobian.

The state is y = (r, v, W): bead positions and velocities (3 n each, m and m/rad) and the damping work W
(J).  Each step solves the 3-stage collocation system of :mod:`tether_sim.core.integrators.radau_tableau`
by simplified Newton in the eigenbasis of the stage matrix (Hairer & Wanner II, IV.8): one real and one
complex linear system of the form (mu / h - J) dz = f per iteration.  With J = [[0, I], [Kp, Kv]]
(Kp, Kv the position and rate derivatives of the accelerations, block tridiagonal with 3 x 3 blocks since
a bead feels its neighbours only) the velocity part eliminates,

    (a^2 I - a Kv - Kp) dr = f_v + (a I - Kv) f_r,   dv = a dr - f_r,   a = mu / h,

a block-tridiagonal system of 3 n unknowns solved by block elimination (Thomas) in O(n).  W enters no
right-hand side: its stages are the quadrature h A P(Y) of the dashpot power.  The error estimate, the
step-size control (predictive, Gustafsson) and the dense output (the collocation
polynomial: the Newton guess of the next step and the chord's horizontal crossings, where the subsatellite's
radial coordinate is 0) are those of RADAU5.
A run is stepped one schedule step per call (:func:`advance_step`, the density of the step held), the step
size, the controller's memory and the last collocation polynomial carried from call to call.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tether_sim.core.beads_kernels import jacobian_blocks as _jac_blocks
from tether_sim.core.beads_kernels import rhs as _rhs
from tether_sim.core.integrators import radau_tableau as rt

__all__ = ["advance_step", "new_carry", "PAR_SIZE", "STATUS_OK", "STATUS_STEP_TOO_SMALL", "STATUS_MAX_STEPS"]

STATUS_OK = 0
STATUS_STEP_TOO_SMALL = 1
STATUS_MAX_STEPS = 2

PAR_SIZE = 17
"""Length of the step's parameter vector ``par`` (see :func:`advance_step`)."""
CARRY_SIZE = 4
"""Length of the carry vector: the next step size, the controller's last step and error, the last step's size."""

_C = rt.C
_A = rt.A
_E = rt.E
_T = rt.T
_TI = rt.TI
_P = rt.P
_MU_REAL = rt.MU_REAL
_MU_COMPLEX = rt.MU_COMPLEX
_NEWTON_MAXITER = rt.NEWTON_MAXITER
_MIN_FACTOR = rt.MIN_FACTOR
_MAX_FACTOR = rt.MAX_FACTOR
_SAFETY = rt.SAFETY
_EPS = 2.220446049250313e-16
_STEP_FLOOR = 1e-13
"""The smallest step relative to |Psi| (~450 rounding units of Psi): a segment of a ringing tether snapping taut
at m/s needs steps of ~1e-10 rad at Psi ~ 30."""
_NEWTON_FLOOR = 1e-2
"""Newton corrections (in units of the error tolerance) accepted when the iteration stalls: the rounding of
an axial force EA e / L, e = |r_j - r_{j-1}| - L of positions ~1 km, puts a floor under the stage accuracy
that a tight tolerance (rtol ~1e-10) on the velocities falls below."""


@njit(cache=True)
def _rest_and_damping(t: float, n: int, par: np.ndarray, mu: np.ndarray, rest: np.ndarray,
                      damp: np.ndarray) -> float:
    """Rest lengths and dashpot constants of every segment at ``t`` (the reel on the first); returns L_1'."""
    rest0, ea, zeta, a0, la, lb, total_a = par[2], par[3], par[4], par[11], par[12], par[13], par[14]
    if lb != 0.0:
        tot = total_a * math.exp(lb * (t - a0))
        rate = lb * tot
    else:
        tot = total_a + la * (t - a0)
        rate = la
    for j in range(n):
        rest[j] = rest0
    rest[0] = tot - (n - 1) * rest0
    for j in range(n):
        damp[j] = 2.0 * zeta * math.sqrt(ea / rest[j] * mu[j])
    return rate


@njit(cache=True)
def _fun(t: float, y: np.ndarray, n: int, par: np.ndarray, inv_m: np.ndarray, mu: np.ndarray, hill: bool,
         rest: np.ndarray, damp: np.ndarray, out: np.ndarray) -> None:
    """dy/dPsi at ``t``, with the step's density ``par[15]`` and 1/H ``par[16]`` held."""
    rate = _rest_and_damping(t, n, par, mu, rest, damp)
    r = par[15]
    _rhs(t, y, n, par[0], inv_m, par[1], rest, rate, par[3], damp, par[5], par[6] * r, par[7] * r, par[16],
         par[8], par[9], par[10], hill, out)


@njit(cache=True)
def _inv3(g: np.ndarray, out: np.ndarray) -> None:
    """Inverse of the 3 x 3 matrix ``g`` (adjugate over determinant)."""
    c00 = g[1, 1] * g[2, 2] - g[1, 2] * g[2, 1]
    c01 = g[1, 2] * g[2, 0] - g[1, 0] * g[2, 2]
    c02 = g[1, 0] * g[2, 1] - g[1, 1] * g[2, 0]
    det = g[0, 0] * c00 + g[0, 1] * c01 + g[0, 2] * c02
    inv = 1.0 / det
    out[0, 0] = c00 * inv
    out[1, 0] = c01 * inv
    out[2, 0] = c02 * inv
    out[0, 1] = (g[0, 2] * g[2, 1] - g[0, 1] * g[2, 2]) * inv
    out[1, 1] = (g[0, 0] * g[2, 2] - g[0, 2] * g[2, 0]) * inv
    out[2, 1] = (g[0, 1] * g[2, 0] - g[0, 0] * g[2, 1]) * inv
    out[0, 2] = (g[0, 1] * g[1, 2] - g[0, 2] * g[1, 1]) * inv
    out[1, 2] = (g[0, 2] * g[1, 0] - g[0, 0] * g[1, 2]) * inv
    out[2, 2] = (g[0, 0] * g[1, 1] - g[0, 1] * g[1, 0]) * inv


@njit(cache=True)
def _factor(a: complex, n: int, kpb: np.ndarray, kvb: np.ndarray, ginv: np.ndarray, ev: np.ndarray,
            sl: np.ndarray) -> None:
    """Block elimination of S = a^2 I - a Kv - Kp: ``ginv`` the inverted pivots, ``ev`` = G_j^-1 U_j, ``sl`` L_j."""
    g = np.empty((3, 3), dtype=np.complex128)
    su = np.empty((3, 3), dtype=np.complex128)
    for j in range(n):
        for r in range(3):
            for c in range(3):
                g[r, c] = -a * kvb[j, 1, r, c] - kpb[j, 1, r, c]
                sl[j, r, c] = -a * kvb[j, 0, r, c] - kpb[j, 0, r, c]
            g[r, r] += a * a
        if j > 0:
            for r in range(3):
                for c in range(3):
                    acc = 0.0j
                    for k in range(3):
                        acc += sl[j, r, k] * ev[j - 1, k, c]
                    g[r, c] -= acc
        _inv3(g, ginv[j])
        if j < n - 1:
            for r in range(3):
                for c in range(3):
                    su[r, c] = -a * kvb[j, 2, r, c] - kpb[j, 2, r, c]
            for r in range(3):
                for c in range(3):
                    acc = 0.0j
                    for k in range(3):
                        acc += ginv[j, r, k] * su[k, c]
                    ev[j, r, c] = acc


@njit(cache=True)
def _reduced_rhs(a: complex, n: int, kvb: np.ndarray, f: np.ndarray, b: np.ndarray) -> None:
    """b = f_v + (a I - Kv) f_r: the right-hand side of the position system."""
    m = 3 * n
    for j in range(n):
        for r in range(3):
            acc = f[m + 3 * j + r] + a * f[3 * j + r]
            for k in range(max(0, 1 - j), min(3, n + 1 - j)):
                c = j - 1 + k
                for q in range(3):
                    acc -= kvb[j, k, r, q] * f[3 * c + q]
            b[3 * j + r] = acc


@njit(cache=True)
def _solve(a: complex, n: int, kvb: np.ndarray, ginv: np.ndarray, ev: np.ndarray, sl: np.ndarray,
           f: np.ndarray, out: np.ndarray) -> None:
    """(a I - J) out = f for the 6 n positions and velocities (``f``, ``out`` complex)."""
    m = 3 * n
    b = np.empty(m, dtype=np.complex128)
    w = np.empty(3, dtype=np.complex128)
    _reduced_rhs(a, n, kvb, f, b)
    for j in range(n):  # forward: w_j = G_j^-1 (b_j - L_j w_{j-1})
        for r in range(3):
            acc = b[3 * j + r]
            if j > 0:
                for q in range(3):
                    acc -= sl[j, r, q] * out[3 * (j - 1) + q]
            w[r] = acc
        for r in range(3):
            out[3 * j + r] = ginv[j, r, 0] * w[0] + ginv[j, r, 1] * w[1] + ginv[j, r, 2] * w[2]
    for j in range(n - 2, -1, -1):  # back: x_j = w_j - E_j x_{j+1}
        for r in range(3):
            w[r] = ev[j, r, 0] * out[3 * j + 3] + ev[j, r, 1] * out[3 * j + 4] + ev[j, r, 2] * out[3 * j + 5]
        for r in range(3):
            out[3 * j + r] -= w[r]
    for i in range(m):
        out[m + i] = a * out[i] - f[i]


@njit(cache=True)
def _norm(v: np.ndarray, scale: np.ndarray, m: int) -> float:
    acc = 0.0
    for i in range(m):
        q = v[i] / scale[i]
        acc += q * q
    return math.sqrt(acc / m)


@njit(cache=True)
def _dense(y: np.ndarray, q: np.ndarray, x: float, out: np.ndarray) -> None:
    """The collocation polynomial y + Q (x, x^2, x^3) of a step at fraction ``x``."""
    x2 = x * x
    x3 = x2 * x
    for i in range(y.size):
        out[i] = y[i] + q[i, 0] * x + q[i, 1] * x2 + q[i, 2] * x3


@njit(cache=True)
def _transformed_residuals(fst: np.ndarray, wz: np.ndarray, ar: float, ac: complex, m: int, fr: np.ndarray,
                           fc: np.ndarray) -> bool:
    """The Newton right-hand sides in the eigenbasis of A (TI F - mu W); False if a stage is not finite."""
    finite = True
    tc0 = _TI[1, 0] + 1j * _TI[2, 0]
    tc1 = _TI[1, 1] + 1j * _TI[2, 1]
    tc2 = _TI[1, 2] + 1j * _TI[2, 2]
    for i in range(m):
        a0 = fst[0, i]
        a1 = fst[1, i]
        a2 = fst[2, i]
        if not (math.isfinite(a0) and math.isfinite(a1) and math.isfinite(a2)):
            finite = False
        fr[i] = (a0 * _TI[0, 0] + a1 * _TI[0, 1] + a2 * _TI[0, 2]) - ar * wz[0, i]
        fc[i] = (a0 * tc0 + a1 * tc1 + a2 * tc2) - ac * (wz[1, i] + 1j * wz[2, i])
    return finite


@njit(cache=True)
def _newton(t: float, h: float, y: np.ndarray, z: np.ndarray, n: int, par: np.ndarray, inv_m: np.ndarray,
            mu: np.ndarray, hill: bool, kvb: np.ndarray,
            lu_r: tuple[np.ndarray, np.ndarray, np.ndarray], lu_c: tuple[np.ndarray, np.ndarray, np.ndarray],
            scale: np.ndarray, newton_tol: float, fst: np.ndarray, rest: np.ndarray, damp: np.ndarray,
            stats: np.ndarray) -> tuple[bool, int]:
    """Simplified Newton on the collocation system from the guess ``z`` (updated): (converged, iterations)."""
    dim = 6 * n + 1
    m = 6 * n
    ar = _MU_REAL / h
    ac = _MU_COMPLEX / h
    wz = np.empty((3, m))
    for r in range(3):
        for i in range(m):
            wz[r, i] = _TI[r, 0] * z[0, i] + _TI[r, 1] * z[1, i] + _TI[r, 2] * z[2, i]
    ystage = np.empty(dim)
    fr = np.empty(m, dtype=np.complex128)
    fc = np.empty(m, dtype=np.complex128)
    dwr = np.empty(m, dtype=np.complex128)
    dwc = np.empty(m, dtype=np.complex128)
    dw_old = -1.0
    for it in range(_NEWTON_MAXITER):
        for s in range(3):
            for i in range(dim):
                ystage[i] = y[i] + z[s, i]
            _fun(t + _C[s] * h, ystage, n, par, inv_m, mu, hill, rest, damp, fst[s])
        stats[2] += 3
        if not _transformed_residuals(fst, wz, ar, ac, m, fr, fc):
            return False, it + 1
        _solve(ar + 0.0j, n, kvb, lu_r[0], lu_r[1], lu_r[2], fr, dwr)
        _solve(ac, n, kvb, lu_c[0], lu_c[1], lu_c[2], fc, dwc)
        acc = 0.0
        for i in range(m):
            d0 = dwr[i].real / scale[i]
            d1 = dwc[i].real / scale[i]
            d2 = dwc[i].imag / scale[i]
            acc += d0 * d0 + d1 * d1 + d2 * d2
        dw = math.sqrt(acc / (3 * m))
        rate = dw / dw_old if dw_old > 0.0 else -1.0
        if rate >= 0.0 and (rate >= 1.0 or rate ** (_NEWTON_MAXITER - it) / (1.0 - rate) * dw > newton_tol):
            # stalled: converged if at the rounding floor of the stiff forces, below the tolerance
            return dw < _NEWTON_FLOOR, it + 1
        for i in range(m):
            wz[0, i] += dwr[i].real
            wz[1, i] += dwc[i].real
            wz[2, i] += dwc[i].imag
        for s in range(3):
            for i in range(m):
                z[s, i] = _T[s, 0] * wz[0, i] + _T[s, 1] * wz[1, i] + _T[s, 2] * wz[2, i]
        if dw == 0.0 or (rate >= 0.0 and rate / (1.0 - rate) * dw < newton_tol):
            return True, it + 1
        dw_old = dw
    return False, _NEWTON_MAXITER


@njit(cache=True)
def _error_norm(t: float, h: float, y: np.ndarray, z: np.ndarray, f0: np.ndarray, n: int, par: np.ndarray,
                inv_m: np.ndarray, mu: np.ndarray, hill: bool, kvb: np.ndarray,
                lu_r: tuple[np.ndarray, np.ndarray, np.ndarray], scale: np.ndarray, refine: bool, rest: np.ndarray,
                damp: np.ndarray, stats: np.ndarray) -> float:
    """RADAU5's error estimate (MU_REAL / h - J)^-1 (f(y_n) + Z^T E / h), refined once after a rejection."""
    m = 6 * n
    ar = _MU_REAL / h + 0.0j
    ze = np.empty(m)
    fr = np.empty(m, dtype=np.complex128)
    err = np.empty(m, dtype=np.complex128)
    for i in range(m):
        ze[i] = (z[0, i] * _E[0] + z[1, i] * _E[1] + z[2, i] * _E[2]) / h
        fr[i] = f0[i] + ze[i]
    _solve(ar, n, kvb, lu_r[0], lu_r[1], lu_r[2], fr, err)
    re = err.real.copy()
    norm = _norm(re, scale, m)
    if refine and norm > 1.0:
        ystage = y.copy()
        for i in range(m):
            ystage[i] += re[i]
        tmp = np.empty(y.size)
        _fun(t, ystage, n, par, inv_m, mu, hill, rest, damp, tmp)
        stats[2] += 1
        for i in range(m):
            fr[i] = tmp[i] + ze[i]
        _solve(ar, n, kvb, lu_r[0], lu_r[1], lu_r[2], fr, err)
        re = err.real.copy()
        norm = _norm(re, scale, m)
    return norm


@njit(cache=True)
def _crossing(y: np.ndarray, q: np.ndarray, i: int) -> float:
    """Fraction of the step where component ``i`` of the collocation polynomial changes sign (bisection)."""
    lo = 0.0
    hi = 1.0
    glo = y[i]
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        gm = y[i] + q[i, 0] * mid + q[i, 1] * mid * mid + q[i, 2] * mid * mid * mid
        if (gm < 0.0) == (glo < 0.0) and gm != 0.0:
            lo = mid
            glo = gm
        else:
            hi = mid
        if hi - lo < 1e-15:
            break
    return hi


@njit(cache=True)
def _predict(h: float, h_old: float, err: float, err_old: float, safety: float) -> float:
    """Step factor of the predictive (Gustafsson) controller, before the MIN/MAX clamps."""
    mult = 1.0
    if err_old > 0.0 and h_old > 0.0:
        mult = h / h_old * (err_old / err) ** 0.25
    return float(safety * min(1.0, mult) * err ** -0.25)


@njit(cache=True)
def _attempt(t: float, h: float, y: np.ndarray, y_new: np.ndarray, z: np.ndarray, f0: np.ndarray, n: int,
             par: np.ndarray, inv_m: np.ndarray, mu: np.ndarray, hill: bool, kpb: np.ndarray, kvb: np.ndarray,
             lu_r: tuple[np.ndarray, np.ndarray, np.ndarray], lu_c: tuple[np.ndarray, np.ndarray, np.ndarray],
             guess: tuple[np.ndarray, np.ndarray, float],
             rtol: float, atol: float, rejected: bool, fst: np.ndarray, rest: np.ndarray, damp: np.ndarray,
             stats: np.ndarray) -> tuple[bool, float, int]:
    """One try of a step of size ``h``: (Newton converged, error norm, Newton iterations); fills ``z``, ``y_new``.

    ``guess``: the previous step's start, dense-output matrix and size (size <= 0: none, start from zero).
    """
    dim = 6 * n + 1
    m = 6 * n
    _factor(_MU_REAL / h + 0.0j, n, kpb, kvb, lu_r[0], lu_r[1], lu_r[2])
    _factor(_MU_COMPLEX / h, n, kpb, kvb, lu_c[0], lu_c[1], lu_c[2])
    stats[3] += 2
    scale = np.empty(m)
    for i in range(m):
        scale[i] = atol + abs(y[i]) * rtol
    z[:, :] = 0.0
    y_prev, q_prev, h_prev = guess
    if h_prev > 0.0:  # starting guess: the previous step's collocation polynomial, extrapolated
        for s in range(3):
            _dense(y_prev, q_prev, (t + _C[s] * h - (t - h_prev)) / h_prev, y_new)
            for i in range(dim):
                z[s, i] = y_new[i] - y[i]
    newton_tol = max(10.0 * _EPS / rtol, min(0.03, rtol ** 0.5))
    converged, n_iter = _newton(t, h, y, z, n, par, inv_m, mu, hill, kvb, lu_r, lu_c, scale,
                                newton_tol, fst, rest, damp, stats)
    if not converged:
        return False, math.inf, n_iter
    if par[4] != 0.0:  # the damping work: quadrature of the dashpot power at the converged stages
        for s in range(3):
            _fun(t + _C[s] * h, y + z[s], n, par, inv_m, mu, hill, rest, damp, fst[s])
        stats[2] += 3
        for s in range(3):
            z[s, m] = h * (_A[s, 0] * fst[0, m] + _A[s, 1] * fst[1, m] + _A[s, 2] * fst[2, m])
    else:
        z[0, m] = z[1, m] = z[2, m] = 0.0
    for i in range(dim):
        y_new[i] = y[i] + z[2, i]
    for i in range(m):
        scale[i] = atol + max(abs(y[i]), abs(y_new[i])) * rtol
    err = _error_norm(t, h, y, z, f0, n, par, inv_m, mu, hill, kvb, lu_r, scale, rejected, rest, damp, stats)
    return True, err, n_iter


@njit(cache=True)
def _emit(t: float, h: float, y: np.ndarray, y_new: np.ndarray, q: np.ndarray, i_sub: int, ev_t: np.ndarray,
          ev_y: np.ndarray, n_ev: int) -> int:
    """A horizontal crossing of the chord in the step (t, t + h] into ``ev_t``/``ev_y``: events found."""
    if (y[i_sub] < 0.0 <= y_new[i_sub] or y[i_sub] > 0.0 >= y_new[i_sub]) and y[i_sub] != 0.0:
        x = _crossing(y, q, i_sub)
        if n_ev < ev_t.size:
            ev_t[n_ev] = t + x * h
            _dense(y, q, x, ev_y[n_ev])
        n_ev += 1
    return n_ev


@njit(cache=True)
def _lu_buffers(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The block elimination's pivots, E_j and L_j of one system (see :func:`_factor`)."""
    return (np.empty((n, 3, 3), dtype=np.complex128), np.empty((n, 3, 3), dtype=np.complex128),
            np.empty((n, 3, 3), dtype=np.complex128))


def new_carry(n: int, h0: float = 1e-4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The carry of a run's first step: (h0, no controller memory, no previous step), y_prev, q_prev."""
    dim = 6 * n + 1
    return np.array([h0, -1.0, -1.0, -1.0]), np.zeros(dim), np.zeros((dim, 3))


@njit(cache=True)
def advance_step(y: np.ndarray, t0: float, t1: float, n: int, par: np.ndarray, inv_m: np.ndarray, mu: np.ndarray,
                 hill: bool, rtol: float, atol: float, max_steps: int, carry: np.ndarray, y_prev: np.ndarray,
                 q_prev: np.ndarray, ev_t: np.ndarray, ev_y: np.ndarray, stats: np.ndarray) -> tuple[int, int]:
    """Integrate (B1)-(B2) from ``t0`` to ``t1`` (``y`` updated in place); returns (status, events found).

    ``par``: R, m / m_N, L_0, EA, zeta, omega, C_D A R^2 / 2m, C_Dt d R^2 / 2, the wind (w_y, w_z amplitude,
    its phase), the step's start, the length law (l' = la + lb l), the tether's rest length at the start, the
    step's density and 1/H.  ``carry`` (in and out: a run's steps chain through it, so stepping a run in
    one call per schedule step is one integration): the next step size, the controller's last step and error
    (<= 0: none), the size of the last accepted step, whose start and dense-output matrix are ``y_prev`` and
    ``q_prev`` (<= 0: none; the Newton guess of the next step extrapolates it).  The last step is cut at ``t1``
    (within 1e-12 relative, so no sliver is left); a cut step leaves the controller's proposal and memory as
    they were.  ``ev_t``/``ev_y`` receive the chord's horizontal crossings (up to their size); ``stats``
    accumulates steps, rejected steps, right-hand sides and factorisations.
    """
    dim = 6 * n + 1
    y_new, f0, fst, z, q, rest, damp = np.empty(dim), np.empty(dim), np.empty((3, dim)), np.zeros((3, dim)), \
        np.zeros((dim, 3)), np.empty(n), np.empty(n)
    kpb, kvb = np.empty((n, 3, 3, 3)), np.empty((n, 3, 3, 3))
    lu_r, lu_c = _lu_buffers(n), _lu_buffers(n)
    t = t0
    h = carry[0]
    snap = 1e-12 * max(1.0, abs(t1))
    n_ev = 0
    _fun(t, y, n, par, inv_m, mu, hill, rest, damp, f0)
    stats[2] += 1
    steps0 = stats[0]
    while t1 - t > snap:
        if stats[0] - steps0 >= max_steps:
            return STATUS_MAX_STEPS, n_ev
        rate = _rest_and_damping(t, n, par, mu, rest, damp)
        _jac_blocks(y, n, par[0], inv_m, rest, rate, par[3], damp, par[5], hill, kpb, kvb)
        rejected = False
        h_prop = h
        while True:  # attempts of one step
            if h < _STEP_FLOOR * max(1.0, abs(t)):
                return STATUS_STEP_TOO_SMALL, n_ev
            last = t + h >= t1 - snap
            if last:
                h = t1 - t
            # the previous polynomial guesses the stages while it is not extrapolated past the step growth bound
            h_guess = carry[3] if carry[3] > 0.0 and h <= _MAX_FACTOR * carry[3] else -1.0
            converged, err_norm, n_iter = _attempt(t, h, y, y_new, z, f0, n, par, inv_m, mu, hill, kpb, kvb, lu_r,
                                                   lu_c, (y_prev, q_prev, h_guess), rtol, atol, rejected, fst,
                                                   rest, damp, stats)
            safety = _SAFETY * (2 * _NEWTON_MAXITER + 1) / (2 * _NEWTON_MAXITER + n_iter)
            if converged and err_norm <= 1.0:
                break
            h *= 0.5 if not converged else max(_MIN_FACTOR, _predict(h, carry[1], err_norm, carry[2], safety))
            rejected = True
            stats[1] += 1
        for i in range(dim):
            for c in range(3):
                q[i, c] = z[0, i] * _P[0, c] + z[1, i] * _P[1, c] + z[2, i] * _P[2, c]
        n_ev = _emit(t, h, y, y_new, q, 3 * n - 3, ev_t, ev_y, n_ev)
        err_safe = max(err_norm, 1e-10)
        h_next = h * min(_MAX_FACTOR, _predict(h, carry[1], err_safe, carry[2], safety))
        if last and h < h_prop and not rejected:  # cut at t1: the controller's proposal stands
            h_next = max(h_next, h_prop)
        else:
            carry[1] = h
            carry[2] = err_safe
        y_prev[:] = y
        q_prev[:, :] = q
        carry[3] = h
        y[:] = y_new
        stats[0] += 1
        h = h_next
        if last:
            break
        t = t + carry[3]
        _fun(t, y, n, par, inv_m, mu, hill, rest, damp, f0)
        stats[2] += 1
    carry[0] = h
    return STATUS_OK, n_ev
