"""Sim time <-> builtin_interfaces/Time, and the steady clock of wall-time timers (shared by the nodes; no numba,
no core import)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from builtin_interfaces.msg import Time
from rclpy.clock import Clock

if TYPE_CHECKING:  # rclpy.clock imports it from rclpy.clock_type (Jazzy on) without re-exporting it
    from rclpy.clock_type import ClockType
else:  # Humble has no rclpy.clock_type; rclpy.clock has ClockType on every distro
    from rclpy.clock import ClockType

__all__ = ["sim_time_msg", "stamp_ns", "steady_clock", "MAX_TIME_S"]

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


def steady_clock() -> Clock:
    """A new steady (wall) clock, for timers that run whatever ``use_sim_time`` says."""
    return Clock(clock_type=ClockType.STEADY_TIME)
