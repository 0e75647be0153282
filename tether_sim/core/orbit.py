"""Orbit, Sun and shadow geometry of the extended model (no ROS, no numba).

Two orbits:

* ``ecliptic`` (the paper): the orbit lies in the ecliptic, the Sun is fixed in
  it (the paper's assumption 1), Psi = 0 at the subsolar point.  Seen from
  the equator this is an orbit of inclination epsilon (the obliquity at the
  epoch) whose ascending node is the vernal equinox, so the argument of
  latitude is u = Psi + lambda_sun(epoch) (used by the co-rotating atmosphere
  and the NRLMSIS track).
* ``inclined``: a circular orbit of inclination ``inclination_deg`` and node
  ``raan_deg`` (equatorial, true of date); the Sun moves along the ecliptic
  (offline ephemeris, :mod:`tether_sim.core.ephemeris`), so the beta angle and the
  shadow arcs follow the season.  Psi = u - u_noon, with u_noon the argument
  of latitude of the Sun's projection on the orbit plane at the epoch (Psi = 0
  is orbit noon at the epoch, as in the paper).

The epoch (``msis_epoch``) is the time of the run's start (Psi = psi_start).

Shadows: ``cylindrical`` (the paper: night where the satellite is behind the
Earth inside the cylinder of radius R_E) and ``conical`` (umbra and
penumbra of the solar disk, with the lit fraction of the disk, planar
circle-overlap formula on the apparent radii).  Switches (shadow entry and
exit, umbra and penumbra boundaries) are roots of smooth functions of Psi,
bracketed on a 0.25 deg grid and bisected to 1e-13 rad.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from tether_sim.core.ephemeris import (
    SUN_RADIUS_M,
    days_since_j2000,
    gmst_rad,
    parse_epoch,
    sun_direction_eci,
    sun_ecliptic,
)
from tether_sim.core.physics import TWO_PI, shadow_angles

__all__ = ["OrbitGeometry", "ORBIT_MODELS", "SHADOW_MODELS", "disk_overlap_fraction"]

ORBIT_MODELS = ("ecliptic", "inclined")
SHADOW_MODELS = ("cylindrical", "conical")
_GRID_RAD = math.radians(0.25)
_CHUNK_RAD = 100 * TWO_PI  # switches are searched 100 orbits at a time


def disk_overlap_fraction(sep: np.ndarray, r_sun: float, r_earth: float) -> np.ndarray:
    """Fraction of the solar disk (apparent radius r_sun) hidden by the Earth's (r_earth) at separation sep."""
    d = np.asarray(sep, dtype=float)
    a, b = r_sun, r_earth
    out = np.where(d >= a + b, 0.0, 1.0)
    part = (d < a + b) & (d > b - a)
    if np.any(part):
        dd = d[part]
        c1 = np.clip((dd * dd + a * a - b * b) / (2 * dd * a), -1, 1)
        c2 = np.clip((dd * dd + b * b - a * a) / (2 * dd * b), -1, 1)
        k = np.sqrt(np.maximum((-dd + a + b) * (dd + a - b) * (dd - a + b) * (dd + a + b), 0.0))
        area = a * a * np.arccos(c1) + b * b * np.arccos(c2) - 0.5 * k
        out[part] = area / (math.pi * a * a)
    return out


class OrbitGeometry:
    """Where the subsatellite is, where the Sun is and whether it is lit, as functions of Psi."""

    def __init__(self, params: Mapping[str, Any], omega_rad_s: float):
        p = params
        self.model = p["orbit_model"]
        self.shadow_model = p["shadow_model"]
        self.earth_radius_m = p["earth_radius_km"] * 1e3
        self.radius_m = self.earth_radius_m + p["altitude_km"] * 1e3
        self.omega = omega_rad_s
        self.epoch = parse_epoch(p["msis_epoch"])
        self.n0 = days_since_j2000(self.epoch)
        lam, eps, _ = sun_ecliptic(self.n0)
        if self.model == "ecliptic":
            self.inclination = float(eps)
            self.raan = 0.0
        else:
            self.inclination = math.radians(p["inclination_deg"])
            self.raan = math.radians(p["raan_deg"])
        ci, si = math.cos(self.inclination), math.sin(self.inclination)
        co, so = math.cos(self.raan), math.sin(self.raan)
        self.P = np.array([co, so, 0.0])
        self.Q = np.array([-so * ci, co * ci, si])
        self.H = np.array([so * si, -co * si, ci])
        s0 = sun_direction_eci(self.n0)
        self.u_noon = float(lam) if self.model == "ecliptic" else math.atan2(float(s0 @ self.Q), float(s0 @ self.P))
        self.beta0 = 0.0 if self.model == "ecliptic" else math.asin(float(s0 @ self.H))
        self.psi_ref = 0.0  # Psi at the epoch (set by the Simulation: its psi_start)
        self.earth_angle = math.asin(self.earth_radius_m / self.radius_m)
        self.paper = self.model == "ecliptic" and self.shadow_model == "cylindrical"

    # --- geometry -------------------------------------------------------------------------------------------
    def days(self, psi: np.ndarray | float) -> np.ndarray:
        """Days since J2000 at ``psi``."""
        return self.n0 + (np.asarray(psi, dtype=float) - self.psi_ref) / self.omega / 86400.0

    def position(self, psi: np.ndarray | float) -> np.ndarray:
        """Unit vector(s) from the Earth's centre to the main body (ECI), shape (..., 3)."""
        u = np.asarray(psi, dtype=float) + self.u_noon
        return np.asarray(np.cos(u)[..., None] * self.P + np.sin(u)[..., None] * self.Q)

    def sun(self, psi: np.ndarray | float) -> np.ndarray:
        """Unit vector(s) to the Sun (ECI); fixed at the epoch's on the paper's ecliptic orbit."""
        psi = np.asarray(psi, dtype=float)
        if self.model == "ecliptic":
            s = np.cos(self.u_noon) * self.P + np.sin(self.u_noon) * self.Q
            return np.broadcast_to(s, psi.shape + (3,))
        return sun_direction_eci(self.days(psi))

    def beta(self, psi: np.ndarray | float) -> np.ndarray:
        """Beta angle (Sun elevation over the orbit plane), rad."""
        return np.asarray(np.arcsin(self.sun(psi) @ self.H))

    def _cos_gamma(self, psi: np.ndarray) -> np.ndarray:
        """cos of the angle between the Sun and the Earth's centre seen from the satellite."""
        return np.asarray(-np.sum(self.position(psi) * self.sun(psi), axis=-1))

    def sun_angle(self) -> float:
        """Apparent solar radius, rad (at 1 AU)."""
        return math.asin(SUN_RADIUS_M / 1.495978707e11)

    def lit_fraction(self, psi: np.ndarray | float) -> np.ndarray:
        """Lit fraction of the solar disk (1: day, 0: night/umbra, between: penumbra) at ``psi``."""
        psi = np.asarray(psi, dtype=float)
        if self.shadow_model == "cylindrical":
            return np.where(self._cylinder_g(psi) < 0.0, 0.0, 1.0)
        gamma = np.arccos(np.clip(self._cos_gamma(psi), -1.0, 1.0))
        return 1.0 - disk_overlap_fraction(gamma, self.sun_angle(), self.earth_angle)

    def _cylinder_g(self, psi: np.ndarray) -> np.ndarray:
        """< 0 inside the shadow cylinder: r.s + sqrt(1 - (R_E/R)^2)."""
        return np.asarray(np.sum(self.position(psi) * self.sun(psi), axis=-1) + math.cos(self.earth_angle))

    def _switch_functions(self) -> list[Callable[[np.ndarray], np.ndarray]]:
        if self.shadow_model == "cylindrical":
            return [self._cylinder_g]
        a_s, a_e = self.sun_angle(), self.earth_angle

        def pen(psi: np.ndarray) -> np.ndarray:
            return np.asarray(np.arccos(np.clip(self._cos_gamma(psi), -1, 1)) - (a_e + a_s))

        def umb(psi: np.ndarray) -> np.ndarray:
            return np.asarray(np.arccos(np.clip(self._cos_gamma(psi), -1, 1)) - (a_e - a_s))

        return [pen, umb]

    def switches(self, psi_a: float, psi_b: float) -> np.ndarray:
        """Every shadow switch in (psi_a, psi_b): roots of the switch functions, to 1e-13 rad."""
        if self.paper:
            psi1, _ = shadow_angles(self.earth_radius_m, self.radius_m)
            k0 = math.floor((psi_a + psi1) / TWO_PI) - 1
            k1 = math.ceil((psi_b + psi1) / TWO_PI) + 1
            ks = np.arange(k0, k1 + 1, dtype=float)
            sw = np.concatenate([-psi1 + TWO_PI * ks, psi1 + TWO_PI * ks])
            return np.unique(sw[(sw > psi_a) & (sw < psi_b)])
        if psi_b - psi_a > _CHUNK_RAD:  # long runs: a chunk at a time (bounded memory)
            edges = np.append(np.arange(psi_a, psi_b, _CHUNK_RAD), psi_b)
            parts = [self.switches(float(a), float(b)) for a, b in zip(edges[:-1], edges[1:])]
            # a root exactly on a chunk edge would be lost by the open intervals: such a root is a switch
            # of measure zero in Psi; accept the edge itself when the lit fraction changes across it
            inner = [float(e) for e in edges[1:-1]
                     if self.lit_fraction(e - 1e-9) != self.lit_fraction(e + 1e-9)]
            return np.unique(np.concatenate([*parts, np.array(inner)]))
        n = max(int(math.ceil((psi_b - psi_a) / _GRID_RAD)), 2)
        grid = np.linspace(psi_a, psi_b, n + 1)
        roots = []
        for fn in self._switch_functions():
            g = fn(grid)
            idx = np.flatnonzero(np.sign(g[:-1]) * np.sign(g[1:]) < 0)
            lo, hi = grid[idx].copy(), grid[idx + 1].copy()
            glo = g[idx]
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                gm = fn(mid)
                same = np.sign(gm) == np.sign(glo)
                lo = np.where(same, mid, lo)
                glo = np.where(same, gm, glo)
                hi = np.where(same, hi, mid)
                if np.all(hi - lo < 1e-13):
                    break
            roots.append(0.5 * (lo + hi))
        sw = np.sort(np.concatenate(roots)) if roots else np.zeros(0)
        return sw[(sw > psi_a) & (sw < psi_b)]

    def first_dawn(self, psi_from: float = -math.pi) -> float:
        """The first switch into full sunlight (start of a day arc) after ``psi_from``; ``psi_from`` if never dark."""
        sw = self.switches(psi_from, psi_from + TWO_PI)
        for s in sw:
            if self.lit_fraction(s + 1e-6) >= 1.0 > self.lit_fraction(s - 1e-6):
                return float(s)
        return float(psi_from)

    def eclipse_fraction(self, psi_a: float, n: int = 20000) -> float:
        """Fraction of one orbit from ``psi_a`` spent in shadow (1 - mean lit fraction)."""
        psi = psi_a + TWO_PI * (np.arange(n) + 0.5) / n
        return float(1.0 - np.mean(self.lit_fraction(psi)))

    # --- relative wind and track -------------------------------------------------------------------------
    def wind(self, earth_rate_rad_s: float) -> tuple[float, float, float]:
        """(wy, wz_amp, u - Psi) of the wind relative to an atmosphere co-rotating at ``earth_rate_rad_s``.

        v_rel / (R omega) = (0, 1 - (omega_E/omega) cos i, (omega_E/omega) sin i cos u) in the orbital frame.
        """
        k = earth_rate_rad_s / self.omega
        return 1.0 - k * math.cos(self.inclination), k * math.sin(self.inclination), self.u_noon

    def track(self, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(geodetic-free spherical latitude deg, longitude deg, UTC datetime64[ms]) of the main body at ``psi``."""
        r = self.position(psi)
        lat = np.degrees(np.arcsin(np.clip(r[..., 2], -1, 1)))
        lon = np.degrees(np.arctan2(r[..., 1], r[..., 0]) - gmst_rad(self.days(psi)))
        lon = (lon + 180.0) % 360.0 - 180.0
        ms = np.round((np.asarray(psi) - self.psi_ref) / self.omega * 1000.0).astype("int64")
        when = np.datetime64(self.epoch.replace(tzinfo=None), "ms") + ms.astype("timedelta64[ms]")
        return lat, lon, when
