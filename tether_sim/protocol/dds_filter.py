"""When the DDS content filter of a consumer's /tether/joint_states subscription changes, and how the samples
of two subscriptions are joined while it does, ROS-free: :class:`FilterPolicy`, :class:`Handover`.

The filter (``nodes/run_filter.py``) is flood protection only; the :class:`~tether_sim.protocol.run.RunFilter`
decides which samples are the run's.  The policy keeps the filter unchanged in the common case:

* pinned to its simulator's runs from the subscription's creation when the run id is known then (bringup);
* otherwise open (every sample), and narrowed to the followed run only once a foreign sample has reached the
  RunFilter (the scenario's or the first sample's run id alone does not narrow it);
* opened again once the followed run has been silent ``RunFilter.silence_s`` (then any run may be followed).

A change is made by creating a second subscription with the new filter (set at its creation) and destroying
the first once the second's stream joins the first's: Fast DDS can stall a writer's reliable stream to a
reader whose filter parameters change while that writer's burst is in flight (``nodes/run_filter.py`` gives
the measurements).  While both exist, :class:`Handover` delivers each sample once and in its writer's order,
from the publication sequence number of each writer (its GID).
"""

from __future__ import annotations

import functools
import re
from collections.abc import Callable
from typing import Generic, TypeVar

from tether_sim.protocol.run import RunFilter

__all__ = ["FilterPolicy", "Handover", "Want", "like_pattern", "passes", "HANDOVER_QUIET_S", "HANDOVER_MAX"]

Want = tuple[str | None, bool]
"""What a filter passes: (run_id, None: every sample; whether samples without a run id pass too)."""
OPEN: Want = (None, True)
HANDOVER_QUIET_S = 0.5
"""A handover whose new subscription has matched every writer of the old one ends once the old one has taken
nothing for this long (nothing of the old filter's is in flight), s."""
HANDOVER_MAX = 20000
"""Samples held back at most during a handover (the new subscription's, waiting for the old one's stream to
reach them): beyond, they are delivered and the handover ends (bounded memory, whatever the traffic)."""

T = TypeVar("T")


def like_pattern(run_id: str) -> str:
    """The DDS SQL LIKE pattern (unquoted) that matches the samples of every run of simulator ``run_id``."""
    return run_id.replace("%", "_") + ":%"  # '%' in an id: '_' matches it (and any one character)


def passes(want: Want, frame_id: str) -> bool:
    """Whether a filter passing ``want`` passes a sample of ``frame_id`` (DDS SQL LIKE: '%' any, '_' one char)."""
    run_id, without_id = want
    if run_id is None or (without_id and frame_id == ""):
        return True
    return _like(like_pattern(run_id)).fullmatch(frame_id) is not None


@functools.lru_cache(maxsize=16)
def _like(pattern: str) -> re.Pattern[str]:
    return re.compile("".join(".*" if c == "%" else "." if c == "_" else re.escape(c) for c in pattern), re.DOTALL)


class FilterPolicy:
    """The filter a consumer's subscription should have (see the module docstring)."""

    def __init__(self, runs: RunFilter):
        self._runs = runs
        self.opened_at = runs.foreign
        """``runs.foreign`` when the filter was last opened: a foreign sample since narrows it."""

    @property
    def runs(self) -> RunFilter:
        """The RunFilter followed (a controller whose parameters change gets a new one)."""
        return self._runs

    @runs.setter
    def runs(self, runs: RunFilter) -> None:
        self._runs, self.opened_at = runs, runs.foreign

    @property
    def foreign_seen(self) -> bool:
        """A sample the RunFilter took for foreign reached the consumer since the filter was last opened."""
        return self._runs.foreign > self.opened_at

    def initial(self) -> Want:
        """The filter at the subscription's creation."""
        return (self._runs.pinned, False) if self._runs.pinned else OPEN

    def wanted(self, now_s: float) -> Want:
        """The filter the subscription should have at wall time ``now_s``."""
        r = self._runs
        if r.pinned:  # samples without a run id are never the pinned run's
            return r.pinned, False
        if r.source and now_s - r.last_seen_s > r.silence_s:
            self.opened_at = r.foreign  # opened again: a new run narrows it only after foreign traffic
            return OPEN
        if not self.foreign_seen:
            return OPEN
        if r.source:
            return r.source, False
        if r.expected and r.source is None:  # before the run's first sample: the scenario's simulator
            return r.expected, not r.strict
        return OPEN


class Handover(Generic[T]):
    """Joins an old subscription (filter ``old``) and a new one while the first is replaced by the second.

    The old one's samples are delivered as they come.  The new one's samples the old filter passes are held
    back until the old one's stream of that writer reaches them (then each is delivered once, in sequence
    order); those it does not pass come only through the new one and are delivered at once.  :meth:`done`
    says when the old subscription may go.  A writer that appears during the handover and is matched by the
    new subscription before the old one can lose its samples from before the old one's first (the old
    stream is taken as the reference).
    """

    def __init__(self, old: Want, now_s: float):
        self.old = old
        self.last: dict[tuple[bytes, bool], int] = {}
        """(writer GID, whether the old filter passes the samples) -> the highest publication sequence number
        delivered (a writer's samples the old filter passes and those it does not are two streams)."""
        self.held: list[tuple[bytes, int, T]] = []
        self.first_new: dict[bytes, int] = {}
        """Writer GID -> the first sequence number the new subscription took of the samples the old one passes."""
        self.old_taken_s = now_s
        self.finished = False

    def _deliver(self, key: tuple[bytes, bool], seq: int, item: T, out: list[T]) -> None:
        if seq > self.last.get(key, 0):
            self.last[key] = seq
            out.append(item)

    def from_old(self, gid: bytes, seq: int, item: T, now_s: float) -> list[T]:
        """A sample taken by the old subscription: what to deliver."""
        self.old_taken_s = now_s
        out: list[T] = []
        self._deliver((gid, True), seq, item, out)
        return out + self._joined()

    def from_new(self, gid: bytes, seq: int, frame_id: str, item: T) -> list[T]:
        """A sample taken by the new subscription: what to deliver."""
        out: list[T] = []
        old = passes(self.old, frame_id)
        if self.finished or not old:  # after the join, or never the old one's
            self._deliver((gid, old), seq, item, out)
            return out
        self.first_new.setdefault(gid, seq)
        if seq > self.last.get((gid, True), 0):
            self.held.append((gid, seq, item))
        if len(self.held) > HANDOVER_MAX:
            return self.finish()
        return self._joined()

    def _joined(self) -> list[T]:
        """Everything held, once the old stream of every writer the new one took (of the samples the old filter
        passes) has reached the new one's first sample of it (ahead of the new one, or just behind)."""
        if not self.first_new or self.finished:
            return []
        if all(self.last.get((gid, True), 0) + 1 >= seq for gid, seq in self.first_new.items()):
            return self.finish()
        return []

    def finish(self) -> list[T]:
        """End the handover: everything held that was not delivered yet, in each writer's order."""
        out: list[T] = []
        for gid, seq, item in sorted(self.held, key=lambda h: (h[0], h[1])):
            self._deliver((gid, True), seq, item, out)
        self.held.clear()
        self.finished = True
        return out

    def done(self, now_s: float, new_matched_all: Callable[[], bool]) -> list[T]:
        """Whether the old subscription may go (:attr:`finished`), and what to deliver then: the streams
        joined, or the new subscription matched every writer of the old one and the old one has taken nothing
        for :data:`HANDOVER_QUIET_S`."""
        if not self.finished and now_s - self.old_taken_s >= HANDOVER_QUIET_S and new_matched_all():
            return self.finish()
        return []
