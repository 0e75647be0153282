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
from typing import Generic, TypeVar

__all__ = ["ClockIndex"]

_T = TypeVar("_T")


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


class HeldMessages(Generic[_T]):
    """Messages waiting for their log time to be certain (ROS-free; the recorder's hot path).

    A message's log time is the simulated time of the last /clock sent before it.  While no
    /clock sent *after* it has arrived, a /clock sent before it may still be in flight (another
    DDS writer, another delivery path), so the message is held; once a later /clock arrives
    (one /clock publisher delivers in order), every earlier one has, and the lookup is exact.
    A message is released anyway after ``hold_ns`` of wall time (no /clock publisher any more)
    or when more than ``max_held`` wait (memory stays bounded); :meth:`release` with
    ``everything=True`` at close.  Per topic, messages are released in arrival order.
    ``hold_ns`` is 5 s because a reliable /clock whose datagram was lost under load is repaired
    at the writer's next heartbeat (measured: /clock stalled > 1 s while the other topics flowed,
    in the replay -> record round trip on a loaded 2-core machine); while /clock flows, a message
    waits only for the next /clock (milliseconds).
    """

    def __init__(self, index: ClockIndex, hold_ns: int = 5_000_000_000, max_held: int = 100_000):
        self.index = index
        self.hold_ns = hold_ns
        self.max_held = max_held
        self._held: list[tuple[int, int, _T]] = []  # (source ns, arrival ns, item)

    def __len__(self) -> int:
        return len(self._held)

    def offer(self, item: _T, source_ns: int, now_ns: int) -> int | None:
        """The log time of ``item`` if it is certain now (then nothing is held), else None (held)."""
        latest = self.index.latest_source_ns
        if not self._held and latest is not None and source_ns < latest:
            return self.index.sim_time_at(source_ns)
        self._held.append((source_ns, now_ns, item))
        return None

    def release(self, now_ns: int, everything: bool = False) -> list[tuple[_T, int]]:
        """(item, log time) of every held message whose log time is certain or that waited long enough."""
        if not self._held:
            return []
        latest = self.index.latest_source_ns
        out: list[tuple[_T, int]] = []
        keep: list[tuple[int, int, _T]] = []
        overflow = len(self._held) - self.max_held
        for i, (source, arrival, item) in enumerate(self._held):
            # once one message stays held, every later one stays too (arrival order per topic)
            if not keep and (everything or i < overflow or now_ns - arrival >= self.hold_ns
                             or (latest is not None and source < latest)):
                out.append((item, self.index.sim_time_at(source)))
            else:
                keep.append((source, arrival, item))
        self._held = keep
        return out
