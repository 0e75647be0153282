"""The uncertainty-set analysis of the laws (no ROS): Monte Carlo over the density band, worst density history.

The uncertainty set: day and night densities anywhere in the band
[controller_rho_min_kg_m3, controller_rho_max_kg_m3] (default [0.8e-9, 1.25e-9]
kg/m^3, 160 km), each pair constant over the run (two-level model), or varying
from orbit to orbit (:class:`DensityHistory`: one day and one night density
per orbit, the worst case of which :func:`worst_history` searches).  Every run
starts from the scenario's initial state (paper_fig4: theta_01 at 1000 m).

:func:`monte_carlo` spreads the runs over a Dask LocalCluster on 127.0.0.1
(like :mod:`tether_sim.studies.sweep`); the runs are independent and each worker
designs the robust law once (the design is cached per process).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tether_sim.config.run_config import RunConfig
from tether_sim.config.scenario import load_scenario
from tether_sim.control import make_controller
from tether_sim.control.metrics import closed_loop_metrics
from tether_sim.core.density import DensityModel
from tether_sim.core.results import SimResult
from tether_sim.core.simulation import Simulation

__all__ = ["DensityHistory", "run_case", "band_pairs", "monte_carlo", "worst_history", "schedule_floor", "LAWS"]

LAWS = ("none", "rupp", "robust")
TWO_PI = 2.0 * math.pi


class DensityHistory(DensityModel):
    """Two levels that change from orbit to orbit: ``history[k] = (rho_day, rho_night)`` of orbit k.

    Orbit k is day on [-psi1 + 2 pi k, psi1 + 2 pi k) and night up to -psi1 + 2 pi (k + 1) (the paper's
    start at Psi = -psi1 is orbit 0); past the history the last pair holds.  rho_day / rho_night report
    the densest levels (the run's C_i < 3 check covers every orbit).
    """

    name = "history"

    def __init__(self, psi1: float, history: Sequence[Sequence[float]] | np.ndarray):
        super().__init__(psi1)
        self.history = np.asarray(history, dtype=float).reshape(-1, 2)
        if self.history.size == 0 or not np.all(np.isfinite(self.history)) or np.any(self.history < 0):
            raise ValueError("density history: needs finite densities >= 0, one (day, night) pair per orbit")

    @property
    def rho_day(self) -> float:
        """The largest day density of the history, kg/m^3."""
        return float(self.history[:, 0].max())

    @property
    def rho_night(self) -> float:
        """The largest night density of the history, kg/m^3."""
        return float(self.history[:, 1].max())

    def density(self, psi: float) -> float:
        """Density at orbit angle ``psi``: the day or night value of that orbit, kg/m^3."""
        k = int(math.floor((psi + self.psi1) / TWO_PI + 1e-12))
        day, night = self.history[min(max(k, 0), len(self.history) - 1)]
        return float(day if self.day_weight(psi) > 0.5 else night)


def run_case(law: str, overrides: Mapping[str, Any] | None = None,
             history: Sequence[Sequence[float]] | np.ndarray | None = None,
             scenario: str = "paper_fig4") -> tuple[SimResult, dict[str, float]]:
    """One closed-loop run of ``law`` (none/rupp/robust): its result and :func:`closed_loop_metrics`."""
    params = load_scenario(scenario, {**(overrides or {}), "controller": law})
    model = None
    if history is not None:
        from tether_sim.core.physics import TetherConfig

        model = DensityHistory(TetherConfig.from_params(RunConfig.from_mapping(params)).shadow[0], history)
    sim = Simulation(params, model=model)
    res = sim.run(controller=make_controller(law, sim.params))
    return res, closed_loop_metrics(res)


def schedule_floor(rho_day: float, rho_night: float, overrides: Mapping[str, Any] | None = None,
                   scenario: str = "paper_fig4") -> Any:
    """The robust law's periodic schedule (P1) for a constant (day, night) pair on the run's first orbit.

    The least peak to peak the reel can hold against that pair within the law's limits (a local optimum of
    (P1)): a :class:`~tether_sim.control.periodic.PeriodicOrbit`, or None when none stays in the region.
    """
    from tether_sim.control.robust import RobustLaw

    params = load_scenario(scenario, {**(overrides or {}), "rho_day_kg_m3": rho_day,
                                      "rho_night_kg_m3": rho_night, "controller": "robust"})
    law = RobustLaw(Simulation(params).params)
    arcs = law._arcs(law.psi_start + 0.5 * law.step_rad)
    if arcs is None:
        raise ValueError("schedule_floor: the run's orbit has no day/night switches")
    return law.solve_schedule(rho_day, rho_night, arcs[2], arcs[3])


def band_pairs(n_random: int, seed: int = 10, rho_min: float = 0.8e-9, rho_max: float = 1.25e-9,
               corners: bool = True) -> np.ndarray:
    """(day, night) pairs of the set: the 4 corners and 4 edge midpoints, then ``n_random`` uniform draws."""
    pts = []
    if corners:
        mid = 0.5 * (rho_min + rho_max)
        for d in (rho_min, mid, rho_max):
            for nt in (rho_min, mid, rho_max):
                if not (d == mid and nt == mid):
                    pts.append((d, nt))
    rng = np.random.default_rng(seed)
    pts += [tuple(x) for x in rng.uniform(rho_min, rho_max, size=(n_random, 2))]
    return np.array(pts, dtype=float)


def _metrics_task(law: str, rho_day: float, rho_night: float, orbits: float, extra: Mapping[str, Any]
                  ) -> dict[str, Any]:
    _, m = run_case(law, {"rho_day_kg_m3": float(rho_day), "rho_night_kg_m3": float(rho_night),
                          "orbits": float(orbits), **extra})
    return {"law": law, "rho_day_kg_m3": float(rho_day), "rho_night_kg_m3": float(rho_night), **m}


def monte_carlo(pairs: np.ndarray, laws: Iterable[str] = LAWS, orbits: float = 30.0, workers: int = 2,
                extra: Mapping[str, Any] | None = None, client: Any = None) -> list[dict[str, Any]]:
    """Metrics of every (law, pair) run, computed on a Dask LocalCluster (127.0.0.1, ``workers`` processes).

    ``client``: an existing dask.distributed Client to use instead (not closed here).
    """
    from dask.distributed import Client, LocalCluster

    extra = dict(extra or {})
    own = client is None
    cluster = None
    if own:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, host="127.0.0.1", dashboard_address=None,
                               processes=True)
        client = Client(cluster)
    try:
        futures = [client.submit(_metrics_task, law, d, nt, orbits, extra, pure=False)
                   for law in laws for d, nt in pairs]
        return list(client.gather(futures))
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()


@dataclass
class WorstCase:
    law: str
    history: np.ndarray
    """(orbits, 2) day/night densities of the worst history found."""
    metrics: dict[str, float]
    evaluations: int


def worst_history(law: str, orbits: int = 8, rho_min: float = 0.8e-9, rho_max: float = 1.25e-9,
                  seed: int = 10, n_random: int = 24, sweeps: int = 2, objective: str = "pp_deg",
                  extra: Mapping[str, Any] | None = None) -> WorstCase:
    """Search the per-orbit day/night density sequence within the band that maximises ``objective``.

    The worst disturbance of a linear system with a bounded input is bang-bang, so the search runs over
    the band's edges: ``n_random`` random edge sequences (plus the alternating ones), then ``sweeps``
    passes of single-arc flips (greedy ascent: keep a flip when it raises the objective), then a
    continuous refinement of every arc on a 5-point grid inside the band.  Evaluations: run_case over
    ``orbits`` orbits (the bound is measured after the second).
    """
    extra = {"orbits": float(orbits), **dict(extra or {})}
    rng = np.random.default_rng(seed)
    n = 2 * orbits
    evals = 0

    def score(bits: np.ndarray) -> float:
        nonlocal evals
        evals += 1
        hist = np.asarray(bits, dtype=float).reshape(orbits, 2)
        _, m = run_case(law, extra, history=hist)
        if m["crossings"] > 0:
            return 1e3 + m["max_deg"]  # a crossing is worse than any bounded swing
        return m[objective]

    lo_hi = np.array([rho_min, rho_max])
    candidates = [np.tile([rho_max, rho_min], orbits), np.tile([rho_min, rho_max], orbits)]
    candidates += [lo_hi[rng.integers(0, 2, n)] for _ in range(n_random)]
    scored = [(score(c), c) for c in candidates]
    best_s, best = max(scored, key=lambda t: t[0])
    best = best.copy()
    for _ in range(sweeps):
        improved = False
        for i in range(n):
            trial = best.copy()
            trial[i] = rho_min if trial[i] == rho_max else rho_max
            s = score(trial)
            if s > best_s:
                best_s, best, improved = s, trial, True
        if not improved:
            break
    grid = np.linspace(rho_min, rho_max, 5)
    for i in range(n):
        for g in grid:
            if g == best[i]:
                continue
            trial = best.copy()
            trial[i] = g
            s = score(trial)
            if s > best_s:
                best_s, best = s, trial
    hist = best.reshape(orbits, 2)
    _, m = run_case(law, extra, history=hist)
    return WorstCase(law, hist, m, evals)
