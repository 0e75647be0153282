"""Compiled integrator of the extended model: in-plane and out-of-plane libration with a variable tether length.

Model (dumbbell, main body much heavier than the subsatellite, circular orbit,
independent variable Psi = omega t, ``' = d/dPsi``).  The subsatellite sits at

    r = l (-cos(phi) cos(theta), -cos(phi) sin(theta), sin(phi))

in the rotating orbital frame of the main body (x radial outward, y along the
orbital velocity, z along the orbit normal): theta is the in-plane angle from
the local vertical, positive when the subsatellite trails (the paper's sign),
phi the out-of-plane angle.  With the linearised (Hill) gravity of that
frame the Lagrangian per unit mass and omega^2 is

    L = 1/2 l'^2 + 1/2 l^2 (phi'^2 + cos^2 phi theta'^2) + l^2 cos^2 phi theta'
        + 3/2 l^2 cos^2 phi cos^2 theta - 1/2 l^2 sin^2 phi

and Lagrange's equations give (Misra & Modi's form with the paper's sign of theta)::

    (E1) theta'' = -2 (l'/l - tan(phi) phi') (1 + theta') - 3 sin(theta) cos(theta) + Q_theta / (l^2 cos^2 phi)
    (E2) phi''   = -2 (l'/l) phi' - [(1 + theta')^2 + 3 cos^2 theta] sin(phi) cos(phi) + Q_phi / l^2
    (E3) T / (m omega^2) = l [phi'^2 + cos^2 phi (1 + theta')^2 + 3 cos^2 phi cos^2 theta - 1] - l'' + Q_l

where the drag acceleration a (per unit mass, over omega^2, in m) gives the
generalised forces Q_theta = a . dr/dtheta, Q_phi = a . dr/dphi,
Q_l = a . r/l.  The drag is a = -d0 |w| w with d0 = rho C_D A R^2 / (2 m)
and w the wind relative to the atmosphere in units of R omega: the paper's
w = (0, 1, 0) (a = -d0 along y, so Q_theta / l^2 = C cos(theta) with
C = d0 / l, the paper's Eq. 2); with a co-rotating atmosphere
w = (0, 1 - (omega_E/omega) cos i, (omega_E/omega) sin i cos u) on an orbit
of inclination i at argument of latitude u.  At phi = 0 and l' = 0, (E1) is
the paper's Eq. (1), theta'' = cos(theta) (C - 3 sin(theta)).

A real tether (:mod:`tether_sim.core.tether`, derivation there): with
kI = 1 + mu l / 3 (mu = lambda / m, the tether's inertia and gravity-gradient
torque) the factor 2 l'/l of (E1)-(E2) becomes I'/I = (2 l'/l)(1 + mu l/2)/kI
and the generalised forces are divided by kI; drag at the subsatellite's
altitude multiplies a by exp(kappa l cos(phi) cos(theta)) (kappa = 1/H); the
tether's drag adds Q_t = -dt |w_n| (w . dr_hat) l^2 F1(kappa l cos(phi) cos(theta))
with dt = rho C_Dt d R^2 / (2 m) and w_n the wind normal to the tether.  With
mu = kappa = dt = 0 the code takes the paper's arithmetic unchanged.

The length obeys l' = la + lb l over a step (la, lb fixed per step: a
constant reel rate, an exponential law, or a commanded rate held over the
step), so l'' = lb l'.

Integration: the 12-stage, 8th-order Dormand-Prince method (DOP853's
tableau) as a fixed-step method on the library's schedule (steps no longer
than ``step_deg``, ending at every switch), each step cut into substeps so
that |theta'| h and |phi'| h stay below MAX_PHASE_STEP rad (fast rotation).
Events (horizontal crossings theta = pi/2 + k pi and a slack tether T <= 0)
are detected on a quintic Hermite interpolant of the substep (EVENT_SAMPLES
points) and located by the Illinois method on the integrator itself (a fresh
RK8 step from the substep start to the trial point), so they carry the
integrator's accuracy.  A dip of T below 0 and back between two samples is
found from the samples' shape: a sample that is a local minimum of T and low
against the samples' second difference (DIP_TRIGGER) starts Brent's
minimisation of T between its neighbours on the integrator's trials, and a
trial with T <= 0 brackets the zero (taut runs never pass there).  A slack
tether ends the run at the located event: the dumbbell model (a rigid
tether) does not hold past it.  A substep that starts with T <= 0 (a state
or reel rate given from outside) is the slack event at its start, so a
tension that crosses zero is never integrated on.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tether_sim.core.integrators import brent
from tether_sim.core.integrators.dop853_tableau import A12, C12, B
from tether_sim.core.integrators.hermite import hermite5 as _hermite5
from tether_sim.core.integrators.taylor import horizontal_index
from tether_sim.core.integrators.taylor_tension import TENSION_TOL
from tether_sim.core.physics import HALF_PI
from tether_sim.core.tether import moment

_moment = njit(cache=True)(moment)

NSTATE = 5  # theta, theta', phi, phi', l
NQ = 10  # per-step parameters, see _q_doc
MAX_PHASE_STEP = 0.1  # rad of theta or phi per substep: RK8 truncation ~ (2 x 0.1)^9 / 9! ~ 1e-12 at worst
# Substeps one step may take: 20000 x 0.1 rad is ~300 turns of the tether in one step, far above any rate the
# schema admits at the start (1 rad/s, 30 deg steps: ~6000); reached only by a rotor spun up by retrieval.
MAX_SUBSTEPS = 20000
SPIN_UP_MESSAGE = ("the tether spins faster than 300 turns per step (a retrieval spun it up): shorten the "
                   "retrieval (length_min_m, length_rate_m_s) or the run (orbits)")
EVENT_SAMPLES = 8
DIP_TRIGGER = 1.0
"""A sample of T that is a local minimum of a substep's samples and at most DIP_TRIGGER times their second
difference there starts the search for a dip between its neighbours (:func:`_dip`): a dip to 0 leaves the
nearest sample at about an eighth of it."""
KIND_CROSSING = 0
KIND_SLACK = 1

_A = np.ascontiguousarray(A12)
_B = np.ascontiguousarray(B)
_C = np.ascontiguousarray(C12)

_q_doc = """q[0] la (m/rad), q[1] lb (1/rad): l' = la + lb l;  q[2] d0 = rho C_D A R^2/(2 m) (m);
q[3] wy, q[4] wz amplitude (wind in units of R omega; wz = q[4] cos(Psi + q[5]));  q[5] u - Psi (rad);
q[6] Psi at the start of the step (rad);  q[7] kappa = 1/H (1/m; 0: every density at the main body);
q[8] dt = rho C_Dt d R^2/(2 m) (tether drag, 1);  q[9] mu = lambda / m (1/m)."""


def make_q(la: float, lb: float, d0: float, wy: float = 1.0, wz_amp: float = 0.0, u_offset: float = 0.0,
           psi_a: float = 0.0, kappa: float = 0.0, dt: float = 0.0, mu: float = 0.0) -> np.ndarray:
    """The per-step parameter vector of :func:`rhs` (see the module docstring)."""
    return np.array([la, lb, d0, wy, wz_amp, u_offset, psi_a, kappa, dt, mu], dtype=np.float64)


@njit(cache=True)
def _wind(x: float, q: np.ndarray) -> tuple[float, float]:
    """(w_y, w_z): the wind relative to the atmosphere (units of R omega) at offset x from the step start."""
    return q[3], q[4] * math.cos(q[6] + x + q[5]) if q[4] != 0.0 else 0.0


@njit(cache=True)
def _drag(x: float, q: np.ndarray, drop: float) -> tuple[float, float]:
    """(a_y, a_z): drag acceleration / omega^2 (m) at offset x, ``drop`` m below the main body."""
    wy, wz = _wind(x, q)
    wn = math.sqrt(wy * wy + wz * wz)
    d0 = q[2] * math.exp(q[7] * drop) if q[7] != 0.0 else q[2]
    return -d0 * wn * wy, -d0 * wn * wz


@njit(cache=True)
def _terms(x: float, y: np.ndarray, q: np.ndarray) -> tuple[float, float, float, float, float, float, float, float]:
    """What (E1)-(E3) share at offset ``x``: l', the drag (ay, az), sin/cos of theta and phi, 1 + theta'."""
    ldot = q[0] + q[1] * y[4]
    s, c, sp, cp = math.sin(y[0]), math.cos(y[0]), math.sin(y[2]), math.cos(y[2])
    ay, az = _drag(x, q, y[4] * cp * c)
    return ldot, ay, az, s, c, sp, cp, 1.0 + y[1]


@njit(cache=True)
def rhs(x: float, y: np.ndarray, q: np.ndarray, out: np.ndarray) -> None:
    """Equations (E1), (E2) and l' = la + lb l, at offset ``x`` (rad) from the step start."""
    w, v, ln = y[1], y[3], y[4]
    ldot, ay, az, s, c, sp, cp, one = _terms(x, y, q)
    out[0] = w
    out[2] = v
    out[4] = ldot
    if q[8] == 0.0 and q[9] == 0.0:
        out[1] = -2.0 * (ldot / ln - sp / cp * v) * one - 3.0 * s * c - ay * c / (ln * cp)
        out[3] = -2.0 * (ldot / ln) * v - (one * one + 3.0 * c * c) * sp * cp + (ay * sp * s + az * cp) / ln
        return
    mul = q[9] * ln
    ki = 1.0 + mul / 3.0
    g = ldot / ln * (1.0 + 0.5 * mul) / ki  # (I'/I) / 2
    qt = 0.0  # tether drag: Q_theta / (m l^2 cos^2 phi) and Q_phi / (m l^2), over the factor -dt |w_n| F1
    qp = 0.0
    if q[8] != 0.0:
        wy, wz = _wind(x, q)
        wr = -cp * s * wy + sp * wz  # w . r_hat
        wn = math.sqrt(max(wy * wy + wz * wz - wr * wr, 0.0))
        f = -q[8] * wn * _moment(1, q[7] * ln * cp * c)
        qt = f * (-wy * c) / cp
        qp = f * (sp * s * wy + cp * wz)
    out[1] = -2.0 * (g - sp / cp * v) * one - 3.0 * s * c + (-ay * c / (ln * cp) + qt) / ki
    out[3] = -2.0 * g * v - (one * one + 3.0 * c * c) * sp * cp + ((ay * sp * s + az * cp) / ln + qp) / ki


@njit(cache=True)
def tension_scaled(x: float, y: np.ndarray, q: np.ndarray) -> float:
    """T / (m omega^2), m: Eq. (E3) (multiply by m omega^2 for newtons)."""
    v, ln = y[3], y[4]
    ldot, ay, az, s, c, sp, cp, one = _terms(x, y, q)
    return (ln * (v * v + cp * cp * one * one + 3.0 * cp * cp * c * c - 1.0) - q[1] * ldot
            - ay * cp * s + az * sp)


@njit(cache=True)
def rk8(x0: float, y: np.ndarray, h: float, q: np.ndarray, k: np.ndarray, tmp: np.ndarray,
        out: np.ndarray) -> None:
    """One DOP853 (8th order) step of length ``h`` from ``(x0, y)``; result in ``out``."""
    for i in range(12):
        for m in range(NSTATE):
            acc = y[m]
            for j in range(i):
                acc += h * _A[i, j] * k[j, m]
            tmp[m] = acc
        rhs(x0 + _C[i] * h, tmp, q, k[i])
    for m in range(NSTATE):
        acc = 0.0
        for i in range(12):
            acc += _B[i] * k[i, m]
        out[m] = y[m] + h * acc


@njit(cache=True)
def _event_g(kind: int, target: float, x0: float, y: np.ndarray, q: np.ndarray) -> float:
    if kind == KIND_CROSSING:
        return y[0] - target
    return tension_scaled(x0, y, q)


@njit(cache=True)
def _locate(kind: int, target: float, xs: float, ys: np.ndarray, lo: float, hi: float, glo: float, ghi: float,
            q: np.ndarray, k: np.ndarray, tmp: np.ndarray, yt: np.ndarray) -> float:
    """Root of the event function on [lo, hi] (offsets from xs), each trial a fresh RK8 step from (xs, ys)."""
    side = 0
    x = lo
    for _ in range(80):
        x = (lo * ghi - hi * glo) / (ghi - glo) if ghi != glo else 0.5 * (lo + hi)
        if not lo < x < hi:
            x = 0.5 * (lo + hi)
        rk8(xs, ys, x, q, k, tmp, yt)
        gx = _event_g(kind, target, xs + x, yt, q)
        if gx == 0.0 or hi - lo < 1e-15 * (1.0 + abs(hi)):
            break
        if (gx > 0.0) == (glo > 0.0):
            lo, glo = x, gx
            if side == -1:
                ghi *= 0.5
            side = -1
        else:
            hi, ghi = x, gx
            if side == 1:
                glo *= 0.5
            side = 1
        if abs(gx) < 1e-15:
            break
    return x


@njit(cache=True, inline="always")  # inlined into substep: no call in the hot loop
def _record(ex_x: np.ndarray, ex_kind: np.ndarray, ex_val: np.ndarray, ex_w: np.ndarray, n_ex: int, x: float,
            kind: int, val: float, w: float) -> int:
    """Store one event at index ``n_ex`` when there is room; the new event count."""
    if n_ex < ex_x.shape[0]:
        ex_x[n_ex] = x
        ex_kind[n_ex] = kind
        ex_val[n_ex] = val
        ex_w[n_ex] = w
        n_ex += 1
    return n_ex


@njit(cache=True)
def _dip(xs: float, y: np.ndarray, q: np.ndarray, k: np.ndarray, tmp: np.ndarray, yt: np.ndarray, t_start: float,
         a: float, b: float, curv: float) -> tuple[float, float]:
    """(lo, hi) offsets with T(lo) > 0 >= T(hi) at the first trial of Brent's minimisation of T on [a, b] that
    reaches T <= 0 (each trial a fresh RK8 step from (xs, y)), or (-1, -1): the minimum stays above 0 down to
    a bracket where a hidden dip is shallower than TENSION_TOL l (``curv``, the samples' estimate of |T''|:
    curv w^2 / 8 below it at width w), the resolution of the Taylor steps' scan (taylor_tension.first_dip)."""
    if a > 0.0:
        rk8(xs, y, a, q, k, tmp, yt)
        if not tension_scaled(xs + a, yt, q) > 0.0:  # slack where the interpolant was not: the zero is before a
            return 0.0, a
    bs = np.empty(brent.NBRENT)
    u = brent.begin(bs, a, b, 0.25 * math.sqrt(8.0 * TENSION_TOL * abs(y[4]) / max(curv, 1e-300)) + 1e-15)
    lo = a
    for i in range(200):
        if math.isnan(u):  # the minimum is located: taut
            break
        rk8(xs, y, u, q, k, tmp, yt)
        fu = tension_scaled(xs + u, yt, q)
        if not fu > 0.0:  # the nearest trial on its left (T > 0 at every trial so far)
            for z in (bs[brent.X], bs[brent.W], bs[brent.V]):
                if i > 0 and lo < z < u:
                    lo = z
            return lo, u
        if i == 0:
            brent.first(bs, fu)
        else:
            brent.update(bs, u, fu)
        u = brent.propose(bs)
    return -1.0, -1.0


@njit(cache=True, inline="always")  # inlined into substep: no call in the hot loop
def _slack_bracket(xs: float, y: np.ndarray, y1: np.ndarray, h: float, q: np.ndarray, f0: np.ndarray,
                   f1: np.ndarray, k: np.ndarray, tmp: np.ndarray, yt: np.ndarray, t_start: float
                   ) -> tuple[float, float]:
    """(lo, hi) offsets where T/(m omega^2) first falls to 0: a sign change of T on the Hermite interpolant, or
    a dip between two samples (:func:`_dip` between the neighbours of a sample that is a local minimum at most
    DIP_TRIGGER times the samples' second difference there); (-1, -1) when the substep stays taut."""
    g2 = g1 = t_start  # T at the samples i - 2 and i - 1
    for i in range(1, EVENT_SAMPLES + 1):
        t = h * i / EVENT_SAMPLES
        if i == EVENT_SAMPLES:
            for m in range(NSTATE):
                yt[m] = y1[m]
        else:
            th, dth = _hermite5(t, h, y[0], y[1], f0[1], y1[0], y1[1], f1[1])
            ph, dph = _hermite5(t, h, y[2], y[3], f0[3], y1[2], y1[3], f1[3])
            ll, _ = _hermite5(t, h, y[4], f0[4], q[1] * f0[4], y1[4], f1[4], q[1] * f1[4])
            yt[0], yt[1], yt[2], yt[3], yt[4] = th, dth, ph, dph, ll
        g = tension_scaled(xs + t, yt, q)
        if g <= 0.0 < g1:
            return h * (i - 1) / EVENT_SAMPLES, t
        if i >= 2:
            d2 = g2 - 2.0 * g1 + g
            a = -1.0
            if i == 2 and t_start <= g1 and t_start <= DIP_TRIGGER * abs(d2):  # lowest at the start
                a, b = 0.0, h / EVENT_SAMPLES
            elif g1 <= g2 and g1 <= g and g1 <= DIP_TRIGGER * d2:  # a local minimum at sample i - 1
                a, b = h * (i - 2) / EVENT_SAMPLES, t
            elif i == EVENT_SAMPLES and g <= g1 and g <= DIP_TRIGGER * abs(d2):  # lowest at the end
                a, b = h * (i - 1) / EVENT_SAMPLES, t
            if a >= 0.0:
                lo, hi = _dip(xs, y, q, k, tmp, yt, t_start, a, b, abs(d2) * (EVENT_SAMPLES / h) ** 2)
                if hi >= 0.0:
                    return lo, hi
        g2, g1 = g1, g
    return -1.0, -1.0


@njit(cache=True, inline="always")  # inlined into substep: no call in the hot loop
def _slack_stop(xs: float, y: np.ndarray, h: float, q: np.ndarray, k: np.ndarray, tmp: np.ndarray,
                yt: np.ndarray, t_start: float, slack_lo: float, slack_hi: float) -> tuple[float, float]:
    """(offset where the substep stops, slack_hi): the slack point in the bracket by RK8 trials, or (h, -1)
    when the integrator stays taut where the interpolant dipped."""
    glo = t_start if slack_lo == 0.0 else 1.0
    if slack_lo > 0.0:
        rk8(xs, y, slack_lo, q, k, tmp, yt)
        glo = tension_scaled(xs + slack_lo, yt, q)
    rk8(xs, y, slack_hi, q, k, tmp, yt)
    ghi = tension_scaled(xs + slack_hi, yt, q)
    if glo > 0.0 >= ghi:
        return _locate(KIND_SLACK, 0.0, xs, y, slack_lo, slack_hi, glo, ghi, q, k, tmp, yt), slack_hi
    if ghi <= 0.0:
        return (slack_lo if slack_lo > 0.0 else 0.0), slack_hi
    return h, -1.0  # the interpolant dipped, the integrator does not: no event


@njit(cache=True, inline="always")  # inlined into substep: no call in the hot loop
def _crossings(xs: float, y: np.ndarray, y1: np.ndarray, h: float, x_stop: float, q: np.ndarray, f0: np.ndarray,
               f1: np.ndarray, ex_x: np.ndarray, ex_kind: np.ndarray, ex_val: np.ndarray, ex_w: np.ndarray,
               n_ex: int, k: np.ndarray, tmp: np.ndarray, yt: np.ndarray) -> int:
    """Record the horizontal crossings on [0, ``x_stop``] of the substep; the new event count."""
    prev_k = horizontal_index(y[0])
    prev_t = 0.0
    for i in range(1, EVENT_SAMPLES + 1):
        t = x_stop * i / EVENT_SAMPLES
        th, _ = _hermite5(t, h, y[0], y[1], f0[1], y1[0], y1[1], f1[1])
        if i == EVENT_SAMPLES and x_stop == h:
            th = y1[0]
        kk = horizontal_index(th)
        if kk != prev_k:
            target = HALF_PI + math.pi * max(kk, prev_k)
            if prev_t == 0.0:
                glo = y[0] - target
            else:
                rk8(xs, y, prev_t, q, k, tmp, yt)
                glo = yt[0] - target
            rk8(xs, y, t, q, k, tmp, yt)
            ghi = yt[0] - target
            if (glo > 0.0) != (ghi > 0.0) and n_ex < ex_x.shape[0]:
                xr = _locate(KIND_CROSSING, target, xs, y, prev_t, t, glo, ghi, q, k, tmp, yt)
                rk8(xs, y, xr, q, k, tmp, yt)
                n_ex = _record(ex_x, ex_kind, ex_val, ex_w, n_ex, xs + xr, KIND_CROSSING, target, yt[1])
        prev_k = kk
        prev_t = t
    return n_ex


@njit(cache=True)
def substep(xs: float, y: np.ndarray, h: float, q: np.ndarray, ex_x: np.ndarray, ex_kind: np.ndarray,
            ex_val: np.ndarray, ex_w: np.ndarray, n_ex: int, k: np.ndarray, tmp: np.ndarray, y1: np.ndarray,
            yt: np.ndarray, f0: np.ndarray, f1: np.ndarray) -> tuple[int, float]:
    """One RK8 substep from offset ``xs`` with event detection; ``y`` is updated in place.

    Events go to ``ex_*`` from index ``n_ex`` (offset x, kind, theta or T/(m omega^2), theta').
    Returns (new event count, -1.0) or, when the tether goes slack, (count, offset of the slack point),
    with ``y`` at that point.
    """
    rk8(xs, y, h, q, k, tmp, y1)
    rhs(xs, y, q, f0)
    rhs(xs + h, y1, q, f1)
    # slack: T at the end and on the Hermite interpolant (state derivatives from the equations)
    t_start = tension_scaled(xs, y, q)
    if not t_start > 0.0:  # slack where the substep starts (a run's start, a commanded reel rate): the event here
        return _record(ex_x, ex_kind, ex_val, ex_w, n_ex, xs, KIND_SLACK, t_start, y[1]), xs
    slack_lo, slack_hi = _slack_bracket(xs, y, y1, h, q, f0, f1, k, tmp, yt, t_start)
    x_stop = h
    if slack_hi > 0.0:
        x_stop, slack_hi = _slack_stop(xs, y, h, q, k, tmp, yt, t_start, slack_lo, slack_hi)
    n_ex = _crossings(xs, y, y1, h, x_stop, q, f0, f1, ex_x, ex_kind, ex_val, ex_w, n_ex, k, tmp, yt)
    if slack_hi > 0.0:
        if x_stop > 0.0:
            rk8(xs, y, x_stop, q, k, tmp, yt)
            for m in range(NSTATE):
                y[m] = yt[m]
        n_ex = _record(ex_x, ex_kind, ex_val, ex_w, n_ex, xs + x_stop, KIND_SLACK, tension_scaled(xs + x_stop, y, q),
                       y[1])
        return n_ex, xs + x_stop
    for m in range(NSTATE):
        y[m] = y1[m]
    return n_ex, -1.0


@njit(cache=True)
def substeps_for(y: np.ndarray, h: float) -> int:
    """Substeps of a step of length ``h`` so that theta and phi turn by at most MAX_PHASE_STEP each.

    The rate bound adds 2 (the out-of-plane frequency, the fastest small libration) so a state at rest
    that speeds up inside the step is covered; the default 2 deg step is then one substep while librating.
    """
    rate = max(abs(y[1]), abs(y[3])) + 2.0
    n_real = abs(h) * rate / MAX_PHASE_STEP
    if not n_real <= MAX_SUBSTEPS:  # also NaN: bounded work for any state
        raise ValueError(SPIN_UP_MESSAGE)
    return max(int(math.ceil(n_real)), 1)


@njit(cache=True)
def advance(y: np.ndarray, psi_a: float, h: float, q: np.ndarray, ex_x: np.ndarray, ex_kind: np.ndarray,
            ex_val: np.ndarray, ex_w: np.ndarray, work: np.ndarray, ws: np.ndarray) -> tuple[int, float]:
    """Integrate one library step of length ``h`` from ``psi_a`` (``q[6]`` must equal ``psi_a``).

    ``y`` is updated in place; events are written to ``ex_*`` (offsets from ``psi_a``).  Returns (events,
    -1.0) or (events, offset of the slack point) when the tether went slack (``y`` at that point).
    ``work``: (12, NSTATE) stage array; ``ws``: (5, NSTATE) scratch.
    """
    ns = substeps_for(y, h)
    hs = h / ns
    n_ex = 0
    for j in range(ns):
        xs = j * hs
        hj = h - xs if j + 1 == ns else hs
        n_ex, stop = substep(xs, y, hj, q, ex_x, ex_kind, ex_val, ex_w, n_ex, work, ws[0], ws[1], ws[2],
                             ws[3], ws[4])
        if stop >= 0.0:
            return n_ex, stop
    return n_ex, -1.0


@njit(cache=True)
def run(y0: np.ndarray, psi_a: np.ndarray, psi_b: np.ndarray, qs: np.ndarray, record: bool,
        out_y: np.ndarray, out_t: np.ndarray, x_psi: np.ndarray, x_kind: np.ndarray, x_val: np.ndarray,
        x_w: np.ndarray, stop_on_crossing: bool = False) -> tuple[int, int, bool, float]:
    """Integrate a whole schedule: step i from psi_a[i] to psi_b[i] with parameters qs[i].

    ``stop_on_crossing``: end after the step holding the first crossing of the horizontal (maps and scans).

    Records the state (out_y, shape (steps + 1, NSTATE)) and T/(m omega^2) (out_t) at every step end when
    ``record``; events go to x_* (absolute Psi).  Stops at a slack tether.
    Returns (samples written, events found, slack, max |theta| over the samples).
    """
    y = y0.copy()
    work = np.empty((12, NSTATE))
    ws = np.empty((5, NSTATE))
    ex_x = np.empty(64)
    ex_kind = np.empty(64, dtype=np.int64)
    ex_val = np.empty(64)
    ex_w = np.empty(64)
    if record:
        for m in range(NSTATE):
            out_y[0, m] = y[m]
        out_t[0] = tension_scaled(0.0, y, qs[0])
    n = 1
    nx = 0
    max_abs = abs(y[0])
    for i in range(psi_a.shape[0]):
        h = psi_b[i] - psi_a[i]
        q = qs[i]
        m_ex, stop = advance(y, psi_a[i], h, q, ex_x, ex_kind, ex_val, ex_w, work, ws)
        for e in range(m_ex):
            if nx < x_psi.shape[0]:
                x_psi[nx] = psi_a[i] + ex_x[e]
                x_kind[nx] = ex_kind[e]
                x_val[nx] = ex_val[e]
                x_w[nx] = ex_w[e]
            nx += 1
        if abs(y[0]) > max_abs:
            max_abs = abs(y[0])
        if record:
            for m in range(NSTATE):
                out_y[n, m] = y[m]
            out_t[n] = tension_scaled(h if stop < 0.0 else stop, y, q)
        n += 1
        if stop >= 0.0:
            return n, nx, True, max_abs
        if stop_on_crossing and nx > 0:
            return n, nx, False, max_abs
        if not (math.isfinite(y[0]) and math.isfinite(y[1]) and math.isfinite(y[2]) and math.isfinite(y[3])):
            return n, nx, False, math.nan
    return n, nx, False, max_abs
