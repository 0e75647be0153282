"""The analysis of a recorded run: the libration series of a bag, its report, CSV export and Fig. 4.

Library code under ``tether-sim bag info|export|plot`` (:mod:`tether_sim.cli.bag`
is only the argparse wiring and the text layout).  The topics and their types
come from :mod:`tether_sim.topics`; a bag whose content does not fit them (a
topic of another type, a scenario that is not a JSON object, a non-finite
angle, a crossing at a NaN orbit) is one :class:`~tether_sim.errors.BagError`
line, never a traceback.  No ROS import at module level (decoding a bag
imports rclpy's serializer when it is called).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from tether_sim import topics as T
from tether_sim.bag import BagReader
from tether_sim.core.physics import TWO_PI
from tether_sim.errors import BagError, TetherSimError

__all__ = ["LibrationSeries", "load_series", "libration_arrays", "bag_info", "first_crossing", "write_csv",
           "plot_bag", "CSV_COLUMNS", "MAX_ABS_THETA_RAD"]

SERIES_TOPICS = (T.THETA, T.THETA_RATE, T.PSI, T.DENSITY, T.IS_DAY)
"""The per-sample topics of a series (one message per published step)."""
CSV_COLUMNS = ["orbit", "psi_rad", "time_s", "theta_rad", "theta_rate_rad_s", "density_kg_m3", "is_day"]
MAX_ABS_THETA_RAD = 1e6
"""A plotted angle beyond this is not a libration (and would overflow the axes): refused."""
MAX_SCENARIO_BYTES = 1 << 20
_SCENARIO_NUMBERS = ("psi_start_rad", "theta_start_rad", "theta_rate_start_rad_s")
_DERIVED_NUMBERS = ("psi1_deg", "omega_rad_s", "period_s")


@dataclass
class LibrationSeries:
    """The tether topics of one bag as arrays (one entry per published step)."""

    time_s: Any
    theta: Any
    theta_rate: Any
    psi: Any
    density: Any
    is_day: Any
    crossings: list[dict[str, float]]
    scenario: dict[str, Any] | None

    @property
    def orbit(self) -> Any:
        """Orbits since the first sample, (Psi - Psi_0) / 2 pi."""
        if self.psi.size == 0:
            return np.empty(0)
        return (self.psi - self.psi[0]) / TWO_PI


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _check_types(reader: BagReader, names: list[str]) -> None:
    for name in names:
        want = T.BY_NAME[name].type
        got = reader.topics[name].type
        if got != want:
            raise BagError(f"{reader.path}: topic {name} has type {got[:100]}, expected {want}")


def _check_scenario(text: str, where: str) -> dict[str, Any]:
    """The /tether/scenario JSON object, with every field the analysis reads of the right kind."""
    if len(text) > MAX_SCENARIO_BYTES:
        raise BagError(f"{where}: /tether/scenario is longer than {MAX_SCENARIO_BYTES} characters")
    try:
        sc = json.loads(text)
    except (ValueError, RecursionError):
        raise BagError(f"{where}: /tether/scenario is not JSON") from None
    if not isinstance(sc, dict):
        raise BagError(f"{where}: /tether/scenario is a JSON {type(sc).__name__}, not an object")
    for key in _SCENARIO_NUMBERS:
        if key in sc and sc[key] is not None and not _is_number(sc[key]):
            raise BagError(f"{where}: /tether/scenario {key} is not a finite number")
    for key in ("derived", "parameters"):
        if key in sc and sc[key] is not None and not isinstance(sc[key], dict):
            raise BagError(f"{where}: /tether/scenario {key} is a JSON {type(sc[key]).__name__}, not an object")
    derived = sc.get("derived") or {}
    for key in _DERIVED_NUMBERS:
        if key in derived and derived[key] is not None and not _is_number(derived[key]):
            raise BagError(f"{where}: /tether/scenario derived.{key} is not a finite number")
    for key in ("omega_rad_s", "period_s"):
        if _is_number(derived.get(key)) and derived[key] <= 0:
            raise BagError(f"{where}: /tether/scenario derived.{key} must be > 0")
    return sc


def _crossing(msg: Any, where: str, i: int) -> dict[str, float]:
    c = {"time_s": msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, "orbit": msg.point.x,
         "direction": msg.point.y, "theta_rad": msg.point.z}
    for k, v in c.items():
        if not math.isfinite(v) or abs(v) > 1e15:
            raise BagError(f"{where}: crossing {i + 1} on {T.CROSSING} has {k} {v!r}, not a finite value")
    return c


def load_series(reader: BagReader) -> LibrationSeries:
    """Decode /tether/theta, theta_rate, psi, the atmosphere and the crossings of a bag (types checked)."""
    want = [t for t in (*SERIES_TOPICS, T.CROSSING, T.SCENARIO) if t in reader.topics]
    _check_types(reader, want)
    where = str(reader.path)
    vals: dict[str, list[float]] = {k: [] for k in SERIES_TOPICS}
    times: list[float] = []
    crossings: list[dict[str, float]] = []
    scenario = None
    for m, msg in reader.decoded(want):
        if m.topic == T.CROSSING:
            crossings.append(_crossing(msg, where, len(crossings)))
        elif m.topic == T.SCENARIO:
            scenario = _check_scenario(msg.data, where)
        else:
            if m.topic == T.THETA:
                times.append(m.log_time_ns * 1e-9)
            vals[m.topic].append(float(msg.data))
    arr = {k: np.asarray(v, dtype=float) for k, v in vals.items()}
    return LibrationSeries(np.asarray(times), arr[T.THETA], arr[T.THETA_RATE], arr[T.PSI],
                           arr[T.DENSITY], arr[T.IS_DAY], crossings, scenario)


def libration_arrays(series: LibrationSeries) -> dict[str, Any]:
    """Aligned per-sample arrays of a recorded run, the initial state first when the scenario gives it.

    Returns orbit, psi_rad, time_s, theta_rad, theta_rate_rad_s, density_kg_m3, is_day (NaN where a
    topic has fewer samples), plus psi_start and psi1 (rad, None when the scenario does not give it).
    """
    n = min(series.theta.size, series.psi.size)
    sc = series.scenario or {}
    psi = series.psi[:n]
    theta = series.theta[:n]

    def col(a: np.ndarray) -> np.ndarray:
        out = np.full(n, np.nan)
        out[:min(n, a.size)] = a[:n]
        return out

    rate, rho, day = col(series.theta_rate), col(series.density), col(series.is_day)
    psi_start = sc.get("psi_start_rad")
    derived = sc.get("derived") or {}
    psi1 = math.radians(derived["psi1_deg"]) if derived.get("psi1_deg") is not None else None
    if psi_start is not None and sc.get("theta_start_rad") is not None and (n == 0 or psi[0] > psi_start):
        psi = np.concatenate([[psi_start], psi])
        theta = np.concatenate([[sc["theta_start_rad"]], theta])
        rate = np.concatenate([[sc.get("theta_rate_start_rad_s") if sc.get("theta_rate_start_rad_s") is not None
                                else np.nan], rate])
        rho, day = np.concatenate([[np.nan], rho]), np.concatenate([[np.nan], day])
    if psi_start is None:
        psi_start = float(psi[0]) if psi.size else 0.0
    omega = derived.get("omega_rad_s")
    period = derived.get("period_s")
    if omega is None and period:
        omega = TWO_PI / period
    with np.errstate(all="ignore"):  # a damaged psi gives inf/nan here; the plot checks what it draws
        orbit = (psi - psi_start) / TWO_PI
        time_s = (psi - psi_start) / omega if omega else np.full(psi.size, np.nan)
    return {"orbit": orbit, "psi_rad": psi, "time_s": time_s, "theta_rad": theta,
            "theta_rate_rad_s": rate, "density_kg_m3": rho, "is_day": day, "psi_start": psi_start, "psi1": psi1}


def first_crossing(reader: BagReader) -> dict[str, Any] | None:
    """The first recorded crossing of the horizontal (orbit, orbit number, direction, theta, time) or None."""
    if T.CROSSING not in reader.topics:
        return None
    _check_types(reader, [T.CROSSING])
    for _m, msg in reader.decoded([T.CROSSING]):
        c = _crossing(msg, str(reader.path), 0)
        return {"orbit": c["orbit"], "orbit_number": int(math.floor(c["orbit"])) + 1,
                "direction": int(c["direction"]), "theta_rad": c["theta_rad"], "time_s": c["time_s"]}
    return None


def bag_info(reader: BagReader) -> dict[str, Any]:
    """Summary of a bag: the reader's summary plus the first crossing (from the monitor's events)."""
    info = reader.summary()
    info["size_bytes"] = reader.size_bytes
    info["first_crossing"] = first_crossing(reader)
    info["crossings"] = reader.topics[T.CROSSING].message_count if T.CROSSING in reader.topics else 0
    return info


def write_csv(reader: BagReader, path: str) -> int:
    """One row per sample (orbit, psi, time, theta, rate, density, is_day); returns the row count."""
    a = libration_arrays(load_series(reader))
    try:
        with open(path, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(CSV_COLUMNS)
            for row in zip(*(a[c] for c in CSV_COLUMNS)):
                w.writerow(["" if isinstance(v, float) and math.isnan(v) else repr(float(v)) for v in row])
    except OSError as exc:
        raise BagError(f"cannot write {path}: {exc.strerror or exc}") from None
    return int(a["orbit"].size)


def _num(p: Mapping[str, Any], key: str) -> float:
    v = p.get(key)
    return float(v) if isinstance(v, (int, float)) and _is_number(v) else float("nan")


def _psi1_of(series: LibrationSeries, where: str) -> tuple[float, str]:
    """The shadow angle of the run and where it came from (the bag's scenario, or the paper's, said so)."""
    from tether_sim.core.simulation import Simulation

    if series.scenario is not None:
        try:
            return Simulation(series.scenario.get("parameters") or {}).psi1, "the bag's scenario parameters"
        except TetherSimError as exc:
            raise BagError(f"{where}: /tether/scenario parameters: {exc}") from None
        except Exception as exc:  # noqa: BLE001 -- hostile content of a bag: any failure is the bag's
            raise BagError(f"{where}: /tether/scenario parameters are not usable ({type(exc).__name__})") from None
    return Simulation.from_scenario("paper_fig4").psi1, "paper_fig4 (the bag has no scenario)"


def plot_bag(reader: BagReader, out: str, title: str = "") -> dict[str, Any]:
    """Fig. 4 of a recorded run via :func:`tether_sim.plots.figures.plot_libration`.

    The night arcs need the shadow angle: the scenario's derived psi1, else its parameters, else (a bag
    without /tether/scenario) paper_fig4's; ``psi1_from`` in the result says which.
    """
    from tether_sim.plots.figures import plot_libration

    where = str(reader.path)
    series = load_series(reader)
    a = libration_arrays(series)
    if a["orbit"].size < 2:
        raise BagError(f"{where} has fewer than 2 theta/psi samples to plot")
    bad = ~np.isfinite(a["theta_rad"]) | (np.abs(a["theta_rad"]) > MAX_ABS_THETA_RAD)
    if bad.any():
        i = int(np.argmax(bad))
        raise BagError(f"{where}: theta sample {i} is {float(a['theta_rad'][i])!r}, not a finite angle within "
                       f"+-{MAX_ABS_THETA_RAD:g} rad")
    bad = ~np.isfinite(a["orbit"]) | (np.abs(a["orbit"]) > 1e9)
    if bad.any():
        i = int(np.argmax(bad))
        raise BagError(f"{where}: psi sample {i} gives orbit {float(a['orbit'][i])!r}, not a finite orbit within +-1e9")
    psi1, psi1_source = (a["psi1"], "the bag's scenario") if a["psi1"] is not None else _psi1_of(series, where)
    crossings = [c["orbit"] for c in series.crossings]
    if not title and series.scenario:
        p = series.scenario.get("parameters") or {}
        title = (f"recorded run {reader.path.name}: h = {_num(p, 'altitude_km'):g} km, rho1 = "
                 f"{_num(p, 'rho_day_kg_m3'):.4g}, rho2 = {_num(p, 'rho_night_kg_m3'):.4g} kg/m^3")
    try:
        path = plot_libration(a["orbit"], a["theta_rad"], psi_start=a["psi_start"], psi1=psi1,
                              crossings_orbit=crossings, out=out, title=title)
    except OSError as exc:
        raise BagError(f"cannot write {out}: {exc.strerror or exc}") from None
    return {"out": str(path), "samples": int(a["orbit"].size), "crossings": len(crossings),
            "first_crossing_orbit": crossings[0] if crossings else None, "psi1_from": psi1_source}
