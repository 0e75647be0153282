"""Batches of two-level runs in lock-step lanes: LANES trajectories share each series build (numba, no ROS).

A batch spends most of its time building the series of Eq. (1) (:func:`~tether_sim.core.integrators.taylor.series`,
three sums of k terms for every coefficient k).  Here LANES trajectories advance together, one adaptive step
each per round: their series are built side by side (:func:`series_lanes`, the same recurrences with the
lanes' accumulators in separate registers, compiled with LLVM's SLP vectoriser so each sum runs as
4-wide vector operations), and everything else of the step (its length, end state, crossing bound and scan,
max |theta|) is :func:`~tether_sim.core.integrators.taylor_adaptive.adaptive_close` on each lane in turn (the
step length and :func:`poly_reach_lanes` side by side first).
A lane whose trajectory ends takes the next one of the batch, so the lanes stay full.

Every lane makes the arithmetic of :func:`~tether_sim.core.integrators.taylor_adaptive.run_adaptive` (the
series' operations in the same order, each step's rest by the same function), so a batch member equals the
single run to the bit.  Each step is also certified taut from its series
(:func:`~tether_sim.core.integrators.batch_slack.step_taut`); a member with a step it cannot certify, and every
smooth-blend member (width > 0), is the single run with its samples and their slack search
(:func:`~tether_sim.core.integrators.batch_slack.single_with_slack`), which ends at a slack event.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit, prange
from numba.core import config

from tether_sim.core.integrators.batch_slack import single_with_slack, step_taut
from tether_sim.core.integrators.taylor import MAX_CROSSINGS_BATCH, day_weight
from tether_sim.core.integrators.taylor_adaptive import (
    AD_C,
    AD_MAX,
    AD_TH0,
    AD_TH1,
    AD_W0,
    AD_W1,
    AD_X,
    AD_XE,
    ADAPTIVE_ORDER,
    CROSS_ROOM,
    adaptive_close,
    adaptive_cut,
    adaptive_h_last,
)
from tether_sim.core.physics import SNAP
from tether_sim.core.schedule import arc_steps

__all__ = ["LANES", "series_lanes", "poly_reach_lanes", "run_lanes", "run_batch_lanes", "run_batch_lanes_threads"]

LANES = 8
"""Trajectories per series build: two AVX2 registers of float64 per sum (4 lanes leave the vector adds waiting on
each other's latency; 8 measured 1.3x faster per lane)."""

_ROWS = ADAPTIVE_ORDER + 2
_CHUNK = 64
"""Trajectories per thread task of :func:`run_batch_lanes_threads` (each task refills its own lanes)."""


def _series_lanes(theta: np.ndarray, w: np.ndarray, c: np.ndarray, u: np.ndarray, ju: np.ndarray, s: np.ndarray,
                  co: np.ndarray, acc: np.ndarray) -> None:
    """:func:`~tether_sim.core.integrators.taylor.series` of order ADAPTIVE_ORDER for LANES states at once.

    Column q of ``u`` (rows 0..ADAPTIVE_ORDER) receives the coefficients of lane q; ``ju`` holds k u_k,
    ``s``, ``co`` the series of sin and cos theta, ``acc`` (3 x LANES) the sums of one order.  Each lane's
    operations are those of ``series`` in the same order; the lanes are written out as separate scalars so
    the SLP vectoriser packs them (two AVX2 registers per sum: independent chains hide the add latency).
    """
    n = ADAPTIVE_ORDER
    for q in range(LANES):
        u[0, q] = theta[q]
        u[1, q] = w[q]
        s0 = math.sin(theta[q])
        c0 = math.cos(theta[q])
        s[0, q] = s0
        co[0, q] = c0
        u[2, q] = (c[q] * c0 - 3.0 * (s0 * c0)) / 2.0
    a0, a1, a2, a3, a4, a5, a6, a7 = s[0, 0], s[0, 1], s[0, 2], s[0, 3], s[0, 4], s[0, 5], s[0, 6], s[0, 7]
    b0, b1, b2, b3, b4, b5, b6, b7 = co[0, 0], co[0, 1], co[0, 2], co[0, 3], co[0, 4], co[0, 5], co[0, 6], co[0, 7]
    for k in range(1, n - 1):
        ku0, ku1, ku2, ku3, ku4, ku5, ku6, ku7 = (k * u[k, 0], k * u[k, 1], k * u[k, 2], k * u[k, 3], k * u[k, 4],
                                                  k * u[k, 5], k * u[k, 6], k * u[k, 7])
        ju[k, 0], ju[k, 1], ju[k, 2], ju[k, 3], ju[k, 4], ju[k, 5], ju[k, 6], ju[k, 7] = (ku0, ku1, ku2, ku3, ku4,
                                                                                          ku5, ku6, ku7)
        ss0, ss1, ss2, ss3, ss4, ss5, ss6, ss7 = (ku0 * b0, ku1 * b1, ku2 * b2, ku3 * b3, ku4 * b4, ku5 * b5,
                                                  ku6 * b6, ku7 * b7)
        cc0, cc1, cc2, cc3, cc4, cc5, cc6, cc7 = (ku0 * a0, ku1 * a1, ku2 * a2, ku3 * a3, ku4 * a4, ku5 * a5,
                                                  ku6 * a6, ku7 * a7)
        pp0 = pp1 = pp2 = pp3 = pp4 = pp5 = pp6 = pp7 = 0.0
        for j in range(1, k):
            m = k - j
            x0, x1, x2, x3, x4, x5, x6, x7 = (ju[j, 0], ju[j, 1], ju[j, 2], ju[j, 3], ju[j, 4], ju[j, 5], ju[j, 6],
                                              ju[j, 7])
            y0, y1, y2, y3, y4, y5, y6, y7 = (co[m, 0], co[m, 1], co[m, 2], co[m, 3], co[m, 4], co[m, 5], co[m, 6],
                                              co[m, 7])
            ss0, ss1, ss2, ss3, ss4, ss5, ss6, ss7 = (ss0 + x0 * y0, ss1 + x1 * y1, ss2 + x2 * y2, ss3 + x3 * y3,
                                                      ss4 + x4 * y4, ss5 + x5 * y5, ss6 + x6 * y6, ss7 + x7 * y7)
            cc0, cc1, cc2, cc3, cc4, cc5, cc6, cc7 = (cc0 + x0 * s[m, 0], cc1 + x1 * s[m, 1], cc2 + x2 * s[m, 2],
                                                      cc3 + x3 * s[m, 3], cc4 + x4 * s[m, 4], cc5 + x5 * s[m, 5],
                                                      cc6 + x6 * s[m, 6], cc7 + x7 * s[m, 7])
            pp0, pp1, pp2, pp3, pp4, pp5, pp6, pp7 = (pp0 + s[j, 0] * y0, pp1 + s[j, 1] * y1, pp2 + s[j, 2] * y2,
                                                      pp3 + s[j, 3] * y3, pp4 + s[j, 4] * y4, pp5 + s[j, 5] * y5,
                                                      pp6 + s[j, 6] * y6, pp7 + s[j, 7] * y7)
        acc[0, 0], acc[0, 1], acc[0, 2], acc[0, 3], acc[0, 4], acc[0, 5], acc[0, 6], acc[0, 7] = (ss0, ss1, ss2, ss3,
                                                                                                  ss4, ss5, ss6, ss7)
        acc[1, 0], acc[1, 1], acc[1, 2], acc[1, 3], acc[1, 4], acc[1, 5], acc[1, 6], acc[1, 7] = (cc0, cc1, cc2, cc3,
                                                                                                  cc4, cc5, cc6, cc7)
        acc[2, 0], acc[2, 1], acc[2, 2], acc[2, 3], acc[2, 4], acc[2, 5], acc[2, 6], acc[2, 7] = (pp0, pp1, pp2, pp3,
                                                                                                  pp4, pp5, pp6, pp7)
        d = (k + 1) * (k + 2)
        for q in range(LANES):
            sk, ck = acc[0, q] / k, -acc[1, q] / k
            s[k, q], co[k, q] = sk, ck
            u[k + 2, q] = (c[q] * ck - 3.0 * (acc[2, q] + (s[0, q] * ck + sk * co[0, q]))) / d


def _compile_vectorised(fn: Callable[..., None], signature: str) -> Any:
    """``njit(signature, cache=True)(fn)`` compiled now with LLVM's SLP vectoriser on (numba's default has it
    off); the setting is restored at once, so no other function is compiled with it."""
    previous = config.SLP_VECTORIZE
    config.SLP_VECTORIZE = 1
    try:
        return njit(signature, cache=True)(fn)
    finally:
        config.SLP_VECTORIZE = previous


series_lanes = _compile_vectorised(_series_lanes, "void(float64[::1], float64[::1], float64[::1], float64[:, ::1], "
                                                  "float64[:, ::1], float64[:, ::1], float64[:, ::1], float64[:, ::1])")


def _poly_reach_lanes(u: np.ndarray, h: np.ndarray, th: np.ndarray, dth: np.ndarray, r: np.ndarray) -> None:
    """:func:`~tether_sim.core.integrators.taylor_adaptive.poly_reach` of order ADAPTIVE_ORDER for LANES columns
    of ``u``, each at its own ``h``: theta, theta' and the reach into ``th``, ``dth``, ``r`` (same operations)."""
    n = ADAPTIVE_ORDER
    h0, h1, h2, h3, h4, h5, h6, h7 = h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7]
    t0, t1, t2, t3, t4, t5, t6, t7 = u[n, 0], u[n, 1], u[n, 2], u[n, 3], u[n, 4], u[n, 5], u[n, 6], u[n, 7]
    d0, d1, d2, d3, d4, d5, d6, d7 = (n * u[n, 0], n * u[n, 1], n * u[n, 2], n * u[n, 3], n * u[n, 4], n * u[n, 5],
                                      n * u[n, 6], n * u[n, 7])
    e0, e1, e2, e3, e4, e5, e6, e7 = (abs(u[n, 0]), abs(u[n, 1]), abs(u[n, 2]), abs(u[n, 3]), abs(u[n, 4]),
                                      abs(u[n, 5]), abs(u[n, 6]), abs(u[n, 7]))
    for k in range(n - 1, 0, -1):
        t0, t1, t2, t3, t4, t5, t6, t7 = (t0 * h0 + u[k, 0], t1 * h1 + u[k, 1], t2 * h2 + u[k, 2], t3 * h3 + u[k, 3],
                                          t4 * h4 + u[k, 4], t5 * h5 + u[k, 5], t6 * h6 + u[k, 6], t7 * h7 + u[k, 7])
        d0, d1, d2, d3, d4, d5, d6, d7 = (d0 * h0 + k * u[k, 0], d1 * h1 + k * u[k, 1], d2 * h2 + k * u[k, 2],
                                          d3 * h3 + k * u[k, 3], d4 * h4 + k * u[k, 4], d5 * h5 + k * u[k, 5],
                                          d6 * h6 + k * u[k, 6], d7 * h7 + k * u[k, 7])
        e0, e1, e2, e3, e4, e5, e6, e7 = (e0 * h0 + abs(u[k, 0]), e1 * h1 + abs(u[k, 1]), e2 * h2 + abs(u[k, 2]),
                                          e3 * h3 + abs(u[k, 3]), e4 * h4 + abs(u[k, 4]), e5 * h5 + abs(u[k, 5]),
                                          e6 * h6 + abs(u[k, 6]), e7 * h7 + abs(u[k, 7]))
    th[0], th[1], th[2], th[3], th[4], th[5], th[6], th[7] = (t0 * h0 + u[0, 0], t1 * h1 + u[0, 1], t2 * h2 + u[0, 2],
                                                              t3 * h3 + u[0, 3], t4 * h4 + u[0, 4], t5 * h5 + u[0, 5],
                                                              t6 * h6 + u[0, 6], t7 * h7 + u[0, 7])
    dth[0], dth[1], dth[2], dth[3], dth[4], dth[5], dth[6], dth[7] = d0, d1, d2, d3, d4, d5, d6, d7
    r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7] = (e0 * h0, e1 * h1, e2 * h2, e3 * h3, e4 * h4, e5 * h5, e6 * h6,
                                                      e7 * h7)


poly_reach_lanes = _compile_vectorised(_poly_reach_lanes, "void(float64[:, ::1], float64[::1], float64[::1], "
                                                          "float64[::1], float64[::1])")


@njit(cache=True)
def _arc_start(st: np.ndarray, psi: float, theta: float, w: float, psi_end: float, psi1: float, c_day: float,
               c_night: float, step: float) -> float:
    """Set ``st`` to start the arc holding ``psi`` (run_adaptive's C and adaptive_begin's record); its end."""
    b, nsteps = arc_steps(psi, psi_end, psi1, step)
    h = (b - psi) / nsteps
    st[AD_X] = psi
    st[AD_TH0] = theta
    st[AD_W0] = w
    st[AD_C] = c_night + (c_day - c_night) * day_weight(psi + 0.5 * h, psi1, 0.0)
    st[AD_MAX] = max(st[AD_MAX], abs(theta))
    return b


@njit(cache=True)
def _scalar_one(k: int, theta0: np.ndarray, w0: np.ndarray, psi0: np.ndarray, psi_end: np.ndarray,
                psi1: np.ndarray, c_day: np.ndarray, c_night: np.ndarray, width: np.ndarray, step: np.ndarray,
                first_psi: np.ndarray, n_cross: np.ndarray, theta_end: np.ndarray, w_end: np.ndarray,
                max_abs: np.ndarray, slack_psi: np.ndarray) -> None:
    """Trajectory ``k`` by the single run with its slack search (:func:`single_with_slack`)."""
    out = single_with_slack(theta0[k], w0[k], psi0[k], psi_end[k], psi1[k], c_day[k], c_night[k], width[k],
                            step[k])
    first_psi[k], n_cross[k], theta_end[k], w_end[k], max_abs[k], slack_psi[k] = out


@njit(cache=True)
def _take(q: int, nxt: int, hi: int, st: np.ndarray, bend: np.ndarray, traj: np.ndarray, nx: np.ndarray,
          theta0: np.ndarray, w0: np.ndarray, psi0: np.ndarray, psi_end: np.ndarray, psi1: np.ndarray,
          c_day: np.ndarray, c_night: np.ndarray, width: np.ndarray, step: np.ndarray, first_psi: np.ndarray,
          n_cross: np.ndarray, theta_end: np.ndarray, w_end: np.ndarray, max_abs: np.ndarray,
          slack_psi: np.ndarray) -> int:
    """Lane ``q`` takes the next two-level trajectory from ``nxt`` (others run whole on the way); the new ``nxt``.

    ``traj[q]`` is the trajectory taken, or -1 when none is left below ``hi``.
    """
    traj[q] = -1
    while nxt < hi:
        k = nxt
        nxt += 1
        if width[k] != 0.0 or not psi0[k] < psi_end[k] - SNAP:
            _scalar_one(k, theta0, w0, psi0, psi_end, psi1, c_day, c_night, width, step, first_psi, n_cross,
                        theta_end, w_end, max_abs, slack_psi)
            continue
        st[q, :] = 0.0
        st[q, AD_MAX] = abs(theta0[k])
        bend[q] = _arc_start(st[q], psi0[k], theta0[k], w0[k], psi_end[k], psi1[k], c_day[k], c_night[k], step[k])
        traj[q] = k
        nx[q] = 0
        break
    return nxt


@njit(cache=True)
def run_lanes(lo: int, hi: int, theta0: np.ndarray, w0: np.ndarray, psi0: np.ndarray, psi_end: np.ndarray,
              psi1: np.ndarray, c_day: np.ndarray, c_night: np.ndarray, width: np.ndarray, step: np.ndarray,
              first_psi: np.ndarray, n_cross: np.ndarray, theta_end: np.ndarray, w_end: np.ndarray,
              max_abs: np.ndarray, slack_psi: np.ndarray) -> None:
    """Trajectories ``lo`` .. ``hi - 1`` of a batch (the arrays of :func:`run_batch_lanes`), LANES at a time."""
    st = np.zeros((LANES, 8))
    bend = np.zeros(LANES)
    traj = np.full(LANES, -1, dtype=np.int64)
    nx = np.zeros(LANES, dtype=np.int64)
    xb = np.empty((LANES, 3, MAX_CROSSINGS_BATCH))
    u4 = np.zeros((_ROWS, LANES))
    ju4 = np.zeros((_ROWS, LANES))
    s4 = np.zeros((_ROWS, LANES))
    co4 = np.zeros((_ROWS, LANES))
    acc = np.zeros((3, LANES))
    ul = np.empty(_ROWS)
    cbuf = np.empty((3, CROSS_ROOM))
    th_in = np.zeros(LANES)
    w_in = np.zeros(LANES)
    c_in = np.zeros(LANES)
    h4 = np.zeros(LANES)
    th4 = np.zeros(LANES)
    w4 = np.zeros(LANES)
    r4 = np.zeros(LANES)
    n = ADAPTIVE_ORDER
    nxt = lo
    busy = 0
    for q in range(LANES):
        nxt = _take(q, nxt, hi, st, bend, traj, nx, theta0, w0, psi0, psi_end, psi1, c_day, c_night, width, step,
                    first_psi, n_cross, theta_end, w_end, max_abs, slack_psi)
        busy += traj[q] >= 0
    while busy > 0:
        for q in range(LANES):  # an idle lane keeps its last inputs: its series is built and not read
            if traj[q] >= 0:
                th_in[q] = st[q, AD_TH0]
                w_in[q] = st[q, AD_W0]
                c_in[q] = st[q, AD_C]
        series_lanes(th_in, w_in, c_in, u4, ju4, s4, co4, acc)
        for q in range(LANES):
            if traj[q] >= 0:
                h4[q] = adaptive_cut(st[q], adaptive_h_last(u4[n - 1, q], u4[n, q], n), bend[q])
        poly_reach_lanes(u4, h4, th4, w4, r4)
        for q in range(LANES):
            if traj[q] < 0:
                continue
            for i in range(n + 1):
                ul[i] = u4[i, q]
            sq = st[q]
            nx[q] = adaptive_close(sq, ul, cbuf, h4[q], th4[q], w4[q], r4[q], xb[q, 0], xb[q, 1], xb[q, 2], nx[q])
            k = traj[q]
            if not step_taut(u4, s4, co4, q, h4[q], sq[AD_C], sq[AD_W1], r4[q]):  # g may reach 0: the single run
                _scalar_one(k, theta0, w0, psi0, psi_end, psi1, c_day, c_night, width, step, first_psi, n_cross,
                            theta_end, w_end, max_abs, slack_psi)
                nxt = _take(q, nxt, hi, st, bend, traj, nx, theta0, w0, psi0, psi_end, psi1, c_day, c_night, width,
                            step, first_psi, n_cross, theta_end, w_end, max_abs, slack_psi)
                busy -= traj[q] < 0
                continue
            if sq[AD_XE] < bend[q]:  # the arc goes on: the next step starts at this one's end
                sq[AD_X] = sq[AD_XE]
                sq[AD_TH0] = sq[AD_TH1]
                sq[AD_W0] = sq[AD_W1]
                continue
            if bend[q] < psi_end[k] - SNAP:  # the next arc
                bend[q] = _arc_start(sq, bend[q], sq[AD_TH1], sq[AD_W1], psi_end[k], psi1[k], c_day[k], c_night[k],
                                     step[k])
                continue
            first_psi[k] = xb[q, 0, 0] if nx[q] > 0 else np.nan
            n_cross[k] = nx[q]
            theta_end[k] = sq[AD_TH1]
            w_end[k] = sq[AD_W1]
            max_abs[k] = sq[AD_MAX]
            slack_psi[k] = np.nan
            nxt = _take(q, nxt, hi, st, bend, traj, nx, theta0, w0, psi0, psi_end, psi1, c_day, c_night, width,
                        step, first_psi, n_cross, theta_end, w_end, max_abs, slack_psi)
            busy -= traj[q] < 0


@njit(cache=True)
def run_batch_lanes(theta0: np.ndarray, w0: np.ndarray, psi0: np.ndarray, psi_end: np.ndarray, psi1: np.ndarray,
                    c_day: np.ndarray, c_night: np.ndarray, width: np.ndarray, step: np.ndarray,
                    first_psi: np.ndarray, n_cross: np.ndarray, theta_end: np.ndarray, w_end: np.ndarray,
                    max_abs: np.ndarray, slack_psi: np.ndarray) -> None:
    """Every trajectory of a batch in lanes, one thread: each as its single run
    (:func:`~tether_sim.core.integrators.batch_slack.single_with_slack`, bit for bit); ``slack_psi`` its slack
    event (NaN: taut)."""
    run_lanes(0, theta0.shape[0], theta0, w0, psi0, psi_end, psi1, c_day, c_night, width, step, first_psi, n_cross,
              theta_end, w_end, max_abs, slack_psi)


@njit(cache=True, parallel=True)
def run_batch_lanes_threads(theta0: np.ndarray, w0: np.ndarray, psi0: np.ndarray, psi_end: np.ndarray,
                            psi1: np.ndarray, c_day: np.ndarray, c_night: np.ndarray, width: np.ndarray,
                            step: np.ndarray, first_psi: np.ndarray, n_cross: np.ndarray, theta_end: np.ndarray,
                            w_end: np.ndarray, max_abs: np.ndarray, slack_psi: np.ndarray) -> None:
    """:func:`run_batch_lanes` spread over the cores: chunks of _CHUNK trajectories as numba thread tasks.

    Call it from one thread at a time: numba's default threading layer is not re-entrant.
    """
    n = theta0.shape[0]
    chunks = (n + _CHUNK - 1) // _CHUNK
    for i in prange(chunks):
        run_lanes(i * _CHUNK, min((i + 1) * _CHUNK, n), theta0, w0, psi0, psi_end, psi1, c_day, c_night, width,
                  step, first_psi, n_cross, theta_end, w_end, max_abs, slack_psi)
