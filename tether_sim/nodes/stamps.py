"""Sim time <-> builtin_interfaces/Time, the steady clock of wall-time timers, and the guarded time source
(shared by the nodes; no numba, no core import).

Foreign clock: no tether_sim node reads its ROS clock (sample times are the samples' stamps, timers run on
:func:`steady_clock`), so none takes ``use_sim_time`` by default and none subscribes to /clock unless
``use_sim_time:=true`` is given.  When it is, :func:`guard_time_source` stands between /clock and rclpy's
time source: a /clock that is not a time (negative seconds, which rclpy's ``Time`` refuses with a
ValueError that would end the node's spin; nanoseconds of 1e9 or more) is ignored with a throttled warning.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from builtin_interfaces.msg import Time
from rclpy.clock import Clock

if TYPE_CHECKING:  # rclpy.clock imports it from rclpy.clock_type (Jazzy on) without re-exporting it
    from rclpy.clock_type import ClockType
else:  # Humble has no rclpy.clock_type; rclpy.clock has ClockType on every distro
    from rclpy.clock import ClockType

__all__ = ["sim_time_msg", "stamp_ns", "steady_clock", "guard_time_source", "MAX_TIME_S"]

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


def guard_time_source(node: Any) -> None:
    """Put a guard between /clock and ``node``'s time source (see the module docstring); idempotent.

    The guard replaces the time source's callback, so it serves a /clock subscription made now (a
    ``use_sim_time:=true`` override: the subscription is re-made) or later (the parameter set at run time).
    """
    source = node._time_source  # noqa: SLF001 -- rclpy has no public hook on its /clock callback
    if getattr(source, "_tether_sim_guarded", False):
        return
    take = source.clock_callback

    def guarded(msg: Any) -> None:
        sec, nanosec = int(msg.clock.sec), int(msg.clock.nanosec)
        if sec < 0 or nanosec >= 1_000_000_000:
            node.get_logger().warning(f"ignoring a /clock message that is not a time (sec {sec}, nanosec "
                                      f"{nanosec})", throttle_duration_sec=2.0)
            return
        take(msg)

    source.clock_callback = guarded
    source._tether_sim_guarded = True  # noqa: SLF001
    if source._clock_sub is not None:  # noqa: SLF001 -- made with the unguarded callback: make it again
        node.destroy_subscription(source._clock_sub)  # noqa: SLF001
        source._clock_sub = None  # noqa: SLF001
        source._subscribe_to_clock_topic()  # noqa: SLF001
