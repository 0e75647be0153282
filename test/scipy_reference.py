"""Independent scipy reference for Eq. (1), used by the tests and by benchmarks/bench_core.py.

Nothing here uses the tether_sim kernels: the switch angles are recomputed
from the paper's geometry (beta = asin(R_E/R), Psi1 = pi - beta,
Psi2 = 2 beta) and every day or night arc is integrated on its own by
``solve_ivp(DOP853)`` with the arc's constant C, so no step of the reference
straddles a density jump.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

TWO_PI = 2.0 * math.pi


def rhs(_psi: float, y: np.ndarray, c: float) -> list[float]:
    """Eq. (1) in Psi: theta'' = C cos(theta) - 3 sin(theta) cos(theta)."""
    th, w = y
    ct = math.cos(th)
    return [w, ct * (c - 3.0 * math.sin(th))]


def arc_bounds(psi0: float, psi_end: float, psi1: float) -> list[tuple[float, float, bool]]:
    """Every day/night arc between ``psi0`` and ``psi_end``.

    Day is ``[-psi1 + 2 pi k, psi1 + 2 pi k)``, night ``[psi1 + 2 pi k, 2 pi - psi1 + 2 pi k)``.

    Returns
    -------
    list of (float, float, bool)
        ``(start, end, is_day)`` per arc, in order; the first starts at ``psi0``, the last ends at ``psi_end``.
    """
    switches = []
    k0 = math.floor((psi0 + psi1) / TWO_PI) - 1
    k = k0
    while True:
        dawn = -psi1 + TWO_PI * k
        dusk = psi1 + TWO_PI * k
        for s in (dawn, dusk):
            if psi0 + 1e-12 < s < psi_end - 1e-12:
                switches.append(s)
        if dawn > psi_end:
            break
        k += 1
    edges = [psi0] + sorted(switches) + [psi_end]
    out = []
    for a, b in zip(edges[:-1], edges[1:]):
        mid = 0.5 * (a + b)
        x = (mid + psi1) % TWO_PI
        out.append((a, b, x < 2.0 * psi1))
    return out


@dataclass
class RefResult:
    """Reference solution: dense evaluators per arc and the located crossings."""

    arcs: list[tuple[float, float, object]]
    crossings: list[float]
    nfev: int

    def __call__(self, psi: np.ndarray) -> np.ndarray:
        """theta at ``psi`` (array), from the dense output of the arc that contains each value."""
        psi = np.asarray(psi, dtype=float)
        out = np.full(psi.shape, np.nan)
        for i, (a, b, sol) in enumerate(self.arcs):
            last = i == len(self.arcs) - 1
            sel = (psi >= a) & ((psi < b) | (last & (psi <= b)))
            if np.any(sel):
                out[sel] = sol(psi[sel])[0]
        return out


def reference(psi0: float, psi_end: float, psi1: float, c_day: float, c_night: float, theta0: float,
              w0: float = 0.0, rtol: float = 1e-12, atol: float = 1e-14, events: bool = False,
              dense: bool = True) -> RefResult:
    """Integrate Eq. (1) arc by arc with DOP853.

    Parameters
    ----------
    psi0, psi_end : float
        Start and end true anomaly, rad.
    psi1 : float
        Switch angle Psi1, rad (day is ``[-psi1, psi1)`` modulo 2 pi).
    c_day, c_night : float
        C_1 and C_2 of Eq. (2).
    theta0, w0 : float
        Initial theta (rad) and theta' = dtheta/dPsi.
    rtol, atol : float
        DOP853 tolerances.
    events : bool
        Locate the crossings of the local horizontal (events on cos(theta)).
    dense : bool
        Keep the dense output (needed to evaluate the result at given Psi).

    Returns
    -------
    RefResult
        Callable on an array of Psi (when ``dense``), with ``crossings`` (Psi, rad) and ``nfev``.
    """
    y = np.array([theta0, w0])
    arcs = []
    cross: list[float] = []
    nfev = 0

    def horizon(_psi: float, yy: np.ndarray, _c: float) -> float:
        return math.cos(yy[0])

    for a, b, day in arc_bounds(psi0, psi_end, psi1):
        c = c_day if day else c_night
        sol = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=rtol, atol=atol, args=(c,),
                        dense_output=dense, events=horizon if events else None)
        nfev += sol.nfev
        if events:
            cross.extend(float(t) for t in sol.t_events[0])
        arcs.append((a, b, sol.sol))
        y = sol.y[:, -1]
    return RefResult(arcs, cross, nfev)


# --- extended model: an independent Cartesian reference ------------------------------------------------------
def cartesian_reference(psi_edges: list[float], y0: tuple[float, float, float, float, float],
                        length_rate: list[tuple[float, float]], drag: list[tuple[float, float, float]],
                        sample_psi: np.ndarray, rtol: float = 1e-12, atol: float = 1e-13,
                        wind_u_offset: float = 0.0) -> dict[str, np.ndarray]:
    """The subsatellite in Cartesian coordinates of the rotating orbital frame, tether as a rigid constraint.

    Clohessy-Wiltshire (Hill) equations in Psi = omega t (x radial, y along-track, z normal), lengths in m::

        x'' =  2 y' + 3 x + a_x - lam x,   y'' = -2 x' + a_y - lam y,   z'' = -z + a_z - lam z

    with the tether force -lam r of a massless rigid tether of prescribed length l(Psi): lam follows from
    d^2/dPsi^2 (|r|^2 - l^2) = 0 (plus Baumgarte terms against drift), and T / (m omega^2) = lam l.
    Nothing here shares code with tether_sim: angles are read back as theta = atan2(-y, -x),
    phi = asin(z / |r|).

    ``psi_edges``: arc boundaries; on arc k the length obeys l' = la + lb l with
    ``length_rate[k] = (la, lb)`` and the drag is ``drag[k] = (d0, wy, wz_amp)``: a = -d0 |w| w with
    w = (0, wy, wz_amp cos(Psi + wind_u_offset)).  ``y0`` = (theta, theta', phi, phi', l) at psi_edges[0].
    """
    th, w, ph, v, ln = y0
    e = np.array([-math.cos(ph) * math.cos(th), -math.cos(ph) * math.sin(th), math.sin(ph)])
    e_th = np.array([math.cos(ph) * math.sin(th), -math.cos(ph) * math.cos(th), 0.0])
    e_ph = np.array([math.sin(ph) * math.cos(th), math.sin(ph) * math.sin(th), math.cos(ph)])
    la0, lb0 = length_rate[0]
    r0 = ln * e
    v0 = (la0 + lb0 * ln) * e + ln * (w * e_th + v * e_ph)
    state = np.concatenate([r0, v0, [ln]])
    alpha = 2.0

    def f(psi: float, s: np.ndarray, la: float, lb: float, d0: float, wy: float, wz_amp: float) -> np.ndarray:
        r, rv, l = s[:3], s[3:6], s[6]
        ldot = la + lb * l
        lddot = lb * ldot
        wz = wz_amp * math.cos(psi + wind_u_offset)
        wn = math.hypot(wy, wz)
        a = np.array([0.0, -d0 * wn * wy, -d0 * wn * wz])
        g = np.array([2.0 * rv[1] + 3.0 * r[0], -2.0 * rv[0], -r[2]]) + a
        c = 0.5 * (r @ r - l * l)
        cdot = r @ rv - l * ldot
        lam = (r @ g + rv @ rv - l * lddot - ldot * ldot + 2.0 * alpha * cdot + alpha * alpha * c) / (r @ r)
        return np.concatenate([rv, g - lam * r, [ldot]])

    sols = []
    for k, (lo, hi) in enumerate(zip(psi_edges[:-1], psi_edges[1:])):
        args = (*length_rate[k], *drag[k])
        # a change of reel rate is an impulse along the tether: only the radial velocity jumps
        r, rv, l = state[:3], state[3:6], state[6]
        u = r / np.linalg.norm(r)
        state = np.concatenate([r, rv - (u @ rv) * u + (length_rate[k][0] + length_rate[k][1] * l) * u, [l]])
        sol = solve_ivp(f, (lo, hi), state, method="DOP853", rtol=rtol, atol=atol, dense_output=True, args=args)
        sols.append((lo, hi, sol.sol, args))
        state = sol.y[:, -1]
    psi = np.asarray(sample_psi, dtype=float)
    out = np.full((7, psi.size), np.nan)
    lam_l = np.full(psi.size, np.nan)
    for i, (lo, hi, sol, args) in enumerate(sols):
        # a sample on a switch belongs to the arc ending there (the tension jumps with the drag)
        sel = ((psi > lo) | ((i == 0) & (psi >= lo))) & (psi <= hi)
        if np.any(sel):
            out[:, sel] = sol(psi[sel])
            for j in np.flatnonzero(sel):
                s = out[:, j]
                acc = f(psi[j], s, *args)[3:6]
                g_free = acc  # r'' = g - lam r  ->  lam = (g - r'') . r / |r|^2 with g recomputed below
                r, rv = s[:3], s[3:6]
                d0, wy, wz_amp = args[2:]
                wz = wz_amp * math.cos(psi[j] + wind_u_offset)
                wn = math.hypot(wy, wz)
                g = np.array([2.0 * rv[1] + 3.0 * r[0], -2.0 * rv[0], -r[2]]) + np.array(
                    [0.0, -d0 * wn * wy, -d0 * wn * wz])
                lam_l[j] = ((g - g_free) @ r) / (r @ r) * math.sqrt(r @ r)
    x, y, z = out[0], out[1], out[2]
    rn = np.sqrt(x * x + y * y + z * z)
    return {"theta": np.unwrap(np.arctan2(-y, -x)), "phi": np.arcsin(z / rn), "length": rn,
            "tension_scaled": lam_l}
