"""Floquet analysis of Eq. (1) linearized about the day and night steady states.

About theta_0i = asin(C_i / 3) the small libration x = theta - theta_0i obeys
x'' + p_i^2 x = 0 (Eq. 5) with p_i = sqrt(3 - C_i^2 / 3) (Eq. 6), so over
one orbit (starting at dawn, Psi = -Psi1, as in the paper) the linear system
is piecewise constant: the day segment of length 2 Psi1 at frequency p1 and
the night segment of length Psi2 at p2.  With x = (x, x') and the segment
transfer matrix

    Phi(p, L) = [[cos pL, sin(pL) / p], [-p sin pL, cos pL]],

one orbit is the affine map (in the day's coordinates)

    x_{k+1} = M x_k + b,   M = Phi(p2, Psi2) Phi(p1, 2 Psi1),   b = (Phi(p2, Psi2) - I) d,

where d = (theta_01 - theta_02, 0) is the jump of the equilibrium at each
switch (theta itself is continuous; its reference changes).  det M = 1, so
the Floquet multipliers are lambda = (tr M +- sqrt(tr^2 M - 4)) / 2:

* ``|tr M| > 2``: a real multiplier outside the unit circle: parametric
  instability (exponential growth even without the forcing b).
* ``|tr M| <= 2``: both on the unit circle; the affine map has the bounded
  fixed point ``x* = (I - M)^-1 b`` and the motion circles around it.  As
  ``tr M -> 2`` a multiplier approaches 1, ``det(I - M) = 2 - tr M -> 0`` and
  ``|x*|`` grows without bound: forced resonance (the density jump forces
  the libration once per orbit).

The paper's simple condition (Eq. 8, n = 1) is p_i = 1 for one of the two
densities; the Floquet condition is on the whole orbit, roughly
``p1 2 Psi1 + p2 Psi2 = 2 pi`` (:func:`orbit_phase`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tether_sim.core.physics import TWO_PI, libration_frequency

__all__ = ["segment_matrix", "monodromy", "FloquetResult", "floquet", "orbit_phase", "linear_response",
           "resonance_ballistic", "linear_crossing_orbit"]

def _freq(c: np.ndarray | float) -> np.ndarray:
    return np.asarray(libration_frequency(np.asarray(c, dtype=float)))  # NaN where C^2 > 9 (no steady state)


def segment_matrix(p: np.ndarray | float, length: np.ndarray | float) -> np.ndarray:
    """Transfer matrix of x'' + p^2 x = 0 over ``length`` (rad of Psi), shape ``(..., 2, 2)``."""
    p = np.asarray(p, dtype=float)
    length = np.asarray(length, dtype=float)
    p, length = np.broadcast_arrays(p, length)
    ph = p * length
    c, s = np.cos(ph), np.sin(ph)
    with np.errstate(divide="ignore", invalid="ignore"):
        s_over_p = np.where(p > 0, s / np.where(p > 0, p, 1.0), length)  # limit p -> 0: free drift
    out = np.empty(p.shape + (2, 2))
    out[..., 0, 0] = c
    out[..., 0, 1] = s_over_p
    out[..., 1, 0] = -p * s
    out[..., 1, 1] = c
    return out


def monodromy(c_day: np.ndarray | float, c_night: np.ndarray | float, psi1: np.ndarray | float
              ) -> tuple[np.ndarray, np.ndarray]:
    """One-orbit affine map ``x -> M x + b`` from dawn (Psi = -Psi1): ``(M (..., 2, 2), b (..., 2))``."""
    c1, c2, psi1 = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (c_day, c_night, psi1)))
    psi2 = 2.0 * (math.pi - psi1)
    phi1 = segment_matrix(_freq(c1), 2.0 * psi1)
    phi2 = segment_matrix(_freq(c2), psi2)
    m = phi2 @ phi1
    with np.errstate(invalid="ignore"):
        jump = np.arcsin(c1 / 3.0) - np.arcsin(c2 / 3.0)
    d = np.stack([jump, np.zeros_like(jump)], axis=-1)
    b = np.einsum("...ij,...j->...i", phi2, d) - d
    return m, b


def orbit_phase(c_day: np.ndarray | float, c_night: np.ndarray | float, psi1: np.ndarray | float) -> np.ndarray:
    """Libration phase accumulated over one orbit, ``p1 2 Psi1 + p2 Psi2`` (rad)."""
    psi1 = np.asarray(psi1, dtype=float)
    return np.asarray(_freq(c_day) * 2.0 * psi1 + _freq(c_night) * 2.0 * (math.pi - psi1))


@dataclass
class FloquetResult:
    """Floquet quantities of the one-orbit map, arrays of the broadcast input shape."""

    trace: np.ndarray
    """tr M (det M = 1): |tr M| > 2 is parametric instability, tr M -> 2 is forced resonance."""
    multipliers: np.ndarray
    """The two Floquet multipliers, complex, shape ``(..., 2)``."""
    fixed_point: np.ndarray
    """x* = (I - M)^-1 b, shape ``(..., 2)`` (rad, rad per rad of Psi); inf at a multiplier 1."""

    @property
    def spectral_radius(self) -> np.ndarray:
        """Largest |lambda| (1 on the unit circle)."""
        return np.asarray(np.max(np.abs(self.multipliers), axis=-1))

    @property
    def parametric_unstable(self) -> np.ndarray:
        """|tr M| > 2 (a multiplier leaves the unit circle)."""
        return np.asarray(np.abs(self.trace) > 2.0)

    @property
    def distance_to_one(self) -> np.ndarray:
        """min |lambda - 1|: how close the map is to forced resonance."""
        return np.asarray(np.min(np.abs(self.multipliers - 1.0), axis=-1))

    @property
    def rotation(self) -> np.ndarray:
        """Rotation angle arccos(tr M / 2) in [0, pi] on the unit circle (NaN off it)."""
        with np.errstate(invalid="ignore"):
            return np.where(np.abs(self.trace) <= 2.0, np.arccos(np.clip(self.trace / 2.0, -1.0, 1.0)), np.nan)

    @property
    def forced_amplitude(self) -> np.ndarray:
        """|x*_theta|: libration offset the switch forcing sustains (rad); grows without bound at tr M = 2."""
        return np.asarray(np.abs(self.fixed_point[..., 0]))


def floquet(c_day: np.ndarray | float, c_night: np.ndarray | float, psi1: np.ndarray | float) -> FloquetResult:
    """Monodromy, multipliers and forced fixed point for every (C1, C2, Psi1) (NaN where C_i >= 3)."""
    m, b = monodromy(c_day, c_night, psi1)
    tr = m[..., 0, 0] + m[..., 1, 1]
    det = m[..., 0, 0] * m[..., 1, 1] - m[..., 0, 1] * m[..., 1, 0]
    disc = np.sqrt((tr * tr - 4.0 * det).astype(complex))
    lam = np.stack([(tr + disc) / 2.0, (tr - disc) / 2.0], axis=-1)
    # (I - M)^-1 b by Cramer's rule: det(I - M) = 1 - tr M + det M = 2 - tr M
    a11, a12, a21, a22 = 1.0 - m[..., 0, 0], -m[..., 0, 1], -m[..., 1, 0], 1.0 - m[..., 1, 1]
    den = a11 * a22 - a12 * a21
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.stack([(a22 * b[..., 0] - a12 * b[..., 1]) / den, (a11 * b[..., 1] - a21 * b[..., 0]) / den], axis=-1)
    return FloquetResult(tr, lam, x)


def linear_response(c_day: np.ndarray | float, c_night: np.ndarray | float, psi1: np.ndarray | float,
                    orbits: float, samples: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """The *linearized* motion from the paper's initial state: (first |theta| = 90 deg orbit, max |theta|).

    The linear solution is exact on each segment (theta = theta_0i + x cos(p s) + x'/p sin(p s)), so it is
    sampled at ``samples`` points per segment and the crossing interpolated linearly.  The crossing orbit
    is NaN where there is none in ``orbits`` orbits; both are NaN where there is no steady state.  Both are
    directly comparable with the simulated :class:`~tether_sim.studies.sweep_map.SweepResult` fields, which shows where
    the linear analysis predicts the nonlinear motion and where it does not.
    """
    c1, c2, psi1 = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (c_day, c_night, psi1)))
    shape = c1.shape
    c1, c2, psi1 = c1.ravel(), c2.ravel(), psi1.ravel()
    p1, p2 = _freq(c1), _freq(c2)
    with np.errstate(invalid="ignore"):
        t01, t02 = np.arcsin(c1 / 3.0), np.arcsin(c2 / 3.0)
    psi2 = 2.0 * (math.pi - psi1)
    segs = ((p1, 2.0 * psi1, t01, t02, np.zeros_like(psi1)), (p2, psi2, t02, t01, 2.0 * psi1))
    x = np.zeros(c1.size)
    v = np.zeros(c1.size)  # paper: theta = theta_01, theta' = 0 at dawn
    cross = np.full(c1.size, np.nan)
    peak = np.abs(t01)
    frac = np.linspace(0.0, 1.0, samples + 1)
    n_orbits = int(math.ceil(orbits))
    for k in range(n_orbits):
        for p, length, t0, t_next, offset in segs:
            s = length[:, None] * frac[None, :]
            ps = p[:, None] * s
            with np.errstate(divide="ignore", invalid="ignore"):
                th = t0[:, None] + x[:, None] * np.cos(ps) + (v / p)[:, None] * np.sin(ps)
            if k == n_orbits - 1:  # the last orbit may be partial: only up to Psi_start + 2 pi orbits
                th = np.where(k + (offset[:, None] + s) / TWO_PI <= orbits, th, np.nan)
            peak = np.fmax(peak, np.nanmax(np.abs(th), axis=1, initial=0.0))
            g = np.abs(th) - 0.5 * math.pi  # >= 0: at or past the horizontal
            hit = g >= 0.0
            first = np.where(hit.any(axis=1), hit.argmax(axis=1), -1)
            new = (first >= 0) & np.isnan(cross)
            if np.any(new):
                r = np.flatnonzero(new)
                j = first[r]
                jp = np.maximum(j - 1, 0)
                g0, g1 = g[r, jp], g[r, j]
                w = np.where(j > 0, -g0 / np.where(g1 - g0 == 0, 1.0, g1 - g0), 0.0)
                s_hit = s[r, jp] + w * (s[r, j] - s[r, jp])
                cross[r] = k + (offset[r] + s_hit) / TWO_PI
            # end of segment, then change reference to the next arc's equilibrium (theta is continuous)
            pl = p * length
            with np.errstate(divide="ignore", invalid="ignore"):
                x, v = x * np.cos(pl) + v / p * np.sin(pl), -x * p * np.sin(pl) + v * np.cos(pl)
            x = x + (t0 - t_next)
    bad = ~(np.isfinite(p1) & np.isfinite(p2))
    peak[bad] = np.nan
    cross[bad] = np.nan
    return cross.reshape(shape), peak.reshape(shape)


def linear_crossing_orbit(c_day: np.ndarray | float, c_night: np.ndarray | float, psi1: np.ndarray | float,
                          orbits: float, samples: int = 64) -> np.ndarray:
    """Orbit of the first |theta| = 90 deg of the linearized motion (NaN: none); see :func:`linear_response`."""
    return linear_response(c_day, c_night, psi1, orbits, samples)[0]


def resonance_ballistic(rho_day: np.ndarray | float, rho_night: np.ndarray | float, orbit_radius_m: np.ndarray | float,
                        psi1: np.ndarray | float, phase_turns: float = 1.0) -> np.ndarray:
    """C_D A/(m l) at which the libration phase per orbit is ``phase_turns`` * 2 pi (NaN: none below C_i = 3).

    The whole-orbit counterpart of Eq. (10): ``p(C1) 2 Psi1 + p(C2) Psi2 = 2 pi n`` with
    ``C_i = b rho_i R^2 / 2``, solved for b by bisection (the phase falls monotonically as b grows).
    """
    rho1, rho2, r, psi1 = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in
                                                (rho_day, rho_night, orbit_radius_m, psi1)))
    k = 0.5 * r * r
    hi = 3.0 / (k * np.maximum(rho1, rho2))  # the larger C reaches 3 here
    lo = np.zeros_like(hi)
    target = TWO_PI * phase_turns

    def phase(b: np.ndarray) -> np.ndarray:
        return orbit_phase(np.minimum(b * k * rho1, 3.0), np.minimum(b * k * rho2, 3.0), psi1)

    ok = (phase(lo) >= target) & (phase(hi) <= target)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        above = phase(mid) > target
        lo = np.where(above, mid, lo)
        hi = np.where(above, hi, mid)
    return np.where(ok, 0.5 * (lo + hi), np.nan)
