"""Resonance maps: the libration over a grid of altitude and ballistic parameter C_D A/(m l).

Every grid point is one run of Eq. (1) from the paper's initial condition
(Psi = -Psi1, theta = theta_01, theta' = 0) for ``orbits`` orbits, on the
compiled batch core (:func:`tether_sim.core.simulation.simulate_batch`).  The
points are cut into chunks that run in this process, in local worker
processes (``workers``) or on a dask.distributed cluster
(``dask_scheduler``); every point is independent, so the numbers do not
depend on how the grid is split.

Densities
---------
``nrlmsis``: NRLMSIS 2.1 at the subsolar (day) and antisolar (night) point
at every grid altitude, for the given F10.7, F10.7a, Ap and epoch.

``two_level`` / ``smooth``: the scenario's rho_day and rho_night hold at its
``altitude_km`` and both scale with altitude as ``exp(-(h - h0) / H)``
(``scale_height_km`` H, default 22 km, the NRLMSIS scale height near 160 km
and the same altitude model as ``tether-sim resonance``); so the day/night
ratio is the scenario's at every altitude.  ``scale_height_km = 0`` keeps
the two densities constant at every altitude instead.
"""

from __future__ import annotations

import json
import math
import os
import stat
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from tether_sim.core.density import (
    DEFAULT_SCALE_HEIGHT_KM,
    check_scale_height,
    check_transition_width,
    densities_at_altitude,
)
from tether_sim.core.physics import drag_parameter, libration_frequency, required_ballistic, shadow_angles
from tether_sim.errors import clip
from tether_sim.config.schema import validate
from tether_sim.errors import ParameterError
from tether_sim.core.simulation import simulate_batch

__all__ = ["SweepSpec", "SweepResult", "grid_densities", "run_sweep", "run_chunk", "check_memory", "check_workers",
           "STATUS_NO_CROSSING", "STATUS_CROSSED", "STATUS_NO_STEADY_STATE", "DEFAULT_SCALE_HEIGHT_KM",
           "MAX_ALTITUDE_KM", "BALLISTIC_RANGE", "MAX_POINTS"]

STATUS_NO_CROSSING = 0
STATUS_CROSSED = 1
STATUS_NO_STEADY_STATE = 2  # C_day or C_night >= 3: drag beats the gravity gradient, nothing to simulate
# Bytes held per grid point: ~16 float64 result/input columns plus the CSV/plot copies.
BYTES_PER_POINT = 400
MAX_POINTS = 50_000_000  # beyond this a map is neither plottable nor a CSV anyone reads
MAX_ALTITUDE_KM = 1000.0  # NRLMSIS and the free-molecular drag of Eq. (2)
# C_D A/(m l), m^2/(kg m): below, drag is nil at any altitude; above, C_i >> 3 even at 1000 km; both ends
# keep the log axis of the map finite.
BALLISTIC_RANGE = (1e-12, 1e6)


@dataclass(frozen=True)
class SweepSpec:
    """What to map: the grid, the atmosphere and the run length.

    Parameters
    ----------
    altitude_km : ndarray
        Grid altitudes, km (1-D, ascending).
    ballistic : ndarray
        Grid values of C_D A/(m l), m^2/(kg m) (1-D, ascending).
    params : mapping
        Schema values (density model and its inputs, Earth radius, orbits, step_deg).
    scale_height_km : float
        Altitude scaling of the two-level densities (see the module docstring); 0 = constant.
    """

    altitude_km: np.ndarray
    ballistic: np.ndarray
    params: Mapping[str, Any]
    scale_height_km: float = DEFAULT_SCALE_HEIGHT_KM

    @classmethod
    def from_ranges(cls, params: Mapping[str, Any], altitude_km: tuple[float, float, int],
                    ballistic: tuple[float, float, int], scale_height_km: float = DEFAULT_SCALE_HEIGHT_KM
                    ) -> "SweepSpec":
        """Linear altitude grid and log-spaced ballistic grid from (min, max, points); checks every input."""
        h_lo, h_hi, nh = altitude_km
        b_lo, b_hi, nb = ballistic
        _check_range("altitude_km", "altitude_points", h_lo, h_hi, nh, minimum=0.0, maximum=MAX_ALTITUDE_KM,
                     unit="km")
        _check_range("ballistic", "ballistic_points", b_lo, b_hi, nb, minimum=BALLISTIC_RANGE[0],
                     maximum=BALLISTIC_RANGE[1], unit="m^2/(kg m)")
        scale_height_km = check_scale_height(scale_height_km)
        check_memory(nh, nb)
        p = validate(params)
        return cls(np.linspace(h_lo, h_hi, nh), np.geomspace(b_lo, b_hi, nb), p, scale_height_km)

    @property
    def shape(self) -> tuple[int, int]:
        """(altitude points, ballistic points)."""
        return (self.altitude_km.size, self.ballistic.size)


def _check_range(name: str, points_name: str, lo: float, hi: float, n: int, *, minimum: float, maximum: float,
                 unit: str) -> None:
    """``NAME_min``/``NAME_max``/``POINTS_NAME``: finite, in [minimum, maximum], a non-empty range."""
    for which, v in (("min", lo), ("max", hi)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ParameterError(f"{name}_{which}", f"must be a finite number, got {v!r}")
        if not minimum <= v <= maximum:
            raise ParameterError(f"{name}_{which}", f"must be in [{minimum:g}, {maximum:g}] {unit}, got {v:g}")
    if isinstance(n, bool) or not isinstance(n, (int, float)) or not math.isfinite(n) or int(n) != n or n < 1:
        raise ParameterError(points_name, f"must be a whole number >= 1, got {n!r}")
    if hi < lo:
        raise ParameterError(f"{name}_min", f"empty range: min {lo:g} > max {hi:g} {unit}")
    if n > 1 and hi == lo:
        raise ParameterError(f"{name}_max", f"empty range: min = max = {lo:g} {unit} with {n} points "
                             f"(use {points_name} 1 or widen the range)")


def _available_memory_bytes() -> int:
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # not POSIX: assume a modest machine
        return 4 << 30


def check_memory(n_altitude: int, n_ballistic: int) -> None:
    """Refuse a grid whose results would not fit in half the free memory (before any work)."""
    n = int(n_altitude) * int(n_ballistic)
    need = n * BYTES_PER_POINT
    free = _available_memory_bytes()
    if n > MAX_POINTS or need > free // 2:
        limit = min(MAX_POINTS * BYTES_PER_POINT, free // 2) / 2**30
        raise ParameterError("altitude_points", f"grid of {n_altitude} x {n_ballistic} = {n:.3g} points is too "
                             f"large: needs ~{need / 2**30:.3g} GiB, limit {limit:.3g} GiB (at most "
                             f"{MAX_POINTS:.0e} points and half the free memory); use fewer points")


def check_workers(workers: int, chunk_points: int | None = None) -> int:
    """``workers`` (>= 1) capped at the CPU count: more processes than cores only cost memory."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError("workers", f"must be a whole number >= 1, got {workers!r}")
    if chunk_points is not None and (isinstance(chunk_points, bool) or not isinstance(chunk_points, int)
                                     or chunk_points < 1):
        raise ParameterError("chunk_points", f"must be a whole number >= 1, got {chunk_points!r}")
    return min(workers, os.cpu_count() or 1)


def grid_densities(spec: SweepSpec) -> tuple[np.ndarray, np.ndarray]:
    """(rho_day, rho_night) at every grid altitude, kg/m^3."""
    return densities_at_altitude(spec.params, spec.altitude_km, spec.scale_height_km)


def run_chunk(psi1: np.ndarray, c_day: np.ndarray, c_night: np.ndarray, orbits: float, step_rad: float,
              width_rad: float, threads: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """One chunk of points on the batch core: (first_crossing_orbit, max_abs_theta) (module level: picklable).

    ``threads`` only where one chunk runs at a time in this process (worker
    processes and dask threads already fill the cores).
    """
    r = simulate_batch(psi1, c_day, c_night, orbits, step_rad, width_rad=width_rad, threads=threads)
    return r.first_crossing_orbit, r.max_abs_theta


@dataclass
class SweepResult:
    """The map: 1-D grid axes and 2-D (altitude x ballistic) fields."""

    altitude_km: np.ndarray
    ballistic: np.ndarray
    rho_day: np.ndarray
    rho_night: np.ndarray
    psi1: np.ndarray
    c_day: np.ndarray
    c_night: np.ndarray
    first_crossing_orbit: np.ndarray
    """Orbits from the start to the first horizontal crossing; NaN: none in the run or no steady state."""
    max_abs_theta: np.ndarray
    """Largest |theta| over the run, rad (NaN where there is no steady state)."""
    status: np.ndarray
    orbits: float
    params: dict[str, Any] = field(default_factory=dict)
    scale_height_km: float = DEFAULT_SCALE_HEIGHT_KM

    @property
    def shape(self) -> tuple[int, int]:
        return self.c_day.shape

    @property
    def orbits_to_crossing(self) -> np.ndarray:
        """First-crossing orbit capped at the run length (NaN only where there is no steady state)."""
        out = np.where(np.isnan(self.first_crossing_orbit), self.orbits, self.first_crossing_orbit)
        return np.where(self.status == STATUS_NO_STEADY_STATE, np.nan, out)

    def resonance_ballistic(self, day: bool = False) -> np.ndarray:
        """Eq. (10), n = 1, at every grid altitude: 2 sqrt(6) / (rho_i R^2)."""
        r_e = self.params["earth_radius_km"] * 1e3
        rho = self.rho_day if day else self.rho_night
        safe = np.where(rho > 0, rho, 1.0)  # a zero density never resonates: NaN, not a division by zero
        return np.where(rho > 0, required_ballistic(safe, r_e, self.altitude_km * 1e3, 1), np.nan)

    def table(self) -> tuple[list[str], np.ndarray]:
        """Column names and one row per grid point (altitude-major)."""
        nh, nb = self.shape
        hh = np.repeat(self.altitude_km, nb)
        bb = np.tile(self.ballistic, nh)
        p1 = np.asarray(libration_frequency(self.c_day))
        p2 = np.asarray(libration_frequency(self.c_night))
        cols = {
            "altitude_km": hh,
            "ballistic_m2_kg_m": bb,
            "rho_day_kg_m3": np.repeat(self.rho_day, nb),
            "rho_night_kg_m3": np.repeat(self.rho_night, nb),
            "psi1_rad": np.repeat(self.psi1, nb),
            "C_day": self.c_day.ravel(),
            "C_night": self.c_night.ravel(),
            "p_day": p1.ravel(),
            "p_night": p2.ravel(),
            "first_crossing_orbit": self.first_crossing_orbit.ravel(),
            "orbits_to_crossing_capped": self.orbits_to_crossing.ravel(),
            "max_abs_theta_deg": np.degrees(self.max_abs_theta).ravel(),
            "status": self.status.ravel().astype(float),
        }
        return list(cols), np.column_stack(list(cols.values()))

    def write_csv(self, path: str | Path) -> Path:
        """Every point as CSV (status: 0 no crossing, 1 crossed, 2 no steady state; NaN: not applicable)."""
        names, data = self.table()
        path = Path(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            with open(path, "w", encoding="utf-8") as f:  # exactly this path (a device, a pipe: as given)
                np.savetxt(f, data, delimiter=",", fmt="%.10g", header=",".join(names), comments="")
        except OSError as exc:
            raise ParameterError("csv_path", f"cannot write {path}: {exc.strerror or exc}") from None
        return path

    def write_npz(self, path: str | Path) -> Path:
        """Grid axes and 2-D fields as a compressed NPZ, written to ``path`` as given (no ``.npz`` added)."""
        path = Path(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            with open(path, "wb") as f:
                    np.savez_compressed(f, altitude_km=self.altitude_km, ballistic=self.ballistic,
                                    rho_day=self.rho_day, rho_night=self.rho_night, psi1=self.psi1,
                                    c_day=self.c_day, c_night=self.c_night,
                                    first_crossing_orbit=self.first_crossing_orbit,
                                    max_abs_theta=self.max_abs_theta, status=self.status, orbits=self.orbits,
                                    scale_height_km=self.scale_height_km, params_json=json.dumps(self.params))
        except OSError as exc:
            raise ParameterError("npz_path", f"cannot write {path}: {exc.strerror or exc}") from None
        return path

    def floquet_comparison(self) -> dict[str, Any]:
        """Where the linear analysis and the simple condition agree with the simulated map (numbers).

        * ``crossing_agreement``: fraction of simulated points where "the linearized motion reaches the
          horizontal within the run" (:func:`tether_sim.studies.floquet.linear_response`) equals the simulation's
          verdict, with the confusion counts.
        * per-altitude lines, as ratios to Eq. (10) with the night density (median, min, max over
          altitude): the Floquet resonance (phase per orbit = 2 pi), Eq. (10) with the day density, the
          C_i = 3 limit and the lowest ballistic parameter that crosses in the simulation and in the
          linear motion (the lower edge of the danger band).
        """
        from tether_sim.studies.floquet import floquet, linear_response, resonance_ballistic

        psi1 = np.broadcast_to(self.psi1[:, None], self.shape)
        sim_ok = self.status != STATUS_NO_STEADY_STATE
        lin_cross, lin_peak = linear_response(self.c_day, self.c_night, psi1, self.orbits, samples=32)
        fl = floquet(self.c_day, self.c_night, psi1)
        sim_hit = self.status == STATUS_CROSSED
        lin_hit = np.isfinite(lin_cross)
        n = int(sim_ok.sum())
        both = int(np.sum(sim_hit & lin_hit & sim_ok))
        only_sim = int(np.sum(sim_hit & ~lin_hit & sim_ok))
        only_lin = int(np.sum(~sim_hit & lin_hit & sim_ok))
        r = (self.params["earth_radius_km"] + self.altitude_km) * 1e3
        eq10 = self.resonance_ballistic(day=False)

        def ratio_stats(b: np.ndarray) -> dict[str, float] | None:
            q = b / eq10
            q = q[np.isfinite(q)]
            if not q.size:
                return None
            return {"median": float(np.median(q)), "min": float(q.min()), "max": float(q.max()),
                    "altitudes": int(q.size)}

        def lowest(hit: np.ndarray) -> np.ndarray:
            out = np.full(self.shape[0], np.nan)
            for i in range(self.shape[0]):
                j = np.flatnonzero(hit[i] & sim_ok[i])
                if j.size:
                    out[i] = self.ballistic[j[0]]
            return out

        def tethers_on(b: np.ndarray) -> dict[str, Any]:
            """Simulate the tether b(h) at every grid altitude: does the line predict a crossing?"""
            c1 = drag_parameter(b, self.rho_day, r)
            c2 = drag_parameter(b, self.rho_night, r)
            with np.errstate(invalid="ignore"):
                good = np.isfinite(b) & (c1 < 3.0) & (c2 < 3.0)
            out: dict[str, Any] = {"altitudes": int(b.size), "no_line": int(np.sum(~np.isfinite(b))),
                                   "no_steady_state": int(np.sum(~good & np.isfinite(b))),
                                   "crossed": 0, "no_crossing": 0, "median_crossing_orbit": None}
            if good.any():
                fc, _ = run_chunk(self.psi1[good], c1[good], c2[good], self.orbits,
                                  math.radians(self.params["step_deg"]), 0.0)
                out["crossed"] = int(np.sum(np.isfinite(fc)))
                out["no_crossing"] = int(np.sum(~np.isfinite(fc)))
                if np.isfinite(fc).any():
                    out["median_crossing_orbit"] = float(np.nanmedian(fc))
            return out

        b_floquet = resonance_ballistic(self.rho_day, self.rho_night, r, self.psi1)
        both_cross = sim_hit & lin_hit & sim_ok
        lag = (self.first_crossing_orbit - lin_cross)[both_cross]
        quiet = sim_ok & ~sim_hit & ~lin_hit
        dpk = np.degrees(np.abs(lin_peak - self.max_abs_theta))[quiet]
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
            "tethers_on_eq10_night": tethers_on(eq10),
            "tethers_on_eq10_day": tethers_on(self.resonance_ballistic(day=True)),
            "tethers_on_floquet_phase_2pi": tethers_on(b_floquet),
            "ratio_to_eq10_night": {
                "floquet_phase_2pi": ratio_stats(b_floquet),
                "floquet_phase_pi": ratio_stats(resonance_ballistic(self.rho_day, self.rho_night, r, self.psi1, 0.5)),
                "floquet_phase_3pi": ratio_stats(resonance_ballistic(self.rho_day, self.rho_night, r, self.psi1,
                                                                     1.5)),
                "eq10_day": ratio_stats(self.resonance_ballistic(day=True)),
                "c_max_3": ratio_stats(3.0 / (0.5 * np.maximum(self.rho_day, self.rho_night) * r * r)),
                "lowest_crossing_simulation": ratio_stats(lowest(sim_hit)),
                "lowest_crossing_linear": ratio_stats(lowest(lin_hit)),
            },
        }

    @classmethod
    def read_npz(cls, path: str | Path) -> "SweepResult":
        """A map written by :meth:`write_npz` (for re-plotting without re-running).

        Everything is checked before use: a file that is not a complete, consistent map (truncated,
        corrupt, a missing or extra-large member, wrong shapes or types, values a map cannot hold) is a
        ParameterError naming ``npz_path``, never another exception.
        """
        def bad(why: str) -> ParameterError:
            return ParameterError("npz_path", f"cannot read a sweep map from {clip(str(path))}: {clip(why)}")

        try:
            if not stat.S_ISREG(os.stat(path).st_mode):
                raise bad("not a regular file")
            z = np.load(path, allow_pickle=False)
            if not isinstance(z, np.lib.npyio.NpzFile) or z.zip is None:
                raise bad("not an NPZ archive (a single .npy array)")
            with z:
                members = {i.filename: i.file_size for i in z.zip.infolist()}
                total = sum(members.values())
                limit = min(MAX_POINTS * 16 * 8, _available_memory_bytes() // 2)
                if total > limit:
                    raise bad(f"its arrays would take {total / 2**30:.3g} GiB (limit {limit / 2**30:.3g} GiB)")
                missing = [k for k in _NPZ_FIELDS + _NPZ_SCALARS if f"{k}.npy" not in members]
                if missing:
                    raise bad(f"missing {', '.join(missing)}")
                arrays = {k: z[k] for k in _NPZ_FIELDS + _NPZ_SCALARS}
        except ParameterError:
            raise
        except (OSError, EOFError, ValueError, KeyError, IndexError, TypeError, zipfile.BadZipFile, zlib.error,
                NotImplementedError, RuntimeError, MemoryError, OverflowError) as exc:
            raise bad(f"{type(exc).__name__}: {exc}") from None
        return cls._from_arrays(arrays, bad)

    @classmethod
    def _from_arrays(cls, a: dict[str, np.ndarray], bad: Any) -> "SweepResult":
        """Check the shapes, types and values of a loaded map (see :meth:`read_npz`)."""
        def real(name: str, ndim: int) -> np.ndarray:
            v = a[name]
            if v.ndim != ndim or v.dtype.kind not in "fiu":
                raise bad(f"{name} must be a {ndim}-D array of numbers, got {v.ndim}-D {v.dtype}")
            return np.asarray(v, dtype=float)

        h, b = real("altitude_km", 1), real("ballistic", 1)
        n, m = h.size, b.size
        if n < 1 or m < 1 or n * m > MAX_POINTS:
            raise bad(f"grid of {n} x {m} points (need 1 .. {MAX_POINTS:.0e} points)")
        if not (np.all(np.isfinite(h)) and np.all(np.diff(h) >= 0) and 0 <= h[0] and h[-1] <= MAX_ALTITUDE_KM):
            raise bad(f"altitude_km must ascend within [0, {MAX_ALTITUDE_KM:g}] km")
        if not (np.all(np.isfinite(b)) and np.all(np.diff(b) >= 0) and BALLISTIC_RANGE[0] <= b[0]
                and b[-1] <= BALLISTIC_RANGE[1]):
            raise bad(f"ballistic must ascend within [{BALLISTIC_RANGE[0]:g}, {BALLISTIC_RANGE[1]:g}]")
        out: dict[str, Any] = {"altitude_km": h, "ballistic": b}
        for name in ("rho_day", "rho_night", "psi1"):
            v = real(name, 1)
            if v.shape != (n,) or not np.all(np.isfinite(v)) or np.any(v < 0):
                raise bad(f"{name} must hold {n} finite values >= 0")
            out[name] = v
        if np.any(out["psi1"] <= 0) or np.any(out["psi1"] >= math.pi):
            raise bad("psi1 must be in (0, pi) rad")
        for name in ("c_day", "c_night", "first_crossing_orbit", "max_abs_theta"):
            v = real(name, 2)
            if v.shape != (n, m):
                raise bad(f"{name} must have the grid's shape ({n}, {m}), got {v.shape}")
            out[name] = v
        if not all(np.all(np.isfinite(out[k]) & (out[k] >= 0)) for k in ("c_day", "c_night")):
            raise bad("c_day and c_night must be finite and >= 0")
        st = a["status"]
        if st.shape != (n, m) or st.dtype.kind not in "iu" or not np.all(np.isin(st, _STATUSES)):
            raise bad(f"status must be ({n}, {m}) integers in {{0, 1, 2}}")
        orbits = a["orbits"]
        if orbits.shape != () or orbits.dtype.kind not in "fiu" or not 0 < float(orbits) <= 1e5:
            raise bad("orbits must be one number in (0, 1e5]")
        fc = out["first_crossing_orbit"]
        crossed = st == STATUS_CROSSED
        if not np.array_equal(np.isfinite(fc), crossed) or np.any(fc[crossed] < 0) or np.any(
                fc[crossed] > float(orbits)):
            raise bad("first_crossing_orbit must be finite in [0, orbits] exactly where status is 1 (crossed)")
        sh = a["scale_height_km"]
        if sh.shape != () or sh.dtype.kind not in "fiu" or not (math.isfinite(float(sh)) and float(sh) >= 0):
            raise bad("scale_height_km must be one number >= 0")
        pj = a["params_json"]
        if pj.shape != () or pj.dtype.kind != "U":
            raise bad("params_json must be one string")
        try:
            params = json.loads(str(pj))
        except ValueError as exc:
            raise bad(f"params_json is not JSON: {exc}") from None
        if not isinstance(params, dict):
            raise bad("params_json must be a JSON object of schema parameters")
        params = {k: (math.nan if v is None else v) for k, v in params.items()}  # NaN was written as null
        try:
            params = validate(params)
        except ParameterError as exc:
            raise bad(f"params_json: {exc}") from None
        return cls(**out, status=st.astype(np.int8), orbits=float(orbits), params=params,
                   scale_height_km=float(sh))

    def summary(self) -> dict[str, Any]:
        """Counts, the fastest crossing and the Eq. (10) range, for --json."""
        st = self.status
        fc = self.first_crossing_orbit
        out: dict[str, Any] = {
            "grid": {"altitude_km": [float(self.altitude_km[0]), float(self.altitude_km[-1]), int(self.shape[0])],
                     "ballistic": [float(self.ballistic[0]), float(self.ballistic[-1]), int(self.shape[1])]},
            "density_model": self.params.get("density_model"),
            "orbits": self.orbits,
            "step_deg": self.params.get("step_deg"),
            "points": int(st.size),
            "crossed": int(np.sum(st == STATUS_CROSSED)),
            "no_crossing": int(np.sum(st == STATUS_NO_CROSSING)),
            "no_steady_state": int(np.sum(st == STATUS_NO_STEADY_STATE)),
            "fastest_crossing": None,
        }
        if self.params.get("density_model") != "nrlmsis":
            out["scale_height_km"] = self.scale_height_km
        if np.any(st == STATUS_CROSSED):
            i, j = np.unravel_index(np.nanargmin(fc), fc.shape)
            out["fastest_crossing"] = {"orbit": float(fc[i, j]), "altitude_km": float(self.altitude_km[i]),
                                       "ballistic": float(self.ballistic[j])}
        b_res = self.resonance_ballistic()
        out["eq10_night_ballistic"] = {"at_min_altitude": float(b_res[0]), "at_max_altitude": float(b_res[-1])}
        return out


_NPZ_FIELDS = ("altitude_km", "ballistic", "rho_day", "rho_night", "psi1", "c_day", "c_night",
               "first_crossing_orbit", "max_abs_theta", "status")
_NPZ_SCALARS = ("orbits", "params_json", "scale_height_km")
_STATUSES = (STATUS_NO_CROSSING, STATUS_CROSSED, STATUS_NO_STEADY_STATE)


def _chunks(n: int, chunk: int) -> list[slice]:
    return [slice(a, min(a + chunk, n)) for a in range(0, n, chunk)]


def _progress(total: int, enabled: bool | None) -> Any:
    """A tqdm bar on a terminal (stderr), else a no-op with the same update()/close()."""
    import sys

    if enabled is None:
        enabled = sys.stderr.isatty()
    if enabled:
        from tqdm import tqdm

        return tqdm(total=total, unit="pt", desc="sweep", file=sys.stderr, smoothing=0.1)

    class _Null:
        def update(self, _n: int) -> None:
            pass

        def close(self) -> None:
            pass

    return _Null()


# One chunk's arguments to run_chunk: psi1, c_day, c_night (arrays), orbits, step_rad, width_rad.
ChunkTask = tuple[np.ndarray, np.ndarray, np.ndarray, float, float, float]


def _execute(tasks: Sequence[ChunkTask], sizes: Sequence[int], workers: int, dask_scheduler: str | Any | None,
             bar: Any, dask_timeout_s: float = 10.0) -> list[tuple[np.ndarray, np.ndarray]]:
    """Run ``run_chunk(*task)`` for every task: here, on local processes or on a dask cluster."""
    results: list[Any] = [None] * len(tasks)
    if dask_scheduler is not None:
        try:
            from distributed import Client, as_completed
        except ImportError:  # pragma: no cover - dask is a declared dependency
            raise ParameterError("dask_scheduler", "needs dask[distributed] installed") from None
        if isinstance(dask_scheduler, Client):
            client, own = dask_scheduler, False
        else:
            try:
                client, own = Client(dask_scheduler, timeout=f"{dask_timeout_s}s"), True
            except (OSError, TimeoutError, ValueError) as exc:
                raise ParameterError("dask_scheduler", f"cannot connect to {clip(repr(dask_scheduler))}: "
                                     f"{clip(str(exc))}") from None
        try:
            futures = [client.submit(run_chunk, *t, pure=False) for t in tasks]
            index = {f.key: i for i, f in enumerate(futures)}
            for fut in as_completed(futures):
                i = index[fut.key]
                results[i] = fut.result()
                bar.update(sizes[i])
        finally:
            if own:
                client.close()
        return results
    if workers > 1 and len(tasks) > 1:
        from concurrent.futures import ProcessPoolExecutor, as_completed as cf_completed

        with ProcessPoolExecutor(max_workers=min(workers, len(tasks))) as pool:
            futs = {pool.submit(run_chunk, *t): i for i, t in enumerate(tasks)}
            for fut in cf_completed(futs):
                i = futs[fut]
                results[i] = fut.result()
                bar.update(sizes[i])
        return results
    for i, t in enumerate(tasks):
        results[i] = run_chunk(*t, threads=True)
        bar.update(sizes[i])
    return results


def run_sweep(spec: SweepSpec, *, workers: int = 1, dask_scheduler: str | Any | None = None,
              chunk_points: int | None = None, progress: bool | None = None,
              dask_timeout_s: float = 10.0) -> SweepResult:
    """Simulate every grid point of ``spec``.

    Parameters
    ----------
    spec : SweepSpec
        The grid, the atmosphere and the run (``params['orbits']``, ``params['step_deg']``).
    workers : int
        Local worker processes (1: run in this process).
    dask_scheduler : str or distributed.Client, optional
        Address of a running dask.distributed scheduler (or a Client) to run the chunks on.
    chunk_points : int, optional
        Points per chunk (default: about 8 chunks per worker, 256 to 20000 points each).
    progress : bool, optional
        Show a tqdm bar; default: when stderr is a terminal.
    dask_timeout_s : float
        How long to try to reach ``dask_scheduler`` before giving up (ParameterError).
    """
    workers = check_workers(workers, chunk_points)
    p = spec.params
    r_e = p["earth_radius_km"] * 1e3
    radius = r_e + spec.altitude_km * 1e3
    psi1, psi2 = shadow_angles(r_e, radius)
    psi1 = np.atleast_1d(psi1)
    psi2 = np.atleast_1d(psi2)
    width = math.radians(p["transition_width_deg"]) if p["density_model"] == "smooth" else 0.0
    if width > 0:
        check_transition_width(width, psi1, "on every orbit of the grid")
    rho_day, rho_night = grid_densities(spec)
    b = spec.ballistic[None, :]
    c_day = drag_parameter(b, rho_day[:, None], radius[:, None])
    c_night = drag_parameter(b, rho_night[:, None], radius[:, None])
    shape = c_day.shape
    psi1_grid = np.broadcast_to(psi1[:, None], shape)
    ok = (c_day < 3.0) & (c_night < 3.0)
    idx = np.flatnonzero(ok.ravel())
    n = idx.size
    if chunk_points is None:
        slots = max(1, workers) * 8 if dask_scheduler is None or workers > 1 else 32
        chunk_points = int(min(max(math.ceil(n / slots), 256), 20000))
    slices = _chunks(n, max(1, int(chunk_points)))
    orbits = float(p["orbits"])
    step = math.radians(p["step_deg"])
    flat = [a.ravel()[idx] for a in (psi1_grid, c_day, c_night)]
    tasks = [(flat[0][s].copy(), flat[1][s].copy(), flat[2][s].copy(), orbits, step, width) for s in slices]
    sizes = [s.stop - s.start for s in slices]
    bar = _progress(n, progress)
    try:
        parts = _execute(tasks, sizes, int(workers), dask_scheduler, bar, dask_timeout_s)
    finally:
        bar.close()
    first = np.full(shape[0] * shape[1], np.nan)
    mx = np.full(shape[0] * shape[1], np.nan)
    for s, (f, m) in zip(slices, parts):
        first[idx[s]] = f
        mx[idx[s]] = m
    first = first.reshape(shape)
    mx = mx.reshape(shape)
    status = np.where(~ok, STATUS_NO_STEADY_STATE, np.where(np.isnan(first), STATUS_NO_CROSSING, STATUS_CROSSED))
    return SweepResult(spec.altitude_km.copy(), spec.ballistic.copy(), rho_day, rho_night, psi1, c_day, c_night,
                       first, mx, status.astype(np.int8), orbits, dict(p), spec.scale_height_km)
