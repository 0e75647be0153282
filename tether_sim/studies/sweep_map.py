"""The resonance map as data: :class:`SweepResult` (grid axes and 2-D fields), its CSV and NPZ files.

A map is made by :func:`tether_sim.studies.sweep.run_sweep`; :meth:`SweepResult.read_npz` reads one back
for re-plotting and checks every field before use.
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
from typing import Any

import numpy as np

from tether_sim.config.schema import validate
from tether_sim.core.density import DEFAULT_SCALE_HEIGHT_KM
from tether_sim.core.physics import libration_frequency, required_ballistic
from tether_sim.errors import ParameterError, clip

__all__ = ["SweepResult", "run_chunk", "STATUS_NO_CROSSING", "STATUS_CROSSED", "STATUS_NO_STEADY_STATE",
           "MAX_ALTITUDE_KM", "BALLISTIC_RANGE", "MAX_POINTS", "BYTES_PER_POINT", "available_memory_bytes"]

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


def available_memory_bytes() -> int:
    """Free physical memory, bytes (4 GiB where the system cannot say)."""
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # not POSIX: assume a modest machine
        return 4 << 30


def run_chunk(psi1: np.ndarray, c_day: np.ndarray, c_night: np.ndarray, orbits: float, step_rad: float,
              width_rad: float, threads: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One chunk of points on the batch core: (first_crossing_orbit, max_abs_theta, slack_orbit) (module level:
    picklable).  A point whose tether goes slack ends there (:func:`~tether_sim.core.batch.simulate_batch`).

    ``threads`` only where one chunk runs at a time in this process (worker
    processes and dask threads already fill the cores).
    """
    from tether_sim.core.batch import simulate_batch  # the compiled kernels: not needed to check a grid

    r = simulate_batch(psi1, c_day, c_night, orbits, step_rad, width_rad=width_rad, threads=threads)
    return r.first_crossing_orbit, r.max_abs_theta, r.slack_orbit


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
    """Orbits from the start to the first horizontal crossing; NaN: none in the run (before a slack event) or no
    steady state."""
    max_abs_theta: np.ndarray
    """Largest |theta| over the run (up to a slack event), rad (NaN where there is no steady state)."""
    status: np.ndarray
    orbits: float
    params: dict[str, Any] = field(default_factory=dict)
    scale_height_km: float = DEFAULT_SCALE_HEIGHT_KM
    slack_orbit: np.ndarray | None = None
    """Orbits from the start to the slack event (tension 0: the point's run ends there); NaN: taut throughout or
    no steady state.  None given: NaN everywhere (a map made without it)."""

    def __post_init__(self) -> None:
        if self.slack_orbit is None:
            self.slack_orbit = np.full(self.c_day.shape, np.nan)

    @property
    def slack(self) -> np.ndarray:
        """True at the points whose tether went slack (their crossings and max |theta| end there)."""
        out: np.ndarray = np.isfinite(np.asarray(self.slack_orbit))
        return out

    @property
    def shape(self) -> tuple[int, int]:
        """(altitudes, ballistic parameters) of the map."""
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
            "slack_orbit": np.asarray(self.slack_orbit).ravel(),
        }
        return list(cols), np.column_stack(list(cols.values()))

    def write_csv(self, path: str | Path) -> Path:
        """Every point as CSV (status: 0 no crossing, 1 crossed, 2 no steady state; slack_orbit: the slack event,
        NaN: taut; NaN: not applicable)."""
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
                                    slack_orbit=np.asarray(self.slack_orbit),
                                    scale_height_km=self.scale_height_km, params_json=json.dumps(self.params))
        except OSError as exc:
            raise ParameterError("npz_path", f"cannot write {path}: {exc.strerror or exc}") from None
        return path

    def floquet_comparison(self) -> dict[str, Any]:
        """Where the linear analysis and Eq. (10) agree with this simulated map: see
        :func:`tether_sim.studies.floquet_map.compare_with_map`."""
        from tether_sim.studies.floquet_map import compare_with_map

        return compare_with_map(self)

    @classmethod
    def read_npz(cls, path: str | Path) -> SweepResult:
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
                limit = min(MAX_POINTS * 16 * 8, available_memory_bytes() // 2)
                if total > limit:
                    raise bad(f"its arrays would take {total / 2**30:.3g} GiB (limit {limit / 2**30:.3g} GiB)")
                missing = [k for k in _NPZ_FIELDS + _NPZ_SCALARS if f"{k}.npy" not in members]
                if missing:
                    raise bad(f"missing {', '.join(missing)}")
                arrays = {k: z[k] for k in _NPZ_FIELDS + _NPZ_SCALARS + _NPZ_OPTIONAL if f"{k}.npy" in members}
        except ParameterError:
            raise
        except (OSError, EOFError, ValueError, KeyError, IndexError, TypeError, zipfile.BadZipFile, zlib.error,
                NotImplementedError, RuntimeError, MemoryError, OverflowError) as exc:
            raise bad(f"{type(exc).__name__}: {exc}") from None
        return cls._from_arrays(arrays, bad)

    @classmethod
    def _from_arrays(cls, a: dict[str, np.ndarray], bad: Any) -> SweepResult:
        """Check the shapes, types and values of a loaded map (see :meth:`read_npz`)."""
        out = _checked_fields(a, bad)
        st = a["status"]
        n, m = out["c_day"].shape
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
        slack = None
        if "slack_orbit" in a:
            slack = _real(a, bad, "slack_orbit", 2)
            if slack.shape != (n, m) or not np.all(np.isnan(slack) | ((slack >= 0) & (slack <= float(orbits)))):
                raise bad(f"slack_orbit must be ({n}, {m}) values in [0, orbits] or NaN")
        return cls(**out, status=st.astype(np.int8), orbits=float(orbits), params=_checked_params(a, bad),
                   scale_height_km=float(sh), slack_orbit=slack)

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
            "slack": int(np.sum(self.slack)),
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
_NPZ_OPTIONAL = ("slack_orbit",)
_STATUSES = (STATUS_NO_CROSSING, STATUS_CROSSED, STATUS_NO_STEADY_STATE)


def _real(a: dict[str, np.ndarray], bad: Any, name: str, ndim: int) -> np.ndarray:
    """Field ``name`` of a loaded map as floats, if it is a ``ndim``-D array of numbers."""
    v = a[name]
    if v.ndim != ndim or v.dtype.kind not in "fiu":
        raise bad(f"{name} must be a {ndim}-D array of numbers, got {v.ndim}-D {v.dtype}")
    return np.asarray(v, dtype=float)


def _checked_fields(a: dict[str, np.ndarray], bad: Any) -> dict[str, Any]:
    """The grid axes, per-altitude and 2-D fields of a loaded map, each checked."""
    h, b = _real(a, bad, "altitude_km", 1), _real(a, bad, "ballistic", 1)
    n, m = h.size, b.size
    if n < 1 or m < 1 or n * m > MAX_POINTS:
        raise bad(f"grid of {n} x {m} points (need 1 .. {MAX_POINTS:.0e} points)")
    if not (np.all(np.isfinite(h)) and np.all(np.diff(h) >= 0) and h[0] >= 0 and h[-1] <= MAX_ALTITUDE_KM):
        raise bad(f"altitude_km must ascend within [0, {MAX_ALTITUDE_KM:g}] km")
    if not (np.all(np.isfinite(b)) and np.all(np.diff(b) >= 0) and BALLISTIC_RANGE[0] <= b[0]
            and b[-1] <= BALLISTIC_RANGE[1]):
        raise bad(f"ballistic must ascend within [{BALLISTIC_RANGE[0]:g}, {BALLISTIC_RANGE[1]:g}]")
    out: dict[str, Any] = {"altitude_km": h, "ballistic": b}
    for name in ("rho_day", "rho_night", "psi1"):
        v = _real(a, bad, name, 1)
        if v.shape != (n,) or not np.all(np.isfinite(v)) or np.any(v < 0):
            raise bad(f"{name} must hold {n} finite values >= 0")
        out[name] = v
    if np.any(out["psi1"] <= 0) or np.any(out["psi1"] >= math.pi):
        raise bad("psi1 must be in (0, pi) rad")
    for name in ("c_day", "c_night", "first_crossing_orbit", "max_abs_theta"):
        v = _real(a, bad, name, 2)
        if v.shape != (n, m):
            raise bad(f"{name} must have the grid's shape ({n}, {m}), got {v.shape}")
        out[name] = v
    if not all(np.all(np.isfinite(out[k]) & (out[k] >= 0)) for k in ("c_day", "c_night")):
        raise bad("c_day and c_night must be finite and >= 0")
    return out


def _checked_params(a: dict[str, np.ndarray], bad: Any) -> dict[str, Any]:
    """The schema parameters a map was made with (its ``params_json``), validated."""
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
        return validate(params)
    except ParameterError as exc:
        raise bad(f"params_json: {exc}") from None
