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
