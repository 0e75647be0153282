"""The recorder's clock index (ROS-free): the simulated time of the last /clock sent before a message.

The recorder stamps every message with the simulated time of the /clock message
its publisher sent last before it, matched by DDS source timestamps (wall
clock), so the log time does not depend on the order in which the executor
serves the subscriptions.  This class is that lookup, tested without DDS.
Memory is bounded: past ``max_entries`` /clock messages the oldest half is
forgotten (a message published before the oldest kept /clock gets that
/clock's time; :attr:`ClockIndex.stale_lookups` counts them).
"""

from __future__ import annotations

import bisect
from array import array

__all__ = ["ClockIndex"]


class ClockIndex:
    """Pairs (source time ns, simulated time ns) of /clock messages, in source-time order."""

    def __init__(self, max_entries: int = 1 << 20):
        if max_entries < 2:
            raise ValueError("max_entries must be >= 2")
        self.max_entries = max_entries
        self._src = array("q")
        self._sim = array("q")
        self._forgotten = False
        self.stale_lookups = 0

    def __len__(self) -> int:
        return len(self._src)

    @property
    def latest_source_ns(self) -> int | None:
        """Source time of the newest /clock, None before the first."""
        return self._src[-1] if self._src else None

    def add(self, source_ns: int, sim_ns: int) -> bool:
        """Record one /clock message; one older than the newest kept (reordered by DDS) is ignored."""
        if self._src and source_ns < self._src[-1]:
            return False
        if len(self._src) >= self.max_entries:
            half = len(self._src) // 2
            del self._src[:half]
            del self._sim[:half]
            self._forgotten = True
        self._src.append(source_ns)
        self._sim.append(sim_ns)
        return True

    def sim_time_at(self, source_ns: int) -> int:
        """Simulated time of the last /clock sent at or before ``source_ns``; 0 before the first (as rosbag2's
        sim-time clock reads before a /clock arrives)."""
        i = bisect.bisect_right(self._src, source_ns)
        if i:
            return self._sim[i - 1]
        if self._forgotten:
            self.stale_lookups += 1
            return self._sim[0]
        return 0
