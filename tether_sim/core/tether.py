"""A real tether in the rigid model: its mass, its distributed drag, drag at the subsatellite's altitude.

Plain-float numerics (no ROS, no arrays needed).  The rigid tether of length
l runs from the main body (the orbit, altitude h) to the subsatellite along
the unit vector r_hat(theta, phi) of :mod:`tether_sim.core.integrators.extended`;
the element at arc length s sits at altitude h(s) = h - s cos(phi) cos(theta).

Tether mass.  A uniform tether of linear density lambda adds int s^2 dm =
lambda l^3 / 3 to the subsatellite's m l^2: every inertia and every
gravity-gradient term of the Lagrangian scales with the same
I = m l^2 k_I,  k_I = 1 + lambda l / (3 m)   (the inertia ratio),
so the gravity-gradient torque of the tether is carried by k_I and the
angular equations keep their form with the generalised forces divided by
k_I.  The tether is paid out at the main body (s = 0, no moment arm), so
reeling carries no angular momentum and the Coriolis factor 2 l'/l of
(E1)-(E2) becomes I'/I = (2 l'/l) (1 + lambda l / (2 m)) / k_I.

Drag at altitude.  With ``drag_altitude: subsatellite`` the density at
altitude h - dh is rho(h) exp(dh / H), H the local scale height of the
density model (two_level/smooth: ``density_scale_height_km``; NRLMSIS: its
own, through the secant over the tether's initial length).  The subsatellite
feels E_s = exp(a cos(phi) cos(theta)), a = l / H.

Tether drag.  Per unit length f = -1/2 rho(h(s)) C_Dt d |v_n| v_n, v_n the
air-relative velocity normal to the tether (the orbital wind, as for the
subsatellite: libration speeds of ~1 m/s are neglected against 7.8 km/s).
v_n does not depend on s, so the generalised forces need only the moment
int_0^l s rho(h(s)) ds = rho(h) l^2 F1(a cos(phi) cos(theta)) with

    F_k(x) = int_0^1 u^k exp(x u) du     (:func:`moment`; F1(0) = 1/2).

In the paper's plane (phi = 0, l' = 0, wind opposite the orbital velocity)
the generalised Eq. (1) is

    (1')  theta'' = cos(theta) [G(theta) - 3 sin(theta)],
          G(theta) = [C E_s(theta) + C_t |cos(theta)| 2 F1(a cos(theta))] / k_I,

C = rho C_D A R^2 / (2 m l) the paper's Eq. (2) and C_t = rho C_Dt d R^2 / (4 m)
the tether drag parameter (at a = 0 the tether acts as a drag area C_Dt d l / 2
at the subsatellite, weighted by |cos(theta)|).  Its steady angle solves

    (4')  G(theta_0) = 3 sin(theta_0)     (paper: sin(theta_0) = C / 3),

the small-libration frequency about it (units of the orbital rate) is

    (6')  p^2 = 3 cos^2(theta_0) - cos(theta_0) G'(theta_0)     (paper: 3 - C^2 / 3),

and the resonance of one libration per orbit is

    (10') p = 1: with (4') a pair (theta_0, C); the paper's is C = sqrt(6),
          theta_0 = asin(sqrt(2/3)) = 54.74 deg, i.e. C_D A / (m l) = 2 sqrt(6) / (rho R^2).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from tether_sim.errors import ParameterError

__all__ = ["moment", "inertia_ratio", "tether_drag_parameter", "drag_torque", "drag_torque_slope",
           "steady_angle", "libration_frequency", "resonant_drag_parameter", "DYNEEMA", "TetherPhysics",
           "MAX_TETHER_MASS_RATIO"]

SERIES_LIMIT = 0.5
"""|x| below which :func:`moment` sums its power series (30 terms: below 1e-40 relative)."""

DYNEEMA = {
    # 12-strand UHMWPE (Dyneema SK75/SK78) braid class: fibre density 975 kg/m^3, modulus ~110 GPa, a braid
    # fills ~60 % of its circle; datasheets of 1 mm lines give 0.5-0.7 g/m and ~100 kg breaking load.
    # (linear density kg/m, EA N) per diameter m
    0.5e-3: (0.975e3 * 0.6 * math.pi / 4 * 0.5e-3 ** 2, 110e9 * 0.6 * math.pi / 4 * 0.5e-3 ** 2),
    1.0e-3: (0.975e3 * 0.6 * math.pi / 4 * 1.0e-3 ** 2, 110e9 * 0.6 * math.pi / 4 * 1.0e-3 ** 2),
}
"""(tether_linear_density_kg_m, tether_axial_stiffness_n) of 0.5 and 1 mm Dyneema braid (estimated class)."""


def moment(k: int, x: float) -> float:
    """F_k(x) = int_0^1 u^k exp(x u) du, k = 0, 1, 2 (series near 0, recursion F_k = (e^x - k F_{k-1}) / x)."""
    if abs(x) < SERIES_LIMIT:
        term = 1.0
        acc = 1.0 / (k + 1)
        for j in range(1, 30):
            term *= x / j
            acc += term / (j + k + 1)
        return acc
    ex = math.exp(x)
    f = math.expm1(x) / x
    for j in range(1, k + 1):
        f = (ex - j * f) / x
    return f


def inertia_ratio(linear_density_kg_m: float, length_m: float, mass_kg: float) -> float:
    """k_I = 1 + lambda l / (3 m): the tether's share of the system's inertia about the main body."""
    return 1.0 + linear_density_kg_m * length_m / (3.0 * mass_kg)


def tether_drag_parameter(rho_kg_m3: float, drag_coefficient: float, diameter_m: float, orbit_radius_m: float,
                          mass_kg: float) -> float:
    """C_t = rho C_Dt d R^2 / (4 m) of (1') (dimensionless)."""
    return rho_kg_m3 * drag_coefficient * diameter_m * orbit_radius_m ** 2 / (4.0 * mass_kg)


def drag_torque(theta: float, c: float, c_t: float = 0.0, k_i: float = 1.0, a: float = 0.0) -> float:
    """G(theta) of (1'): drag torque / (I omega^2) per cos(theta); ``a`` = l / H (0: drag at the main body)."""
    ct = math.cos(theta)
    return (c * math.exp(a * ct) + c_t * abs(ct) * 2.0 * moment(1, a * ct)) / k_i


def drag_torque_slope(theta: float, c: float, c_t: float = 0.0, k_i: float = 1.0, a: float = 0.0) -> float:
    """dG/dtheta of (1') for |theta| < pi/2 (analytic: F1' = F2)."""
    ct, st = math.cos(theta), math.sin(theta)
    x = a * ct
    sub = -c * a * st * math.exp(x)
    teth = c_t * (-st * 2.0 * moment(1, x) - ct * 2.0 * moment(2, x) * a * st)
    return (sub + teth) / k_i


def _bisect(f: Callable[[float], float], lo: float, hi: float) -> float:
    glo = f(lo)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        gm = f(mid)
        if (gm > 0.0) == (glo > 0.0):
            lo, glo = mid, gm
        else:
            hi = mid
        if hi - lo <= 4e-16 * max(1.0, abs(hi)):
            break
    return 0.5 * (lo + hi)


def steady_angle(c: float, c_t: float = 0.0, k_i: float = 1.0, a: float = 0.0) -> float:
    """theta_0 of (4'), rad in (0, pi/2); ValueError when drag beats the gravity gradient (no steady angle)."""
    if drag_torque(0.5 * math.pi, c, c_t, k_i, a) >= 3.0:
        raise ValueError(f"no steady angle: G(pi/2) = {drag_torque(0.5 * math.pi, c, c_t, k_i, a):.4g} >= 3")
    if c == 0.0 and c_t == 0.0:
        return 0.0
    return _bisect(lambda th: drag_torque(th, c, c_t, k_i, a) - 3.0 * math.sin(th), 0.0, 0.5 * math.pi)


def libration_frequency(c: float, c_t: float = 0.0, k_i: float = 1.0, a: float = 0.0) -> float:
    """p of (6') about the steady angle of (4'), in units of the orbital rate."""
    th = steady_angle(c, c_t, k_i, a)
    p2 = 3.0 * math.cos(th) ** 2 - math.cos(th) * drag_torque_slope(th, c, c_t, k_i, a)
    return math.sqrt(p2) if p2 > 0.0 else math.nan


def resonant_drag_parameter(c_t: float = 0.0, k_i: float = 1.0, a: float = 0.0) -> tuple[float, float]:
    """(C, theta_0) of (10'): the subsatellite drag parameter whose steady libration resonates (p = 1).

    Eq. (2) turns C into the resonant ballistic parameter C_D A / (m l) = 2 C / (rho R^2).  ValueError when
    the tether's drag alone already holds the libration past the resonant angle.
    """
    def c_of(th: float) -> float:  # (4') solved for C
        ct = math.cos(th)
        return (3.0 * k_i * math.sin(th) - c_t * ct * 2.0 * moment(1, a * ct)) / math.exp(a * ct)

    def g(th: float) -> float:
        return 3.0 * math.cos(th) ** 2 - math.cos(th) * drag_torque_slope(th, c_of(th), c_t, k_i, a) - 1.0

    lo, hi = 1e-9, 0.5 * math.pi - 1e-9
    if (g(lo) > 0.0) == (g(hi) > 0.0):
        raise ValueError("no resonant steady angle in (0, pi/2)")
    th = _bisect(g, lo, hi)
    c = c_of(th)
    if c <= 0.0:
        raise ValueError(f"the tether's drag alone resonates past the steady angle (C = {c:.4g} <= 0)")
    return c, th


MAX_TETHER_MASS_RATIO = 10.0
"""Heaviest tether admitted, in subsatellite masses (lambda l_max <= 10 m): beyond it the subsatellite is a
tip mass on a heavy cable, a different system (and the main body would no longer carry the orbit)."""


@dataclass(frozen=True)
class TetherPhysics:
    """The real-tether knobs of one run (schema group ``tether``), in the integrators' units.

    ``mu_per_m`` = lambda / m (1/m); ``drag_per_rho`` = C_Dt d R^2 / (2 m) (m^3/kg: times rho gives the
    extended model's dt); ``at_subsatellite``: densities at each body's own altitude.
    """

    mu_per_m: float = 0.0
    drag_per_rho: float = 0.0
    at_subsatellite: bool = False
    model: str = "rigid"

    @classmethod
    def from_params(cls, params: Mapping[str, Any], orbit_radius_m: float) -> TetherPhysics:
        """From validated schema values; refuses a tether heavier than MAX_TETHER_MASS_RATIO subsatellites."""
        m = params["mass_kg"]
        lam = params["tether_linear_density_kg_m"]
        longest = max(params["tether_length_m"], params["length_max_m"] if params["length_rate_m_s"] > 0.0 else 0.0)
        if lam * longest > MAX_TETHER_MASS_RATIO * m:
            raise ParameterError("tether_linear_density_kg_m", f"makes the tether {lam * longest:.4g} kg at "
                                 f"{longest:g} m: at most {MAX_TETHER_MASS_RATIO:g} x mass_kg = "
                                 f"{MAX_TETHER_MASS_RATIO * m:g} kg")
        return cls(lam / m, params["tether_drag_coefficient"] * params["tether_diameter_m"] * orbit_radius_m ** 2
                   / (2.0 * m), params["drag_altitude"] == "subsatellite", params["tether_model"])

    @property
    def active(self) -> bool:
        """True when the run leaves the paper's rigid massless tether with drag at the main body."""
        return bool(self.mu_per_m != 0.0 or self.drag_per_rho != 0.0 or self.at_subsatellite
                    or self.model != "rigid")

    def steady_angle(self, c: float, rho: float, length_m: float, kappa_per_m: float) -> float:
        """theta_0 of (4') for the subsatellite's C, density ``rho`` and 1/H ``kappa_per_m`` (rad)."""
        k_i = 1.0 + self.mu_per_m * length_m / 3.0
        return steady_angle(c, 0.5 * self.drag_per_rho * rho, k_i, kappa_per_m * length_m if
                            self.at_subsatellite else 0.0)
