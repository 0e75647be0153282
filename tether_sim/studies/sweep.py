"""Resonance maps: the libration over a grid of altitude and ballistic parameter C_D A/(m l).

Every grid point is one run of Eq. (1) from the paper's initial condition
(Psi = -Psi1, theta = theta_01, theta' = 0) for ``orbits`` orbits, on the
compiled batch core (:func:`tether_sim.core.batch.simulate_batch`).  The
points are cut into chunks that run in this process, in local worker
processes (``workers``) or on a dask.distributed cluster
(``dask_scheduler``); every point is independent, so the numbers do not
depend on how the grid is split.  A point whose tension reaches 0 ends there
(its ``slack_orbit``; crossings and max |theta| up to it), as its single run.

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

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tether_sim.config.schema import validate
from tether_sim.core.density import (
    DEFAULT_SCALE_HEIGHT_KM,
    check_scale_height,
    check_transition_width,
    densities_at_altitude,
)
from tether_sim.core.physics import drag_parameter, shadow_angles
from tether_sim.errors import ParameterError, clip
from tether_sim.studies.sweep_map import (
    BALLISTIC_RANGE,
    BYTES_PER_POINT,
    MAX_ALTITUDE_KM,
    MAX_POINTS,
    STATUS_CROSSED,
    STATUS_NO_CROSSING,
    STATUS_NO_STEADY_STATE,
    SweepResult,
    available_memory_bytes,
    run_chunk,
)

__all__ = ["SweepSpec", "grid_densities", "run_sweep", "check_memory", "check_workers"]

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
                    ) -> SweepSpec:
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


def check_memory(n_altitude: int, n_ballistic: int) -> None:
    """Refuse a grid whose results would not fit in half the free memory (before any work)."""
    n = int(n_altitude) * int(n_ballistic)
    need = n * BYTES_PER_POINT
    free = available_memory_bytes()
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
             bar: Any, dask_timeout_s: float = 10.0) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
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
        from concurrent.futures import ProcessPoolExecutor
        from concurrent.futures import as_completed as cf_completed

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
    slack = np.full(shape[0] * shape[1], np.nan)
    for s, (f, m, sl) in zip(slices, parts):
        first[idx[s]] = f
        mx[idx[s]] = m
        slack[idx[s]] = sl
    first = first.reshape(shape)
    mx = mx.reshape(shape)
    status = np.where(~ok, STATUS_NO_STEADY_STATE, np.where(np.isnan(first), STATUS_NO_CROSSING, STATUS_CROSSED))
    return SweepResult(spec.altitude_km.copy(), spec.ballistic.copy(), rho_day, rho_night, psi1, c_day, c_night,
                       first, mx, status.astype(np.int8), orbits, dict(p), spec.scale_height_km,
                       slack.reshape(shape))
