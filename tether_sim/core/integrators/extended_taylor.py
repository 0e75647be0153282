"""Adaptive Taylor integrator of the extended model (E1), (E2), l' = la + lb l (numba, no ROS).

The equations of :mod:`tether_sim.core.integrators.extended` with the paper's drag (a = (0, ay, 0) constant on
an arc: no out-of-plane wind, no density gradient along the tether, a massless tether without drag)::

    theta'' = -2 (g - T phi') (1 + theta') - 3 s c - ay E        g = l'/l, T = tan(phi), E = c / (l cos(phi))
    phi''   = -2 g phi' - ((1 + theta')^2 + 3 c^2) sin(phi) cos(phi) + ay N,     N = sin(phi) s / l
    l'      = la + lb l                                                         (s, c = sin, cos theta)

are written as a sequence of series operations (products, sin/cos pairs, quotients), each coefficient k from
the coefficients below it (automatic Taylor differentiation, as heyoka builds it, here with the sums as
loops).  1/l is its own series (R l = 1), so g = la R + lb needs no product.  The step of order ORDER comes from
the last two coefficients of the angles and rates (and of l relative to l0), with the rule of
:func:`~tether_sim.core.integrators.taylor_adaptive.adaptive_h` (Jorba & Zou), capped at STEP_MAX_RAD and cut
at every arc end (a switch, the end of the reel law): a step never straddles a change of the parameters.
Samples are the covering step's polynomial; crossings of the horizontal are the roots of the theta
polynomial, with the exact exclusion and the scan of the paper's adaptive path
(:func:`~tether_sim.core.integrators.taylor_adaptive.may_cross`, ``scan_crossings``).

:func:`supported` says whether a schedule's parameter rows are of this form.  :func:`run_steps` (the library
run) takes the steps arc by arc and :func:`sample_at` (the ROS path's Stepper) the steps up to one sample,
both from :func:`arc_begin` and the same step function with the same operations in the same order, so the two
give the same bits (test_extended_taylor.py checks it); both report a tension <= 0 at the sample or a step end passed
instead of locating a slack event: the library run and the Stepper take RK8 steps from that step on, which
locate it.
"""

from __future__ import annotations

import math
from types import FunctionType
from typing import Any

import numpy as np
from numba import njit

from tether_sim.core.integrators.extended import NSTATE, tension_scaled
from tether_sim.core.integrators.taylor_adaptive import CROSS_ROOM, STEP_MAX_RAD, may_cross, poly_reach, scan_crossings
from tether_sim.core.integrators.taylor_tension import first_dip
from tether_sim.core.physics import SNAP

__all__ = ["ORDER", "supported", "series", "step_h", "arc_begin", "sample_at", "kernel_run_steps", "kernel_sample_at",
           "kernel_slack_in_step", "run_steps", "arc_starts", "run", "slack_in_step", "record_crossings"]

ORDER = 18
"""Taylor order of a step: truncation ~exp(-2 (n + 1)) of the step's scale.  On the benchmark's extended run
(bench_peers [4]) order 18 stays within 3e-13 rad of the RK8 path (20: 8e-14, 16: 5e-12) at 0.8x the cost of 20."""

_SAFETY = math.exp(-2.0) * math.exp(-0.7 / (ORDER - 1))
_LOG_STEP_MAX = math.log(STEP_MAX_RAD / _SAFETY)

# rows of the work array: the five states, then the intermediate series
TH, W, PH, V, L = 0, 1, 2, 3, 4
S, C, SP, CP, R, G, T, D, E, TV, P1, F1, SC, GV, O2, CC, SPCP, H, HS, M, N = range(5, 26)
NROWS = 26


def supported(qs: np.ndarray) -> bool:
    """True when every parameter row (extended.make_q's layout) has the paper's drag form: no out-of-plane
    wind (q[4]), no density gradient (q[7]), no tether drag (q[8]) or tether mass (q[9])."""
    return bool(qs.shape[0] > 0 and np.all(qs[:, 4] == 0.0) and np.all(qs[:, 7] == 0.0)
                and np.all(qs[:, 8] == 0.0) and np.all(qs[:, 9] == 0.0))


@njit(cache=True)
def _series_start(y: np.ndarray, la: float, lb: float, ay: float, x: np.ndarray) -> None:
    """Coefficient 0 of every series of :func:`series` and coefficient 1 of the states."""
    for i in range(NSTATE):
        x[i, 0] = y[i]
    one0 = 1.0 + y[1]
    s0 = x[S, 0] = math.sin(y[0])
    c0 = x[C, 0] = math.cos(y[0])
    sp0 = x[SP, 0] = math.sin(y[2])
    cp0 = x[CP, 0] = math.cos(y[2])
    r0 = x[R, 0] = 1.0 / y[4]
    g0 = x[G, 0] = la * r0 + lb
    t0 = x[T, 0] = sp0 / cp0
    d0 = x[D, 0] = y[4] * cp0
    x[E, 0] = c0 / d0
    x[TV, 0] = t0 * y[3]
    p0 = x[P1, 0] = g0 - x[TV, 0]
    x[F1, 0] = p0 * one0
    x[SC, 0] = s0 * c0
    x[GV, 0] = g0 * y[3]
    x[O2, 0] = one0 * one0
    x[CC, 0] = c0 * c0
    spcp0 = x[SPCP, 0] = sp0 * cp0
    h0 = x[H, 0] = x[O2, 0] + 3.0 * x[CC, 0]
    x[HS, 0] = h0 * spcp0
    m0 = x[M, 0] = sp0 * s0
    x[N, 0] = m0 * r0
    _next_state(x, 0, la, lb, ay)


@njit(cache=True)
def series(y: np.ndarray, la: float, lb: float, ay: float, n: int, x: np.ndarray) -> None:
    """Fill x[TH..L, 0..n] with the Taylor coefficients of the state ``y`` (theta, theta', phi, phi', l).

    Coefficient k of every product, quotient and sin/cos pair is its interior sum (j = 1 .. k-1: only
    coefficients below k) plus its end terms; the interior sums share three loops (independent accumulators
    side by side, grouped by the rows they read), and the end terms follow in the order the equations need
    them.
    """
    _series_start(y, la, lb, ay, x)
    one0 = 1.0 + y[1]
    s0, c0, sp0, cp0 = x[S, 0], x[C, 0], x[SP, 0], x[CP, 0]
    l0, v0, r0, g0, t0, d0, e0 = y[4], y[3], x[R, 0], x[G, 0], x[T, 0], x[D, 0], x[E, 0]
    p0, spcp0, h0, m0 = x[P1, 0], x[SPCP, 0], x[H, 0], x[M, 0]
    for k in range(1, n):
        # three loops of 5-7 accumulators each: the 18 of one loop spill out of the registers (1.4x slower)
        a_s = a_c = a_sc = a_cc = a_m = a_o2 = a_f1 = 0.0
        for j in range(1, k):
            i = k - j
            jth = j * x[TH, j]
            a_s += jth * x[C, i]
            a_c += jth * x[S, i]
            a_sc += x[S, j] * x[C, i]
            a_cc += x[C, j] * x[C, i]
            a_m += x[SP, j] * x[S, i]
            a_o2 += x[W, j] * x[W, i]
            a_f1 += x[P1, j] * x[W, i]
        a_sp = a_cp = a_spcp = a_t = a_d = a_hs = 0.0
        for j in range(1, k):
            i = k - j
            jph = j * x[PH, j]
            a_sp += jph * x[CP, i]
            a_cp += jph * x[SP, i]
            a_spcp += x[SP, j] * x[CP, i]
            a_t += x[T, j] * x[CP, i]
            a_d += x[L, j] * x[CP, i]
            a_hs += x[H, j] * x[SPCP, i]
        a_r = a_e = a_tv = a_gv = a_n = 0.0
        for j in range(1, k):
            i = k - j
            a_r += x[L, j] * x[R, i]
            a_e += x[E, j] * x[D, i]
            a_tv += x[T, j] * x[V, i]
            a_gv += x[G, j] * x[V, i]
            a_n += x[M, j] * x[R, i]
        sk = x[S, k] = (a_s + k * x[TH, k] * c0) / k
        ck = x[C, k] = -(a_c + k * x[TH, k] * s0) / k
        spk = x[SP, k] = (a_sp + k * x[PH, k] * cp0) / k
        cpk = x[CP, k] = -(a_cp + k * x[PH, k] * sp0) / k
        lk = x[L, k]
        vk = x[V, k]
        wk = x[W, k]
        rk = x[R, k] = -(a_r + lk * r0) / l0
        gk = x[G, k] = la * rk
        tk = x[T, k] = (spk - t0 * cpk - a_t) / cp0
        dk = x[D, k] = a_d + l0 * cpk + lk * cp0
        x[E, k] = (ck - e0 * dk - a_e) / d0
        x[TV, k] = a_tv + t0 * vk + tk * v0
        pk = x[P1, k] = gk - x[TV, k]
        x[F1, k] = a_f1 + p0 * wk + pk * one0
        x[SC, k] = a_sc + s0 * ck + sk * c0
        x[GV, k] = a_gv + g0 * vk + gk * v0
        o2k = x[O2, k] = a_o2 + 2.0 * one0 * wk
        cck = x[CC, k] = a_cc + 2.0 * c0 * ck
        spcpk = x[SPCP, k] = a_spcp + sp0 * cpk + spk * cp0
        hk = x[H, k] = o2k + 3.0 * cck
        x[HS, k] = a_hs + h0 * spcpk + hk * spcp0
        mk = x[M, k] = a_m + sp0 * sk + spk * s0
        x[N, k] = a_n + m0 * rk + mk * r0
        _next_state(x, k, la, lb, ay)


@njit(cache=True, inline="always")
def _next_state(x: np.ndarray, k: int, la: float, lb: float, ay: float) -> None:
    """Coefficient k + 1 of the states from coefficient k of the right-hand sides."""
    k1 = k + 1.0
    x[TH, k + 1] = x[W, k] / k1
    x[W, k + 1] = (-2.0 * x[F1, k] - 3.0 * x[SC, k] - ay * x[E, k]) / k1
    x[PH, k + 1] = x[V, k] / k1
    x[V, k + 1] = (-2.0 * x[GV, k] - x[HS, k] + ay * x[N, k]) / k1
    x[L, k + 1] = ((la + lb * x[L, 0]) if k == 0 else lb * x[L, k]) / k1


@njit(cache=True)
def step_h(x: np.ndarray, n: int) -> float:
    """Step from the last two coefficients (adaptive_h's rule) over the angles, rates and l / l0."""
    log_rho = math.inf
    for m in (n - 1, n):
        a = max(abs(x[TH, m]), abs(x[W, m]), abs(x[PH, m]), abs(x[V, m]), abs(x[L, m] / x[L, 0]))
        if a > 0.0:
            log_rho = min(log_rho, -math.log(a) / m)
    if log_rho > _LOG_STEP_MAX:
        return STEP_MAX_RAD
    return math.exp(log_rho) * _SAFETY


# the carried step (st): its start Psi, length, whether it ends its arc, the arc's end and parameters
XA, HH, LAST, B, LA, LB, AY = range(7)
NST = 7


@njit(cache=True)
def _eval(x: np.ndarray, n: int, h: float, st: np.ndarray, out: np.ndarray) -> float:
    """The state at offset ``h`` from the step start into ``out`` and T / (m omega^2) there (Eq. E3); the arc's
    parameters from the carried step ``st``.

    Horner on the five state rows and the sin/cos rows side by side; T from the sin/cos polynomials (no
    libm call per sample; they agree with sin and cos of the state to the series' accuracy).
    """
    la, lb, ay = st[LA], st[LB], st[AY]
    a0, a1, a2, a3, a4 = x[TH, n], x[W, n], x[PH, n], x[V, n], x[L, n]
    b0, b1, b2, b3 = x[S, n], x[C, n], x[SP, n], x[CP, n]
    for k in range(n - 1, -1, -1):
        a0 = a0 * h + x[TH, k]
        a1 = a1 * h + x[W, k]
        a2 = a2 * h + x[PH, k]
        a3 = a3 * h + x[V, k]
        a4 = a4 * h + x[L, k]
        b0 = b0 * h + x[S, k]
        b1 = b1 * h + x[C, k]
        b2 = b2 * h + x[SP, k]
        b3 = b3 * h + x[CP, k]
    out[TH], out[W], out[PH], out[V], out[L] = a0, a1, a2, a3, a4
    one = 1.0 + a1
    return a4 * (a3 * a3 + b3 * b3 * one * one + 3.0 * b3 * b3 * b1 * b1 - 1.0) - lb * (la + lb * a4) - ay * b3 * b0


@njit(cache=True)
def _take(st: np.ndarray, x: np.ndarray, y: np.ndarray, cbuf: np.ndarray, x_psi: np.ndarray, x_val: np.ndarray,
          x_w: np.ndarray, nx: int) -> int:
    """The step from st[XA] at state ``y``: its series into x, its length (cut at the arc end) into st, its
    crossings of the horizontal appended to x_* from index ``nx``; returns the new crossing count."""
    n = ORDER
    xa, b = st[XA], st[B]
    series(y, st[LA], st[LB], st[AY], n, x)
    h = step_h(x, n)
    last = not xa + h < b - SNAP
    if last:
        h = b - xa
    dip = first_dip(x, n, h, st[LA], st[LB], st[AY], W, V, L, S, C, CP, O2, CC)
    if dip < h:  # T reaches 0 inside the step (taylor_tension): it ends there, where the run sees the slack
        h, last = dip, False
    st[HH] = h
    st[LAST] = 1.0 if last else 0.0
    th1, _, r = poly_reach(x[TH], n, h)
    if may_cross(y[0], r):
        k = scan_crossings(x[TH], n, h, y[0], th1, cbuf[0], cbuf[1], cbuf[2])
        nx = record_crossings(cbuf, k, xa, x_psi, x_val, x_w, nx)
    return nx


@njit(cache=True, inline="always")
def record_crossings(cbuf: np.ndarray, k: int, xa: float, x_psi: np.ndarray, x_val: np.ndarray, x_w: np.ndarray,
                     nx: int) -> int:
    """The ``k`` crossings a step from ``xa`` found (cbuf's offsets, values, rates) into the crossing arrays, as
    far as they reach (the count goes on); returns the new count."""
    for e in range(k):
        if nx < x_psi.shape[0]:
            x_psi[nx] = xa + cbuf[0, e]
            x_val[nx] = cbuf[1, e]
            x_w[nx] = cbuf[2, e]
        nx += 1
    return nx


@njit(cache=True)
def arc_begin(st: np.ndarray, x: np.ndarray, y: np.ndarray, cbuf: np.ndarray, xa: float, b: float, q: np.ndarray,
              x_psi: np.ndarray, x_val: np.ndarray, x_w: np.ndarray, nx: int) -> int:
    """Begin the arc from ``xa`` to ``b`` with the parameter row ``q`` (extended.make_q's layout) at state
    ``y``: its first step (:func:`_take`); returns the new crossing count."""
    st[XA], st[B], st[LA], st[LB] = xa, b, q[0], q[1]
    st[AY] = -q[2] * abs(q[3]) * q[3]
    return _take(st, x, y, cbuf, x_psi, x_val, x_w, nx)


def _sample_at(st: np.ndarray, x: np.ndarray, y: np.ndarray, ye: np.ndarray, cbuf: np.ndarray, psi_s: float,
              arc_last: bool, x_psi: np.ndarray, x_val: np.ndarray, x_w: np.ndarray,
              nx: int) -> tuple[float, int, bool]:
    """The state at the sample ``psi_s`` into ``ye`` from the steps of the arc (taking the steps up to the one
    covering it); ``arc_last``: the sample is the arc's end (the last step's own end, so the next arc starts
    from it exactly).  Returns (T / (m omega^2) there, crossing count, taut: T > 0 at the sample and at every
    step end passed).  The operations of :func:`run_steps` for that sample."""
    n = ORDER
    taut = True
    while True:
        xa, h, last = st[XA], st[HH], st[LAST] != 0.0
        if last or psi_s <= xa + h:
            break
        if not _eval(x, n, h, st, y) > 0.0:
            taut = False
        if not math.isfinite(y[0]):
            for c in range(NSTATE):
                ye[c] = math.nan
            return math.nan, nx, taut
        st[XA] = xa + h
        nx = _take(st, x, y, cbuf, x_psi, x_val, x_w, nx)
    end = last and arc_last
    t = _eval(x, n, h if end else psi_s - xa, st, ye)
    if end:
        for c in range(NSTATE):
            y[c] = ye[c]
    return t, nx, taut and t > 0.0


@njit(cache=True, inline="always")
def _put(out_y: np.ndarray, out_t: np.ndarray, i: int, ye: np.ndarray, t: float, y: np.ndarray, end: bool) -> None:
    """Sample i: the state ``ye`` and T ``t``; at an arc's end also the next arc's start ``y``."""
    for c in range(NSTATE):
        out_y[i, c] = ye[c]
        if end:
            y[c] = ye[c]
    out_t[i] = t


def _run_steps(y0: np.ndarray, psi_a: np.ndarray, psi_b: np.ndarray, qs: np.ndarray, arc_first: np.ndarray,
               out_y: np.ndarray, out_t: np.ndarray, x_psi: np.ndarray, x_val: np.ndarray, x_w: np.ndarray,
               stop_on_slack: bool, stop_on_crossing: bool) -> tuple[int, int, int, float]:
    """extended.run's schedule (step i from psi_a[i] to psi_b[i] with qs[i]) by adaptive Taylor steps.

    An arc starts at every step i with ``arc_first[i]`` (its parameters those of qs[i]); Taylor steps end
    exactly at every arc end.  out_y[0] is y0 and out_y[i + 1] the state at psi_b[i]; out_t T / (m omega^2)
    there.  Crossings go to x_* (Psi, theta, theta').  ``stop_on_slack``: end before the first step whose
    sample or passed step end has T <= 0; ``stop_on_crossing``: end with the step whose interval holds the
    first crossing.  Returns (samples written, crossings found, the first step with T <= 0 (-1: none),
    max |theta| over the samples; nan when the state diverged).
    """
    n = ORDER
    x = np.zeros((NROWS, n + 2))
    st = np.zeros(NST)
    y = y0.copy()
    ye = np.empty(NSTATE)
    cbuf = np.empty((3, CROSS_ROOM))
    for c in range(NSTATE):
        out_y[0, c] = y[c]
    out_t[0] = tension_scaled(0.0, y, qs[0])
    fail = -1 if out_t[0] > 0.0 else 0
    max_abs = abs(y[0])
    nx = 0
    m = psi_a.shape[0]
    s = 0
    while s < m:
        j = s + 1  # the arc: steps s .. j - 1
        while j < m and not arc_first[j]:
            j += 1
        # the steps and samples of sample_at, one arc at a time (the same operations in the same order)
        nx = arc_begin(st, x, y, cbuf, psi_a[s], psi_b[j - 1], qs[s], x_psi, x_val, x_w, nx)
        xa = psi_a[s]
        while True:
            h, last = st[HH], st[LAST] != 0.0
            xe = xa + h
            while s < j and (last or psi_b[s] <= xe):
                end = last and s == j - 1
                t = _eval(x, n, h if end else psi_b[s] - xa, st, ye)
                if not t > 0.0 and fail < 0:
                    fail = s
                    if stop_on_slack:
                        return s + 1, nx, fail, max_abs
                _put(out_y, out_t, s + 1, ye, t, y, end)
                max_abs = max(max_abs, abs(ye[0]))
                if not math.isfinite(ye[0]):
                    return s + 2, nx, fail, math.nan
                s += 1
                if stop_on_crossing and nx > 0 and x_psi[0] <= psi_b[s - 1]:
                    return s + 1, nx, fail, max_abs
            if last:
                break
            if not _eval(x, n, h, st, y) > 0.0 and fail < 0:
                fail = s
                if stop_on_slack:
                    return s + 1, nx, fail, max_abs
            if not math.isfinite(y[0]):
                _put(out_y, out_t, s + 1, y, math.nan, y, False)
                return s + 2, nx, fail, math.nan
            xa = st[XA] = xe
            nx = _take(st, x, y, cbuf, x_psi, x_val, x_w, nx)
    return m + 1, nx, fail, max_abs


def _for_kernel(loop: Any, kernel: dict[str, Any], name: str) -> Any:
    """The compiled ``loop`` (:func:`_run_steps` or :func:`_sample_at`) of the Taylor kernel whose module
    namespace is ``kernel``: the one loop with that module's arc_begin, _take, _eval (the contract of this
    module's: the carried step's XA, HH, LAST in st[0:3]), NROWS and NST as its globals.  It is a function of
    that module (its file, its ``name``), so numba caches it there and keys the cache on that file and on the
    loop's bytecode (a compiled caller taking the kernel's functions as values, or a closure over them, gets a
    new cache entry in every process)."""
    names = ("arc_begin", "_take", "_eval", "NROWS", "NST", "__name__", "__file__")
    code = loop.__code__.replace(co_filename=kernel["__file__"], co_name=name, co_qualname=name)
    fn = FunctionType(code, {**loop.__globals__, **{k: kernel[k] for k in names}}, name)
    fn.__doc__ = loop.__doc__
    return njit(cache=True)(fn)


def kernel_run_steps(kernel: dict[str, Any]) -> Any:
    """:func:`run_steps` of the Taylor kernel whose module namespace is ``kernel`` (:func:`_for_kernel`)."""
    return _for_kernel(_run_steps, kernel, "run_steps")


def kernel_sample_at(kernel: dict[str, Any]) -> Any:
    """:func:`sample_at` of the Taylor kernel whose module namespace is ``kernel`` (:func:`_for_kernel`)."""
    return _for_kernel(_sample_at, kernel, "sample_at")


run_steps = kernel_run_steps(globals())
sample_at = kernel_sample_at(globals())


def arc_starts(qs: np.ndarray, first: np.ndarray | None = None) -> np.ndarray:
    """Where an arc starts: step 0, every step whose parameters (all but q[6], the step's start) differ from
    the previous step's, and the steps ``first`` (e.g. a schedule's arc starts)."""
    a = np.zeros(qs.shape[0], dtype=np.bool_)
    if a.size:
        a[0] = True
        cols = [c for c in range(qs.shape[1]) if c != 6]
        a[1:] = np.any(qs[1:, cols] != qs[:-1, cols], axis=1)
    if first is not None:
        a[first] = True
    return a


def run(y0: np.ndarray, psi_a: np.ndarray, psi_b: np.ndarray, qs: np.ndarray, out_y: np.ndarray, out_t: np.ndarray,
        x_psi: np.ndarray, x_val: np.ndarray, x_w: np.ndarray) -> tuple[int, bool, float]:
    """:func:`run_steps` over the arcs of equal parameters (:func:`arc_starts`), through to the end.

    Returns (crossings found, taut: False when the tension is <= 0 at a sample or a step end, max |theta| over
    the samples).
    """
    _, nx, fail, max_abs = run_steps(y0, psi_a, psi_b, qs, arc_starts(qs), out_y, out_t, x_psi, x_val, x_w,
                                     False, False)
    return nx, fail < 0, max_abs


def _slack_in_step(y0: np.ndarray, h_step: float, q: np.ndarray, out: np.ndarray) -> float:
    """The first zero of T / (m omega^2) on [0, ``h_step``] by fresh Taylor steps from ``y0`` with the parameter
    row ``q`` (one arc: :func:`arc_begin`, then :func:`_take`, whose check of T inside each step ends the step at
    its first zero): its offset, the state there into ``out``; -1.0 when the step stays taut.  The slack event
    of a step the RK8 steps took over from these steps when their samples of T miss a dip the polynomials
    hold."""
    n = ORDER
    x = np.zeros((NROWS, n + 2))
    st = np.zeros(NST)
    y = y0.copy()
    cbuf = np.empty((3, CROSS_ROOM))
    xc = np.empty(CROSS_ROOM)  # the steps' crossings: not kept
    arc_begin(st, x, y, cbuf, 0.0, h_step, q, xc, xc, xc, 0)
    while True:
        h, last = st[HH], st[LAST] != 0.0
        if not _eval(x, n, h, st, out) > 0.0:
            return st[XA] + h
        if last or not math.isfinite(out[0]):
            return -1.0
        y[:] = out
        st[XA] += h
        _take(st, x, y, cbuf, xc, xc, xc, 0)


def kernel_slack_in_step(kernel: dict[str, Any]) -> Any:
    """:func:`slack_in_step` of the Taylor kernel whose module namespace is ``kernel`` (:func:`_for_kernel`)."""
    return _for_kernel(_slack_in_step, kernel, "slack_in_step")


slack_in_step = kernel_slack_in_step(globals())
