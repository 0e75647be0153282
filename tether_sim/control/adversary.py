"""The worst per-arc density history for a law, by differential evolution (no ROS).

The disturbance set: one density per arc (orbit k: its day arc, then its night arc), each anywhere in the
band [rho_min, rho_max] (:class:`~tether_sim.control.uncertainty.DensityHistory`), over ``orbits`` orbits.
The adversary maximises the law's peak to peak of theta after orbit 2 (a crossing scores 1000 deg + its
largest angle) with :func:`scipy.optimize.differential_evolution` on the 2 ``orbits`` log-densities
scaled to [0, 1].  The budget is explicit: ``popsize`` x 2 ``orbits`` members for 1 + ``maxiter``
generations (``polish`` off: a gradient polish of a closed loop with switching laws is noise), plus the
seeded members of ``init_histories`` (the bang-bang alternations, where the worst of a linear loop lies,
and any history found before).  The result is the worst history FOUND: a lower bound on the law's worst case.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import differential_evolution

from tether_sim.control.uncertainty import run_case

__all__ = ["Adversary", "AdversaryResult", "score", "to_history"]

CROSSING_SCORE_DEG = 1000.0


def to_history(z: np.ndarray, rho_min: float, rho_max: float) -> np.ndarray:
    """(orbits, 2) densities from the unit-box point ``z`` (log scale across the band)."""
    z = np.clip(np.asarray(z, float), 0.0, 1.0)
    return (rho_min * (rho_max / rho_min) ** z).reshape(-1, 2)


def score(metrics: Mapping[str, float]) -> float:
    """The adversary's objective of one run: peak to peak after orbit 2, deg (a crossing: 1000 + max |theta|)."""
    if metrics["crossings"] > 0:
        return CROSSING_SCORE_DEG + metrics["max_deg"]
    return float(metrics["pp_deg"])


@dataclass
class AdversaryResult:
    """The worst density history the adversary found for one law, with its score and metrics."""
    law: str
    history: np.ndarray
    """(orbits, 2) day/night densities of the worst history found, kg/m^3."""
    score_deg: float
    metrics: dict[str, float]
    evaluations: int
    budget: dict[str, Any] = field(default_factory=dict)


def _evaluate(args: tuple[str, np.ndarray, float, float, dict[str, Any], str]) -> float:
    law, z, lo, hi, extra, scenario = args
    _, m = run_case(law, extra, history=to_history(z, lo, hi), scenario=scenario)
    return -score(m)


class Adversary:
    """Differential evolution over per-arc histories in the band, for one law (``none``/``rupp``/``robust``/...)."""

    def __init__(self, law: str, orbits: int = 8, rho_min: float = 0.8e-9, rho_max: float = 1.25e-9,
                 extra: Mapping[str, Any] | None = None, scenario: str = "paper_fig4"):
        self.law = law
        self.orbits = int(orbits)
        self.rho_min, self.rho_max = float(rho_min), float(rho_max)
        self.extra = {"orbits": float(orbits), **dict(extra or {})}
        self.scenario = scenario
        self.evaluations = 0

    def unit(self, history: np.ndarray) -> np.ndarray:
        """The unit-box point of a history (inverse of :func:`to_history`)."""
        h = np.asarray(history, float).reshape(-1, 2)[: self.orbits]
        if h.shape[0] < self.orbits:
            h = np.vstack([h, np.repeat(h[-1:], self.orbits - h.shape[0], axis=0)])
        return np.clip(np.log(h / self.rho_min) / math.log(self.rho_max / self.rho_min), 0.0, 1.0).ravel()

    def objective(self, z: np.ndarray) -> float:
        """The quantity minimised: minus the law's score under the density history coded by ``z``."""
        self.evaluations += 1
        return _evaluate((self.law, z, self.rho_min, self.rho_max, self.extra, self.scenario))

    def search(self, popsize: int = 3, maxiter: int = 4, seed: int = 20,
               init_histories: Sequence[np.ndarray] = (), workers: int = 1,
               callback: Callable[..., Any] | None = None) -> AdversaryResult:
        """Run differential evolution with this budget; the worst history found and its run's metrics."""
        n = 2 * self.orbits
        rng = np.random.default_rng(seed)
        members = max(popsize * n, 5)
        init = [np.tile([1.0, 0.0], self.orbits), np.tile([0.0, 1.0], self.orbits)]
        init += [self.unit(h) for h in init_histories]
        init += [rng.integers(0, 2, n).astype(float) for _ in range(members)]  # bang-bang members
        pop = np.array(init[:members] if len(init) >= members else init, float)
        if pop.shape[0] < 5:
            pop = np.vstack([pop, rng.uniform(0, 1, (5 - pop.shape[0], n))])
        self.evaluations = 0
        if workers > 1:
            from multiprocessing import Pool

            with Pool(workers) as pool:
                def mapper(f: Callable[[Any], float], xs: Any) -> list[float]:
                    return pool.map(_evaluate, [(self.law, x, self.rho_min, self.rho_max, self.extra,
                                                 self.scenario) for x in xs])

                res = differential_evolution(self.objective, [(0.0, 1.0)] * n, init=pop, maxiter=maxiter,
                                             seed=seed, polish=False, tol=0.0, updating="deferred",
                                             workers=mapper, callback=callback)
            self.evaluations = int(res.nfev)
        else:
            res = differential_evolution(self.objective, [(0.0, 1.0)] * n, init=pop, maxiter=maxiter, seed=seed,
                                         polish=False, tol=0.0, callback=callback)
        hist = to_history(res.x, self.rho_min, self.rho_max)
        _, m = run_case(self.law, self.extra, history=hist, scenario=self.scenario)
        budget = {"members": int(pop.shape[0]), "maxiter": maxiter, "seed": seed, "nfev": int(res.nfev)}
        return AdversaryResult(self.law, hist, score(m), m, self.evaluations, budget)
