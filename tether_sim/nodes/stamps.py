"""Sim time <-> builtin_interfaces/Time (shared by the nodes; no numba, no core import)."""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time

__all__ = ["sim_time_msg", "stamp_ns", "MAX_TIME_S"]

MAX_TIME_S = 2.0e9
"""Largest sim time a stamp carries (builtin_interfaces/Time.sec is an int32), s."""


def stamp_ns(t_s: float) -> int:
    """Sim time ``t_s`` as whole nanoseconds in [0, MAX_TIME_S] (NaN and negatives -> 0, +inf -> the maximum)."""
    if math.isnan(t_s) or t_s <= 0.0:
        return 0
    return int(round(min(t_s, MAX_TIME_S) * 1e9))


def sim_time_msg(t_s: float) -> Time:
    """builtin_interfaces/Time for a simulated time ``t_s``, s (clamped as :func:`stamp_ns`)."""
    ns = stamp_ns(t_s)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
