"""Scans and reports on top of the simulation: the library half of ``tether-sim plot`` and ``resonance``.

* :func:`sensitivity_scan` / :func:`sensitivity_report`: the first-crossing orbit against the day
  density rho_1 (how finely Fig. 4 depends on it).
* :func:`cut_scan` / :func:`cut_report`: one altitude of the resonance map, the simulation beside the
  linear (Floquet) analysis along C_D A/(m l) = ratio x Eq. (10).
* :func:`resonance_report`: Eq. (10) both ways for one configuration.

Errors are :class:`~tether_sim.errors.ParameterError` naming the schema field or the argument of the
function (``span``, ``points``, ...), never a command-line flag. No ROS import.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from tether_sim.config.run_config import RunConfig
from tether_sim.config.schema import PARAM_BY_NAME
from tether_sim.core.batch import simulate_batch
from tether_sim.core.density import DEFAULT_SCALE_HEIGHT_KM, densities_at_altitude, make_model
from tether_sim.core.physics import (
    TetherConfig,
    drag_parameter,
    libration_frequency,
    required_ballistic,
    resonance_altitude_km,
)
from tether_sim.errors import ParameterError

__all__ = ["sensitivity_scan", "sensitivity_report", "cut_scan", "cut_report", "intervals", "resonance_report",
           "RESONANCE_SEARCH_KM", "MAX_SCAN_POINTS"]

# Altitudes searched for a resonance: the schema's lowest altitude up to where NRLMSIS and the
# free-molecular drag model of Eq. (2) hold (the sweep map's ceiling too).
RESONANCE_SEARCH_KM = (float(PARAM_BY_NAME["altitude_km"].minimum or 0.0), 1000.0)
MAX_SCAN_POINTS = 1_000_000  # one scan's arrays stay far below a gigabyte


def _check_points(points: int, name: str = "points") -> int:
    if isinstance(points, bool) or int(points) != points or not 2 <= points <= MAX_SCAN_POINTS:
        raise ParameterError(name, f"must be a whole number in [2, {MAX_SCAN_POINTS:.0e}], got {points!r}")
    return int(points)


# --- sensitivity: crossing orbit vs rho_1 ---------------------------------------------------------------------

def sensitivity_scan(params: Mapping[str, Any], rho_day: np.ndarray) -> np.ndarray:
    """First-crossing orbit (NaN: none) for every day density ``rho_day`` (kg/m^3), the rest from ``params``.

    The paper's initial condition (Psi = -Psi1, theta = theta_01, theta' = 0), two-level density.
    """
    cfg = TetherConfig.from_params(RunConfig.from_mapping(params))
    psi1, _ = cfg.shadow
    rho_day = np.asarray(rho_day, dtype=float)
    c_day = np.asarray(drag_parameter(cfg.ballistic, rho_day, cfg.orbit_radius_m), dtype=float)
    c_night = cfg.drag_parameter(params["rho_night_kg_m3"])
    if not np.all(np.isfinite(c_day)) or np.any(c_day >= 3.0):
        lim = 3.0 / cfg.drag_parameter(1.0)
        raise ParameterError("rho_day_kg_m3", f"part of the scanned range gives C_1 >= 3 (no steady state): "
                             f"need rho_day_kg_m3 < {lim:.4g} kg/m^3 over the whole range")
    if c_night >= 3.0:
        cfg.check_density(params["rho_night_kg_m3"], "rho_night_kg_m3")
    r = simulate_batch(np.full(rho_day.size, psi1), c_day, np.full(rho_day.size, c_night), params["orbits"],
                       math.radians(params["step_deg"]))
    return r.first_crossing_orbit


def sensitivity_report(params: Mapping[str, Any], span: float, points: int
                       ) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Scan rho_1 over ``rho_day * (1 -+ span)`` in ``points`` steps: (rho_day, crossing orbit, summary).

    The summary counts the points that cross in the ninth orbit (the paper's Fig. 4) and their rho_1 range.
    """
    if params["density_model"] != "two_level":
        raise ParameterError("density_model", "the sensitivity scan varies rho_day of the two_level model")
    if not (isinstance(span, (int, float)) and 0.0 < span < 1.0):
        raise ParameterError("span", f"must be in (0, 1), got {span!r}")
    points = _check_points(points)
    ref = params["rho_day_kg_m3"]
    rho = np.linspace(ref * (1 - span), ref * (1 + span), points)
    fc = sensitivity_scan(params, rho)
    ninth = (fc >= 8.0) & (fc < 9.0)
    inband = rho[ninth]
    rep = {"points": int(rho.size), "ninth_orbit_points": int(ninth.sum()),
           "ninth_orbit_rho_min": float(inband.min()) if inband.size else None,
           "ninth_orbit_rho_max": float(inband.max()) if inband.size else None,
           "reference_crossing_orbit": float(sensitivity_scan(params, np.array([ref]))[0])}
    return rho, fc, rep


# --- cut: one altitude of the map, simulation beside the Floquet analysis ---------------------------------------

def cut_scan(params: Mapping[str, Any], ratio: np.ndarray) -> dict[str, Any]:
    """Simulation and linear analysis along C_D A/(m l) = ratio * Eq. (10) at the scenario's altitude.

    Returns the Eq. (10) value ``b_eq10``, the ballistic values, the simulated first-crossing orbit and
    max |theta| (NaN where C_i >= 3), the linear response's crossing and peak, the parametric
    instability mask, the resonance lines (as ratios) and the density model.
    """
    from tether_sim.studies.floquet import floquet, linear_response, resonance_ballistic

    run = RunConfig.from_mapping(params)
    cfg = TetherConfig.from_params(run)
    model = make_model(run)
    if not model.rho_night > 0:
        raise ParameterError("rho_night_kg_m3", "must be > 0 for a cut along Eq. (10) (it divides by it)")
    psi1, _ = cfg.shadow
    r = cfg.orbit_radius_m
    b10 = float(required_ballistic(model.rho_night, cfg.earth_radius_m, cfg.altitude_m))
    if not (math.isfinite(b10) and b10 > 0):
        raise ParameterError("rho_night_kg_m3", f"Eq. (10) gives no finite C_D A/(m l) > 0 for {model.rho_night:g} "
                             "kg/m^3 (too large)")
    ratio = np.asarray(ratio, dtype=float)
    b = ratio * b10
    c1 = drag_parameter(b, model.rho_day, r)
    c2 = drag_parameter(b, model.rho_night, r)
    ok = (c1 < 3.0) & (c2 < 3.0)
    fc = np.full(b.size, np.nan)
    mx = np.full(b.size, np.nan)
    if ok.any():
        res = simulate_batch(np.full(int(ok.sum()), psi1), c1[ok], c2[ok], params["orbits"],
                             math.radians(params["step_deg"]))
        fc[ok], mx[ok] = res.first_crossing_orbit, res.max_abs_theta
    lin_cross, lin_peak = linear_response(np.where(ok, c1, np.nan), np.where(ok, c2, np.nan), psi1,
                                          params["orbits"], samples=48)
    fl = floquet(np.where(ok, c1, np.nan), np.where(ok, c2, np.nan), psi1)
    lines = {"eq10_night": 1.0, "eq10_day": model.rho_night / model.rho_day if model.rho_day > 0 else math.inf,
             "c_3": 3.0 / (0.5 * max(model.rho_day, model.rho_night) * r * r) / b10}
    for turns in (0.5, 1.0, 1.5):
        lines[f"floquet_phase_{turns:g}"] = float(resonance_ballistic(model.rho_day, model.rho_night, r, psi1,
                                                                      turns)) / b10
    return {"b_eq10": b10, "ballistic": b, "crossing_orbit": fc, "max_abs_theta": mx, "linear_crossing": lin_cross,
            "linear_max_abs_theta": lin_peak, "unstable": fl.parametric_unstable & ok, "lines": lines, "model": model}


def intervals(x: np.ndarray, mask: np.ndarray, min_points: int = 1) -> list[list[float]]:
    """Runs of ``mask`` as [x_first, x_last] pairs (runs shorter than ``min_points`` dropped)."""
    m = np.concatenate([[0], np.asarray(mask, bool).astype(int), [0]])
    e = np.flatnonzero(np.diff(m))
    return [[float(x[a]), float(x[b - 1])] for a, b in zip(e[::2], e[1::2]) if b - a >= min_points]


CUT_RATIO_MAX = 1e6
"""Largest multiple of Eq. (10)'s C_D A/(m l) a cut scans (C_i ~ 1e6: far past any steady state already)."""


def cut_report(params: Mapping[str, Any], ratio_min: float, ratio_max: float, points: int
               ) -> tuple[np.ndarray, dict[str, Any], dict[str, Any]]:
    """:func:`cut_scan` over ``linspace(ratio_min, ratio_max, points)``: (ratio, scan, summary).

    The summary compares the simulation with the linear analysis: crossing intervals of each, the
    parametric-instability intervals, the share of steady-state points with the same crossing verdict
    and the error of the linear peak where neither crosses.
    """
    if not (math.isfinite(ratio_min) and math.isfinite(ratio_max) and 0.0 < ratio_min < ratio_max <= CUT_RATIO_MAX):
        raise ParameterError("ratio_min", f"need 0 < ratio_min < ratio_max <= {CUT_RATIO_MAX:g}, got {ratio_min:g}, "
                             f"{ratio_max:g}")
    points = _check_points(points)
    ratio = np.linspace(ratio_min, ratio_max, points)
    scan = cut_scan(params, ratio)
    hit = np.isfinite(scan["crossing_orbit"])
    lin_hit = np.isfinite(scan["linear_crossing"])
    steady = np.isfinite(scan["max_abs_theta"])  # C_i < 3
    quiet = ~hit & ~lin_hit & steady
    err = np.degrees(np.abs(scan["max_abs_theta"] - scan["linear_max_abs_theta"]))[quiet]
    rep = {"b_eq10": scan["b_eq10"], "lines_ratio": scan["lines"],
           "simulated_crossing_intervals": intervals(ratio, hit),
           "linear_crossing_intervals": intervals(ratio, lin_hit),
           "parametric_unstable_intervals": intervals(ratio, scan["unstable"]),
           "crossing_verdict_agreement": float(np.mean((hit == lin_hit)[steady])) if steady.any() else None,
           "steady_state_points": int(steady.sum()),
           "quiet_max_abs_theta_error_deg": ({"median": float(np.median(err)), "max": float(err.max())}
                                             if err.size else None)}
    return ratio, scan, rep


# --- resonance: Eq. (10) both ways ------------------------------------------------------------------------------

def resonance_report(params: Mapping[str, Any], order: int = 1) -> dict[str, Any]:
    """Eq. (10) both ways: the ballistic parameter that resonates here, and the altitude where this one does.

    ``p_night`` is None where C_night >= 3 (no steady state, so no libration frequency); the altitude is
    searched over :data:`RESONANCE_SEARCH_KM` (``resonance_search_km`` in the report) and is None when
    no altitude there resonates.
    """
    run = RunConfig.from_mapping(params)
    cfg = TetherConfig.from_params(run)
    model = make_model(run)
    rho = model.rho_night
    if rho <= 0:
        raise ParameterError("rho_night_kg_m3", "must be > 0 for a resonance condition (Eq. 10 divides by it)")
    req = float(required_ballistic(rho, cfg.earth_radius_m, cfg.altitude_m, order))
    if not (math.isfinite(req) and req > 0):
        raise ParameterError("rho_night_kg_m3", f"{rho:g} kg/m^3 is too large: Eq. (10)'s 2 sqrt(6)/[rho R^2] "
                             "underflows to 0")
    c2 = cfg.drag_parameter(rho)
    lo, hi = RESONANCE_SEARCH_KM
    rep: dict[str, Any] = {
        "order": order,
        "ballistic": cfg.ballistic,
        "required_ballistic": req,
        "ratio": cfg.ballistic / req,
        "rho_night_kg_m3": rho,
        "C_night": c2,
        "p_night": libration_frequency(c2) if c2 < 3 else None,
        "resonance_altitude_km": None,
        "resonance_search_km": [lo, hi],
        "density_model": model.name,
    }

    def rho_at(h_km: float) -> float:  # the night density at another altitude, as the sweep maps it
        return float(densities_at_altitude(params, h_km)[1])

    if model.name != "nrlmsis":
        # the paper implies no altitude law for its two levels: say which one is used
        rep["altitude_model"] = (f"exponential, scale height {DEFAULT_SCALE_HEIGHT_KM:g} km through rho_night at "
                                 f"{params['altitude_km']:g} km")
    rep["resonance_altitude_km"] = resonance_altitude_km(cfg.ballistic, rho_at, cfg.earth_radius_m, lo, hi)
    return rep
