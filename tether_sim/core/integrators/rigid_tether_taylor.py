"""Adaptive Taylor integrator of the rigid tether in the orbit plane with its own mass and drag and the drag at
the subsatellite's altitude (numba, no ROS).

The equations of :mod:`tether_sim.core.integrators.extended` at phi = phi' = 0 with no out-of-plane wind (the
motion then stays in the plane), the tether terms of :mod:`tether_sim.core.tether`::

    theta'' = -2 g (1 + theta') + cos(theta) [K (A E / l + D sigma cos(theta) F1(X)) - 3 sin(theta)]    (1'')
    l'      = la + lb l,        T / (m omega^2) = l ((1 + theta')^2 + 3 cos^2(theta) - 1) - lb l' + A E sin(theta)

with K = 1 / k_I = 1 / (1 + mu l / 3) and g = (I'/I) / 2 = l'/l + (mu / 6) l' K (the tether paid out at the
main body), X = kappa l cos(theta), E = exp(X) (E_s, the subsatellite's density factor), F1(X) =
int_0^1 u e^{X u} du (the tether drag's moment), A = d0 |wy| wy and D = dt |wy| wy (extended.make_q's q[2],
q[8], q[3]) and sigma = sign(cos(theta)): the tether's drag C_t |cos theta| cos theta 2 F1 of (1').  At phi = 0
this is (E1) with |w_n| = |wy| |cos(theta)|; with mu = kappa = dt = 0 it is the paper's Eq. (1).

Series (coefficient k of every row from the rows below k, as in
:mod:`tether_sim.core.integrators.extended_taylor`): sin/cos of theta; 1/l and 1/k_I as quotients (R l = 1, K k_I
= 1); E by the exponential's recurrence E' = X' E; F1(X) by a rule of f1_radau_tableau (ALPHA + BETA X + W_END E +
sum_i w_i exp(u_i X): the value and slope at u = 0 cost no series, the node u = 1 is E itself; FREE_MIN to
NODES_MAX free nodes per arc from |X| <= kappa l_max, relative error below 4e-16; none at kappa = 0, where F1 =
1/2 exactly and E = 1, or without tether drag): the recurrence of x F1' = e^x - 2 F1 divides by X(t_0), which
vanishes at every horizontal. sigma is constant over a step: with tether drag a step ends at the first crossing of
the horizontal (cos(theta) = 0, the crossing event), so the next step starts with the other sign (and theta moved
by ulps to the crossing's far side, so the step does not find it again); sigma of any other step is the sign of
cos(theta) just after its start (cos theta_0 - DEDUP sin theta_0 theta'_0). At a constant length the rows of l,
1/l, K and g are constants (:func:`_series_fixed`).

The step rule, the crossing exclusion and scan and the library run's loop are those of extended_taylor
(:func:`~tether_sim.core.integrators.extended_taylor.step_h`, ``may_cross``, ``scan_crossings``,
``kernel_run_steps``):
:func:`run_steps` (the library run) and :func:`sample_at` (the Stepper) take the same steps with the same
operations in the same order, so the two give the same bits.  A step ends at the first zero of T inside it
(:func:`~tether_sim.core.integrators.rigid_tension.first_dip`, a dip between samples included); both report a
tension <= 0 at a sample or a step end passed, the RK8 steps locate the slack event from that schedule step, and
when they miss a dip the polynomials hold, :func:`slack_in_step` gives its zero.  Out-of-plane motion, an
out-of-plane wind, a density that changes within an arc (a smooth blend, NRLMSIS along the track) and
|X| > X_MAX stay on the RK8 steps
(:func:`supported`; NRLMSIS's day and night densities are constant on the arcs and take these steps).
"""

from __future__ import annotations

import math
import sys
from types import ModuleType

import numpy as np
from numba import njit

from tether_sim.core.integrators import extended_taylor, rigid_tension
from tether_sim.core.integrators import f1_radau_tableau as radau
from tether_sim.core.integrators.extended_taylor import ORDER, record_crossings, step_h
from tether_sim.core.integrators.taylor import horizontal_index
from tether_sim.core.integrators.taylor_adaptive import may_cross, poly_reach, scan_crossings
from tether_sim.core.physics import SNAP

__all__ = ["ORDER", "NROWS", "NST", "X_MAX", "DEDUP", "supported", "kernel_for", "nodes_for", "series",
           "arc_begin", "sample_at", "run_steps", "slack_in_step"]

_NODES, _WEIGHTS, _X_LIMITS = radau.NODES, radau.WEIGHTS, radau.X_LIMITS
_ALPHA, _BETA, _W_END, _FREE = radau.ALPHA, radau.BETA, radau.W_END, radau.FREE_MIN
X_MAX = float(_X_LIMITS[-1])
"""Largest |kappa l| the Taylor steps take (l / H: a 31 km tether at H = 22 km); beyond it the RK8 steps."""
DEDUP = 1e-12
"""rad of Psi: sigma of a step is the sign of cos(theta) this far after its start (to first order)."""
assert ORDER % 2 == 0  # _eval's split of the polynomials into even and odd parts
_RECIP = np.array([0.0] + [1.0 / k for k in range(1, ORDER + 2)])  # 1 / k: no division from order to order

# rows of the work array: the states (the layout of extended_taylor, PH and V zero), then the series
TH, W, PH, V, L = 0, 1, 2, 3, 4
S, C, E, F1, CF, VV, Z, R, K, LK, G, F, RE, M, LC = range(5, 20)
EU = 20  # the NODES_MAX rows exp(u_i X) of the free nodes
NODES_MAX = int(_NODES.shape[1])
NROWS = EU + NODES_MAX

# the carried step (st): start Psi, length, last-of-arc, the arc's end and parameters, sigma, cut, its crossing
XA, HH, LAST, B, LA, LB, AA, KAP, DD, MU, SIG, CUT, NN, CT = range(14)
NST = 14


def supported(qs: np.ndarray, y0: np.ndarray, length_max_m: float) -> bool:
    """True when the run (extended.make_q's rows ``qs``, initial state ``y0``, longest tether ``length_max_m``)
    is the in-plane rigid tether with a density factor, tether drag or tether mass: phi = phi' = 0, no
    out-of-plane wind (q[4]), some q[7] (kappa), q[8] (dt) or q[9] (mu), |kappa| l_max <= X_MAX."""
    return bool(qs.shape[0] > 0 and y0[2] == 0.0 and y0[3] == 0.0 and np.all(qs[:, 4] == 0.0)
                and np.any(qs[:, 7:10] != 0.0) and np.max(np.abs(qs[:, 7])) * length_max_m <= X_MAX)


def kernel_for(qs: np.ndarray, y0: np.ndarray, length_max_m: float) -> ModuleType | None:
    """The adaptive Taylor kernel whose equations cover the run (extended_taylor for the paper's drag, this one
    for the in-plane rigid tether with its own terms), or None: the RK8 steps."""
    if extended_taylor.supported(qs):
        return extended_taylor
    return sys.modules[__name__] if supported(qs, y0, length_max_m) else None


@njit(cache=True)
def nodes_for(x_bound: float) -> int:
    """Free nodes of the F1 rule for |X| <= ``x_bound`` (FREE_MIN .. NODES_MAX; -1 when X is 0: F1 = 1/2
    exactly)."""
    if x_bound == 0.0:
        return -1
    for i in range(_X_LIMITS.shape[0]):
        if x_bound <= _X_LIMITS[i]:
            return i + _FREE
    return NODES_MAX


@njit(cache=True, inline="always")
def _exp_rows(x: np.ndarray, k: int, a: float, nj: int, src: int) -> None:
    """Coefficient k >= 1 of E = exp(a row_src), of the nj free node rows exp(u_i a row_src) and of F1 (their
    rule with the slope a row_src at u = 0; no nodes: F1 = 1/2, coefficient 0)."""
    acc = 0.0
    for j in range(1, k + 1):
        acc += j * x[src, j] * x[E, k - j]
    x[E, k] = a * acc / k
    if nj < 0:
        x[F1, k] = 0.0
        return
    r = nj - _FREE
    f = _BETA[r] * a * x[src, k] + _W_END[r] * x[E, k]
    for i in range(nj):
        acc = 0.0
        for j in range(1, k + 1):
            acc += j * x[src, j] * x[EU + i, k - j]
        x[EU + i, k] = a * _NODES[r, i] * acc / k
        f += _WEIGHTS[r, i] * x[EU + i, k]
    x[F1, k] = f


@njit(cache=True, inline="always")
def _exp_start(x: np.ndarray, x0: float, ke: bool, nj: int) -> None:
    """Coefficient 0 of E (1 without a density gradient), the node rows and F1 at X = x0 (no nodes: 1/2)."""
    x[E, 0] = math.exp(x0) if ke else 1.0
    if nj < 0:
        x[F1, 0] = 0.5
        return
    r = nj - _FREE
    f = _ALPHA[r] + _BETA[r] * x0 + _W_END[r] * x[E, 0]
    for i in range(nj):
        x[EU + i, 0] = math.exp(_NODES[r, i] * x0)
        f += _WEIGHTS[r, i] * x[EU + i, 0]
    x[F1, 0] = f


@njit(cache=True, inline="always")
def _sincos(x: np.ndarray, k: int) -> None:
    """Coefficient k >= 1 of sin and cos of theta."""
    a_s = a_c = 0.0
    for j in range(1, k + 1):
        jth = j * x[TH, j]
        a_s += jth * x[C, k - j]
        a_c += jth * x[S, k - j]
    x[S, k] = a_s / k
    x[C, k] = -a_c / k


@njit(cache=True, inline="always")
def _prod(x: np.ndarray, k: int, a: int, b: int) -> float:
    """Coefficient k of the product of rows a and b."""
    acc = 0.0
    for j in range(k + 1):
        acc += x[a, j] * x[b, k - j]
    return acc


@njit(cache=True)
def _series_fixed(y: np.ndarray, st: np.ndarray, n: int, x: np.ndarray) -> None:
    """The series of (1'') at a constant length (1/l, K and a = kappa l are numbers, g = 0): VV = K A E / l +
    K D sigma CF - 3 sin, CF = cos F1, theta'' = cos VV.  The interior sums (j = 1 .. k-1) of the rows share one
    loop (:func:`_fixed_plain` without a density gradient, :func:`_fixed_e` without tether drag,
    :func:`_fixed_two`, :func:`_fixed_nodes`) from j = k - 1 down: the terms of order k - 1, computed last,
    come last, so the sums of order k run while those are being finished."""
    l0 = y[4]
    kk = 1.0 / (1.0 + st[MU] * l0 / 3.0)
    ar = kk * st[AA] / l0
    dk = kk * st[DD] * st[SIG]
    a = st[KAP] * l0
    nj = int(st[NN])
    lr = x[L]
    for k in range(1, n + 2):
        lr[k] = 0.0
    x[TH, 0], x[W, 0], lr[0] = y[0], y[1], l0
    s0, c0 = math.sin(y[0]), math.cos(y[0])
    x[S, 0], x[C, 0] = s0, c0
    _exp_start(x, a * c0, a != 0.0, nj)
    x[CF, 0] = cf0 = c0 * x[F1, 0]
    x[VV, 0] = v0 = ar * x[E, 0] + dk * cf0 - 3.0 * s0
    x[TH, 1] = y[1]
    x[W, 1] = c0 * v0
    if a == 0.0:
        er = x[E]
        for k in range(1, n + 1):
            er[k] = 0.0
        _fixed_plain(x, n, 0.5 * dk)
    elif nj < 0:
        _fixed_e(x, n, ar, a)
    elif nj == _FREE:
        _fixed_two(x, n, ar, dk, a)
    else:
        _fixed_nodes(x, n, ar, dk, a, nj)


@njit(cache=True, inline="always")
def _fixed_plain(x: np.ndarray, n: int, hd: float) -> None:
    """Coefficients 1 .. n-1 of sin, cos, VV = ar + hd cos - 3 sin (hd = K D sigma / 2) and theta'' = cos VV."""
    th, wr, sr, cr, vr = x[TH], x[W], x[S], x[C], x[VV]
    s0, c0, v0 = sr[0], cr[0], vr[0]
    for k in range(1, n):
        a_s = a_c = a_z = 0.0
        for j in range(k - 1, 0, -1):
            i, jt, cj = k - j, j * th[j], cr[j]
            a_s += jt * cr[i]
            a_c += jt * sr[i]
            a_z += cj * vr[i]
        kt, rk, r1 = k * th[k], _RECIP[k], _RECIP[k + 1]
        sk = sr[k] = (a_s + kt * c0) * rk
        ck = cr[k] = -(a_c + kt * s0) * rk
        vk = vr[k] = hd * ck - 3.0 * sk
        th[k + 1] = wr[k] * r1
        wr[k + 1] = (a_z + ck * v0 + c0 * vk) * r1


@njit(cache=True, inline="always")
def _fixed_e(x: np.ndarray, n: int, ar: float, a: float) -> None:
    """Coefficients 1 .. n-1 with the density factor E = exp(a cos), no tether drag: VV = ar E - 3 sin."""
    th, wr, sr, cr, vr, er = x[TH], x[W], x[S], x[C], x[VV], x[E]
    s0, c0, v0, e0 = sr[0], cr[0], vr[0], er[0]
    for k in range(1, n):
        a_s = a_c = a_z = a_e = 0.0
        for j in range(k - 1, 0, -1):
            i, jt, cj = k - j, j * th[j], cr[j]
            a_s += jt * cr[i]
            a_c += jt * sr[i]
            a_z += cj * vr[i]
            a_e += j * cj * er[i]
        kt, rk, r1 = k * th[k], _RECIP[k], _RECIP[k + 1]
        sk = sr[k] = (a_s + kt * c0) * rk
        ck = cr[k] = -(a_c + kt * s0) * rk
        ek = er[k] = a * (a_e + k * ck * e0) * rk
        vk = vr[k] = ar * ek - 3.0 * sk
        th[k + 1] = wr[k] * r1
        wr[k + 1] = (a_z + ck * v0 + c0 * vk) * r1


@njit(cache=True, inline="always")
def _fixed_two(x: np.ndarray, n: int, ar: float, dk: float, a: float) -> None:
    """Coefficients 1 .. n-1 with E = exp(a cos) and F1(a cos) by the rule of FREE_MIN = 2 free nodes (|X| <=
    0.075: a 1.65 km tether at H = 22 km), every sum in the one loop."""
    th, wr, sr, cr, vr, er, fr, p, q = x[TH], x[W], x[S], x[C], x[VV], x[E], x[F1], x[EU], x[EU + 1]
    s0, c0, v0, e0, f0, p0, q0 = sr[0], cr[0], vr[0], er[0], fr[0], p[0], q[0]
    ab, we, wp, wq = a * _BETA[0], _W_END[0], _WEIGHTS[0, 0], _WEIGHTS[0, 1]
    ap, aq = a * _NODES[0, 0], a * _NODES[0, 1]
    for k in range(1, n):
        a_s = a_c = a_z = a_e = a_f = a_p = a_q = 0.0
        for j in range(k - 1, 0, -1):
            i, jt, cj = k - j, j * th[j], cr[j]
            jc = j * cj
            a_s += jt * cr[i]
            a_c += jt * sr[i]
            a_z += cj * vr[i]
            a_e += jc * er[i]
            a_f += cj * fr[i]
            a_p += jc * p[i]
            a_q += jc * q[i]
        kt, rk, r1 = k * th[k], _RECIP[k], _RECIP[k + 1]
        sk = sr[k] = (a_s + kt * c0) * rk
        ck = cr[k] = -(a_c + kt * s0) * rk
        kc = k * ck
        ek = er[k] = a * (a_e + kc * e0) * rk
        pk = p[k] = ap * (a_p + kc * p0) * rk
        qk = q[k] = aq * (a_q + kc * q0) * rk
        fk = fr[k] = ab * ck + we * ek + wp * pk + wq * qk
        vk = vr[k] = ar * ek - 3.0 * sk + dk * (a_f + ck * f0 + c0 * fk)
        th[k + 1] = wr[k] * r1
        wr[k + 1] = (a_z + ck * v0 + c0 * vk) * r1


@njit(cache=True, inline="always")
def _fixed_nodes(x: np.ndarray, n: int, ar: float, dk: float, a: float, nj: int) -> None:
    """Coefficients 1 .. n-1 with E = exp(a cos) and F1(a cos) by its rule of nj > FREE_MIN free nodes (each
    node's sum in a loop of its own)."""
    th, wr, sr, cr, vr, er, fr = x[TH], x[W], x[S], x[C], x[VV], x[E], x[F1]
    s0, c0, v0, e0, f0 = sr[0], cr[0], vr[0], er[0], fr[0]
    r = nj - _FREE
    for k in range(1, n):
        a_s = a_c = a_z = a_e = a_f = 0.0
        for j in range(k - 1, 0, -1):
            i, jt, cj = k - j, j * th[j], cr[j]
            a_s += jt * cr[i]
            a_c += jt * sr[i]
            a_z += cj * vr[i]
            a_e += j * cj * er[i]
            a_f += cj * fr[i]
        kt, rk, r1 = k * th[k], _RECIP[k], _RECIP[k + 1]
        sk = sr[k] = (a_s + kt * c0) * rk
        ck = cr[k] = -(a_c + kt * s0) * rk
        kc = k * ck
        ek = er[k] = a * (a_e + kc * e0) * rk
        fk = a * _BETA[r] * ck + _W_END[r] * ek
        for m in range(nj):
            ur = x[EU + m]
            am = 0.0
            for j in range(k - 1, 0, -1):
                am += j * cr[j] * ur[k - j]
            uk = ur[k] = a * _NODES[r, m] * (am + kc * ur[0]) * rk
            fk += _WEIGHTS[r, m] * uk
        fr[k] = fk
        vk = vr[k] = ar * ek - 3.0 * sk + dk * (a_f + ck * f0 + c0 * fk)
        th[k + 1] = wr[k] * r1
        wr[k + 1] = (a_z + ck * v0 + c0 * vk) * r1


@njit(cache=True)
def _series_reel(y: np.ndarray, st: np.ndarray, n: int, x: np.ndarray) -> None:
    """The series of (1'') with l' = la + lb l: R = 1/l, K = 1/k_I, LK = l' K, G = g, F = g (1 + theta'),
    LC = l cos(theta) (X / kappa), RE = R E, M = A RE + D sigma CF, then the torque."""
    la, lb, mu, kap = st[LA], st[LB], st[MU], st[KAP]
    aa, ds = st[AA], st[DD] * st[SIG]
    nj = int(st[NN])
    x[TH, 0], x[W, 0], x[L, 0] = y[0], y[1], y[4]
    x[S, 0], x[C, 0] = math.sin(y[0]), math.cos(y[0])
    x[R, 0] = 1.0 / y[4]
    ki0 = 1.0 + mu * y[4] / 3.0
    x[K, 0] = 1.0 / ki0
    x[LC, 0] = y[4] * x[C, 0]  # l cos(theta): X / kappa
    _exp_start(x, kap * x[LC, 0], kap != 0.0, nj)
    for k in range(n):
        if k > 0:
            _sincos(x, k)
            acc_r = acc_k = 0.0
            for j in range(1, k + 1):
                acc_r += x[L, j] * x[R, k - j]
                acc_k += x[L, j] * x[K, k - j]
            x[R, k] = -acc_r / y[4]
            x[K, k] = -(mu / 3.0) * acc_k / ki0
            x[LC, k] = _prod(x, k, L, C)
            if kap != 0.0:
                _exp_rows(x, k, kap, nj, LC)
            else:
                x[E, k] = 0.0
                x[F1, k] = 0.0
        # LK = l' K, l' = la + lb l
        x[LK, k] = lb * _prod(x, k, L, K) + la * x[K, k]
        x[G, k] = la * x[R, k] + (mu / 6.0) * x[LK, k] + (lb if k == 0 else 0.0)
        acc = 0.0
        for j in range(k + 1):
            acc += x[G, j] * (x[W, k - j] + (1.0 if k == j else 0.0))
        x[F, k] = acc
        x[RE, k] = _prod(x, k, R, E)
        x[CF, k] = _prod(x, k, C, F1)
        x[M, k] = aa * x[RE, k] + ds * x[CF, k]
        x[VV, k] = _prod(x, k, K, M) - 3.0 * x[S, k]
        x[Z, k] = _prod(x, k, C, VV)
        k1 = k + 1.0
        x[TH, k + 1] = x[W, k] / k1
        x[W, k + 1] = (x[Z, k] - 2.0 * x[F, k]) / k1
        x[L, k + 1] = ((la + lb * x[L, 0]) if k == 0 else lb * x[L, k]) / k1


@njit(cache=True)
def series(y: np.ndarray, st: np.ndarray, n: int, x: np.ndarray) -> None:
    """Fill x[TH, W, L, 0..n] (rows PH, V stay 0) with the Taylor coefficients of (1'') from the state ``y``
    and the carried step's parameters ``st`` (sigma: st[SIG])."""
    if st[LA] == 0.0 and st[LB] == 0.0:
        _series_fixed(y, st, n, x)
    else:
        _series_reel(y, st, n, x)


@njit(cache=True, inline="always")  # inlined into the sample loops
def _eval(x: np.ndarray, n: int, h: float, st: np.ndarray, out: np.ndarray) -> float:
    """The state at offset ``h`` into ``out`` (phi = phi' = 0) and T / (m omega^2) there (E3 in the plane):
    :func:`rigid_tension.tension` on the rows of theta, theta', sin, cos, l and E (the rows of l at a constant
    length and of E at kappa = 0 hold their constants)."""
    return rigid_tension.tension(x[TH], x[W], x[S], x[C], x[L], x[E], n, h, st[LA], st[LB], st[AA], out)


@njit(cache=True)
def _far_side(st: np.ndarray, y: np.ndarray) -> None:
    """theta of a step that starts at the crossing st[CT] moved (by ulps) to the side theta' takes it to, so the
    step's scan does not find that crossing again; sigma flipped."""
    st[SIG] = -st[SIG]
    if y[1] == 0.0:
        return
    up = y[1] > 0.0
    want = horizontal_index(st[CT] + (1e-9 if up else -1e-9))
    for _ in range(8):
        if horizontal_index(y[0]) == want:
            break
        y[0] = np.nextafter(y[0], math.inf if up else -math.inf)


@njit(cache=True)
def _take(st: np.ndarray, x: np.ndarray, y: np.ndarray, cbuf: np.ndarray, x_psi: np.ndarray, x_val: np.ndarray,
          x_w: np.ndarray, nx: int) -> int:
    """The step from st[XA] at state ``y``: its series into x, its length (cut at the arc end and, with tether
    drag, at its first crossing) into st, its crossings appended to x_* from ``nx``; the new crossing count."""
    n = ORDER
    xa, b = st[XA], st[B]
    if st[CUT] != 0.0:  # the step starts at the crossing that ended the last one: on its far side, the other sign
        _far_side(st, y)
    else:
        st[SIG] = 1.0 if math.cos(y[0]) - DEDUP * math.sin(y[0]) * y[1] >= 0.0 else -1.0
    st[CUT] = 0.0
    series(y, st, n, x)
    h = step_h(x, n)
    last = not xa + h < b - SNAP
    if last:
        h = b - xa
    if not rigid_tension.low(x[W], x[S], x[C], x[L], x[E], n, h, st[LA], st[LB], st[AA]) > 0.0:
        dip = rigid_tension.first_dip(x[TH], x[W], x[S], x[C], x[L], x[E], n, h, st[LA], st[LB], st[AA])
        if dip < h:  # T reaches 0 inside the step (rigid_tension): it ends there, where the run sees the slack
            h, last = dip, False
    th1, _, r = poly_reach(x[TH], n, h)
    if may_cross(y[0], r):
        k = scan_crossings(x[TH], n, h, y[0], th1, cbuf[0], cbuf[1], cbuf[2])
        if st[DD] != 0.0 and k > 0:  # |cos theta|: the step ends at its first crossing
            k = 1
            if cbuf[0, 0] < h:
                h = cbuf[0, 0]
                last = False
                st[CUT], st[CT] = 1.0, cbuf[1, 0]
        nx = record_crossings(cbuf, k, xa, x_psi, x_val, x_w, nx)
    st[HH] = h
    st[LAST] = 1.0 if last else 0.0
    return nx


@njit(cache=True)
def arc_begin(st: np.ndarray, x: np.ndarray, y: np.ndarray, cbuf: np.ndarray, xa: float, b: float, q: np.ndarray,
              x_psi: np.ndarray, x_val: np.ndarray, x_w: np.ndarray, nx: int) -> int:
    """Begin the arc from ``xa`` to ``b`` with the parameter row ``q`` (extended.make_q's layout) at state
    ``y``: the F1 rule for the arc's longest tether, its first step (:func:`_take`); the new crossing
    count."""
    st[XA], st[B], st[LA], st[LB] = xa, b, q[0], q[1]
    st[AA] = q[2] * abs(q[3]) * q[3]
    st[KAP], st[DD], st[MU] = q[7], q[8] * abs(q[3]) * q[3], q[9]
    span = b - xa
    l_end = y[4] + q[0] * span if q[1] == 0.0 else y[4] * math.exp(q[1] * span)
    st[NN] = nodes_for(abs(q[7]) * max(y[4], l_end) * (1.0 + 1e-9)) if q[8] != 0.0 else -1
    st[CUT] = 0.0
    return _take(st, x, y, cbuf, x_psi, x_val, x_w, nx)


sample_at = extended_taylor.kernel_sample_at(globals())
"""extended_taylor.sample_at's contract (the state at a sample; T / (m omega^2) there, crossing count, taut) for
(1''): the one loop with this module's steps
(:func:`~tether_sim.core.integrators.extended_taylor.kernel_sample_at`)."""

run_steps = extended_taylor.kernel_run_steps(globals())
"""extended_taylor.run_steps's contract (arguments, samples, returns) for (1''): the one loop with this module's
steps (:func:`~tether_sim.core.integrators.extended_taylor.kernel_run_steps`)."""

slack_in_step = extended_taylor.kernel_slack_in_step(globals())
"""extended_taylor.slack_in_step's contract (the first zero of T in one schedule step by fresh Taylor steps) for
(1''): the one loop with this module's steps
(:func:`~tether_sim.core.integrators.extended_taylor.kernel_slack_in_step`)."""
