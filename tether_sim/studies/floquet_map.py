"""The Floquet analysis (:mod:`tether_sim.studies.floquet`) and Eq. (10) against a simulated resonance map.

:func:`compare_with_map` says, in numbers, where the linear analysis and the simple condition agree with
the map of :class:`~tether_sim.studies.sweep_map.SweepResult`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from tether_sim.core.physics import drag_parameter
from tether_sim.studies.floquet import floquet, linear_response, resonance_ballistic
from tether_sim.studies.sweep_map import STATUS_CROSSED, STATUS_NO_STEADY_STATE, run_chunk

if TYPE_CHECKING:
    from tether_sim.studies.sweep_map import SweepResult

__all__ = ["compare_with_map"]


def _ratio_stats(b: np.ndarray, eq10: np.ndarray) -> dict[str, float] | None:
    """Median, min and max of ``b / eq10`` over the altitudes where both are finite."""
    q = b / eq10
    q = q[np.isfinite(q)]
    if not q.size:
        return None
    return {"median": float(np.median(q)), "min": float(q.min()), "max": float(q.max()), "altitudes": int(q.size)}


def _lowest(res: SweepResult, hit: np.ndarray, sim_ok: np.ndarray) -> np.ndarray:
    """Per altitude, the lowest ballistic parameter of the grid where ``hit`` holds (NaN: none)."""
    out = np.full(res.shape[0], np.nan)
    for i in range(res.shape[0]):
        j = np.flatnonzero(hit[i] & sim_ok[i])
        if j.size:
            out[i] = res.ballistic[j[0]]
    return out


def _tethers_on(res: SweepResult, b: np.ndarray, r: np.ndarray) -> dict[str, Any]:
    """Simulate the tether b(h) at every grid altitude: does the line predict a crossing?"""
    c1 = drag_parameter(b, res.rho_day, r)
    c2 = drag_parameter(b, res.rho_night, r)
    with np.errstate(invalid="ignore"):
        good = np.isfinite(b) & (c1 < 3.0) & (c2 < 3.0)
    out: dict[str, Any] = {"altitudes": int(b.size), "no_line": int(np.sum(~np.isfinite(b))),
                           "no_steady_state": int(np.sum(~good & np.isfinite(b))),
                           "crossed": 0, "no_crossing": 0, "median_crossing_orbit": None}
    if good.any():
        fc, _, _ = run_chunk(res.psi1[good], c1[good], c2[good], res.orbits, math.radians(res.params["step_deg"]), 0.0)
        out["crossed"] = int(np.sum(np.isfinite(fc)))
        out["no_crossing"] = int(np.sum(~np.isfinite(fc)))
        if np.isfinite(fc).any():
            out["median_crossing_orbit"] = float(np.nanmedian(fc))
    return out


def _ratios(res: SweepResult, r: np.ndarray, eq10: np.ndarray, b_floquet: np.ndarray, sim_hit: np.ndarray,
            lin_hit: np.ndarray, sim_ok: np.ndarray) -> dict[str, Any]:
    """Each line of the map as a ratio to Eq. (10) with the night density."""
    def fl_line(phase: float) -> np.ndarray:
        return resonance_ballistic(res.rho_day, res.rho_night, r, res.psi1, phase)

    return {
        "floquet_phase_2pi": _ratio_stats(b_floquet, eq10),
        "floquet_phase_pi": _ratio_stats(fl_line(0.5), eq10),
        "floquet_phase_3pi": _ratio_stats(fl_line(1.5), eq10),
        "eq10_day": _ratio_stats(res.resonance_ballistic(day=True), eq10),
        "c_max_3": _ratio_stats(3.0 / (0.5 * np.maximum(res.rho_day, res.rho_night) * r * r), eq10),
        "lowest_crossing_simulation": _ratio_stats(_lowest(res, sim_hit, sim_ok), eq10),
        "lowest_crossing_linear": _ratio_stats(_lowest(res, lin_hit, sim_ok), eq10),
    }


def compare_with_map(res: SweepResult) -> dict[str, Any]:
    """Where the linear analysis and the simple condition agree with the simulated map (numbers).

    * ``crossing_agreement``: fraction of simulated points where "the linearized motion reaches the
      horizontal within the run" (:func:`tether_sim.studies.floquet.linear_response`) equals the simulation's
      verdict, with the confusion counts.
    * per-altitude lines, as ratios to Eq. (10) with the night density (median, min, max over
      altitude): the Floquet resonance (phase per orbit = 2 pi), Eq. (10) with the day density, the
      C_i = 3 limit and the lowest ballistic parameter that crosses in the simulation and in the
      linear motion (the lower edge of the danger band).
    """
    psi1 = np.broadcast_to(res.psi1[:, None], res.shape)
    sim_ok = res.status != STATUS_NO_STEADY_STATE
    lin_cross, lin_peak = linear_response(res.c_day, res.c_night, psi1, res.orbits, samples=32)
    fl = floquet(res.c_day, res.c_night, psi1)
    sim_hit = res.status == STATUS_CROSSED
    lin_hit = np.isfinite(lin_cross)
    n = int(sim_ok.sum())
    both = int(np.sum(sim_hit & lin_hit & sim_ok))
    only_sim = int(np.sum(sim_hit & ~lin_hit & sim_ok))
    only_lin = int(np.sum(~sim_hit & lin_hit & sim_ok))
    r = (res.params["earth_radius_km"] + res.altitude_km) * 1e3
    eq10 = res.resonance_ballistic(day=False)
    b_floquet = resonance_ballistic(res.rho_day, res.rho_night, r, res.psi1)
    lag = (res.first_crossing_orbit - lin_cross)[sim_hit & lin_hit & sim_ok]
    dpk = np.degrees(np.abs(lin_peak - res.max_abs_theta))[sim_ok & ~sim_hit & ~lin_hit]
    return {
        "simulated_points": n,
        "crossing_agreement": (n - only_sim - only_lin) / n if n else None,
        "both_cross": both, "only_simulation_crosses": only_sim, "only_linear_crosses": only_lin,
        "crossing_orbit_sim_minus_linear": ({"median": float(np.median(lag)), "max": float(lag.max()),
                                             "min": float(lag.min())} if lag.size else None),
        "quiet_points_max_abs_theta_error_deg": ({"median": float(np.median(dpk)),
                                                  "p90": float(np.quantile(dpk, 0.9))} if dpk.size else None),
        "parametric_unstable_points": int(np.sum(fl.parametric_unstable & sim_ok)),
        "parametric_unstable_crossed": int(np.sum(fl.parametric_unstable & sim_ok & sim_hit)),
        "tethers_on_eq10_night": _tethers_on(res, eq10, r),
        "tethers_on_eq10_day": _tethers_on(res, res.resonance_ballistic(day=True), r),
        "tethers_on_floquet_phase_2pi": _tethers_on(res, b_floquet, r),
        "ratio_to_eq10_night": _ratios(res, r, eq10, b_floquet, sim_hit, lin_hit, sim_ok),
    }
