"""Closed-loop figures of merit of one run (no ROS): what the docs/control.md table and the tests compare."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["SETTLE_ORBITS", "closed_loop_metrics"]

SETTLE_ORBITS = 2.0
"""The control bounds (docs/control.md) apply after this many orbits (the transient of the first two is free)."""


def closed_loop_metrics(result: Any, settle_orbits: float = SETTLE_ORBITS) -> dict[str, float]:
    """Peak-to-peak theta after ``settle_orbits``, peaks, reel travel and peak rate of a :class:`SimResult`.

    ``pp_deg``: max - min of theta over the samples from ``settle_orbits`` on (step ends, every <= step_deg);
    ``max_after_deg``: largest |theta| from then on; ``max_deg``: largest |theta| of the whole run;
    ``travel_m``: total reeled length sum |dl|; ``peak_rate_m_s``: largest |dl/dt| of a step.
    """
    th = np.degrees(np.asarray(result.theta))
    late = np.asarray(result.orbit) >= settle_orbits - 1e-12
    length = np.asarray(result.length_m)
    rate = np.asarray(result.length_rate_m_s)
    tl = th[late] if np.any(late) else th[-1:]
    return {
        "crossings": float(len(result.crossings)),
        "first_crossing_orbit": float(result.crossings[0].orbit) if result.crossings else math.nan,
        "pp_deg": float(tl.max() - tl.min()),
        "max_after_deg": float(np.max(np.abs(tl))),
        "max_deg": float(np.max(np.abs(th))),
        "travel_m": float(np.sum(np.abs(np.diff(length)))),
        "peak_rate_m_s": float(np.max(np.abs(rate))) if rate.size else 0.0,
        "length_min_m": float(length.min()),
        "length_max_m": float(length.max()),
        "slack_events": float(len(getattr(result, "slack_events", []))),
    }
