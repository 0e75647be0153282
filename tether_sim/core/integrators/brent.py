"""Brent's minimisation of a function of one variable on a bracket, by reverse communication (numba, no ROS): the
caller evaluates the function at each trial point, so a compiled integrator can minimise a quantity of its own
steps (extended's tension between two event samples).

Brent (1973), *Algorithms for Minimization without Derivatives*, ch. 5 (procedure ``localmin``): golden-section
steps, parabolic steps through the three best points when they shrink the bracket fast enough, no trial closer
than ``tol`` to another.  The state lives in an array of NBRENT floats::

    x = begin(st, a, b, tol); f(x) -> first(st, fx)
    while (u := propose(st)) == u: update(st, u, f(u))      # propose: nan when the bracket is below tol
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["NBRENT", "X", "W", "V", "FX", "begin", "first", "propose", "update"]

A, B, X, W, V, FX, FW, FV, D, E, TOL = range(11)
NBRENT = 11
_GOLD = 0.5 * (3.0 - math.sqrt(5.0))


@njit(cache=True)
def begin(st: np.ndarray, a: float, b: float, tol: float) -> float:
    """Start on [a, b] (trials at least ``tol`` apart); the first trial point (its value goes to :func:`first`)."""
    st[A], st[B], st[TOL], st[D], st[E] = a, b, tol, 0.0, 0.0
    st[X] = st[W] = st[V] = a + _GOLD * (b - a)
    return st[X]


@njit(cache=True)
def first(st: np.ndarray, fx: float) -> None:
    """The function's value at the first trial point."""
    st[FX] = st[FW] = st[FV] = fx


@njit(cache=True)
def propose(st: np.ndarray) -> float:
    """The next trial point; nan when the minimum is located to the tolerance."""
    a, b, x, w, v, tol1 = st[A], st[B], st[X], st[W], st[V], st[TOL]
    fx, fw, fv, d, e = st[FX], st[FW], st[FV], st[D], st[E]
    xm = 0.5 * (a + b)
    if abs(x - xm) <= 2.0 * tol1 - 0.5 * (b - a):
        return math.nan
    golden = True
    if abs(e) > tol1:  # the parabola through x, w, v
        r = (x - w) * (fx - fv)
        q = (x - v) * (fx - fw)
        p = (x - v) * q - (x - w) * r
        q = 2.0 * (q - r)
        if q > 0.0:
            p = -p
        q = abs(q)
        if abs(p) < abs(0.5 * q * e) and q * (a - x) < p < q * (b - x):
            e, d, golden = d, p / q, False
            if x + d - a < 2.0 * tol1 or b - x - d < 2.0 * tol1:
                d = math.copysign(tol1, xm - x)
    if golden:
        e = (a - x) if x >= xm else (b - x)
        d = _GOLD * e
    st[D], st[E] = d, e
    return x + (d if abs(d) >= tol1 else math.copysign(tol1, d))


@njit(cache=True)
def update(st: np.ndarray, u: float, fu: float) -> None:
    """The function's value ``fu`` at the trial point ``u``: the bracket and the three best points."""
    x, w, v, fx, fw, fv = st[X], st[W], st[V], st[FX], st[FW], st[FV]
    if fu <= fx:
        if u >= x:
            st[A] = x
        else:
            st[B] = x
        st[V], st[W], st[X], st[FV], st[FW], st[FX] = w, x, u, fw, fx, fu
        return
    if u < x:
        st[A] = u
    else:
        st[B] = u
    if fu <= fw or w == x:
        st[V], st[W], st[FV], st[FW] = w, u, fw, fu
    elif fu <= fv or v in (x, w):
        st[V], st[FV] = u, fu
