"""What identifies a run, ROS-free: the run id every sample of /tether/joint_states carries.

The simulator stamps each JointState with ``header.frame_id = "<run_id>:<n>"``: ``run_id`` is
the simulator's own id (``<node name>#<8 hex digits>``, fresh per process, the id its density
requests carry), ``n`` the run number (0, then +1 at every reset).  /tether/scenario carries
the same two values (``run_id``, ``run``).  A consumer (monitor, controller) follows one run:

* the first run it sees, or the one it is pinned to (:meth:`RunFilter.pin`: bringup pins its
  own simulator, so a node left on the domain by another launch is never followed), or the
  one the accepted /tether/scenario names (:attr:`RunFilter.expected`);
* the same ``run_id`` with a higher ``n`` is a reset of that simulator: a new run, at once;
* another ``run_id``, or an earlier ``n``, is foreign (a second simulator, a replayed bag, a
  hostile publisher) and ignored, until the followed run has been silent for
  :data:`RUN_SILENCE_S` (a restarted simulator, a replay after the run ended: then followed);
* within a run, stamps advance along the run's schedule: not beyond the run's end, and a stamp
  earlier than the last one is no sample of this run (the consumers say what they do with it);
* the publisher: the middleware's GID of the writer whose sample started the followed run (the
  consumers pass ``publisher_gid`` of the take's message info).  A sample with the followed
  run's id from another writer is foreign (a copy of the run id) until the followed run has been
  silent for :data:`RUN_SILENCE_S` (a replay of its bag after it ended is then followed).  The
  GID is assigned by the middleware, so a ROS publisher cannot take another's; the first writer
  seen is trusted (a copy published before the run's first sample would be followed instead).

A sample with an empty frame_id (a bag recorded before run ids, a third-party publisher) is
the run ``""``, the weakest identity: followed only while no sample with a run id has come
(a run id takes over from it at once), and foreign once a run with an id is followed; a
``strict`` filter (the controller's: it closes the loop, it never watches an old bag) takes
it as foreign as soon as a scenario named a run id.
"""

from __future__ import annotations

import math

__all__ = ["RunFilter", "run_frame_id", "split_run", "RUN_SILENCE_S", "SAME", "NEW", "FOREIGN"]

RUN_SILENCE_S = 5.0
"""Wall time without a sample of the followed run after which another run may be followed, s."""

SAME, NEW, FOREIGN = "same", "new", "foreign"


def run_frame_id(run_id: str, number: int) -> str:
    """The ``header.frame_id`` of the samples of run ``number`` of simulator ``run_id``."""
    return f"{run_id}:{int(number)}"


def split_run(frame_id: str) -> tuple[str, int]:
    """(run_id, run number) of a frame_id; one without a ``:<digits>`` tail is (frame_id, -1): never a run
    number of a simulator, so the bare run id of a run is not taken for its run 0."""
    source, sep, tail = frame_id.rpartition(":")
    if sep and tail.isdigit() and len(tail) < 19:
        return source, int(tail)
    return frame_id, -1


class RunFilter:
    """Which run a consumer follows (see the module docstring)."""

    def __init__(self, silence_s: float = RUN_SILENCE_S, strict: bool = False):
        self.silence_s = silence_s
        self.strict = strict
        self.source: str | None = None
        self.number = -1
        self.pinned: str | None = None
        self.expected: str | None = None
        """The run_id the scenario names: before a run is followed, samples of another run_id are foreign."""
        self.last_seen_s = -math.inf
        self.publisher = b""
        """The GID of the followed run's writer (b"": not known)."""
        self.foreign = 0
        """How many samples :meth:`classify` took for foreign (a consumer's DDS filter narrows after one)."""

    @property
    def current(self) -> str:
        """The frame_id of the followed run ('' before the first)."""
        return run_frame_id(self.source, self.number) if self.source else ""

    def pin(self, run_id: str) -> None:
        """Follow only the runs of simulator ``run_id``."""
        self.pinned = run_id

    def classify(self, frame_id: str, now_s: float, publisher: bytes = b"") -> tuple[str, str | None]:
        """(SAME | NEW | FOREIGN, why it is foreign) for a sample of run ``frame_id`` at wall time ``now_s`` from
        the writer with GID ``publisher`` (b"": not known)."""
        verdict, why = self._classify(frame_id, now_s)
        if (verdict != FOREIGN and publisher and self.publisher and publisher != self.publisher and self.source
                and split_run(frame_id)[0] == self.source and now_s - self.last_seen_s <= self.silence_s):
            verdict, why = FOREIGN, (f"sample of run {frame_id[:80]!r} from another writer "
                                     f"({publisher.hex()[:32]}) than the run's: a copy of its run id on this domain?")
        if verdict == FOREIGN:
            self.foreign += 1
        return verdict, why

    def _classify(self, frame_id: str, now_s: float) -> tuple[str, str | None]:
        src, n = split_run(frame_id)
        shown = frame_id[:80] if frame_id else "(no run id)"
        if self.pinned is not None and src != self.pinned:
            return FOREIGN, f"sample of run {shown!r}, not of this launch's simulator ({self.pinned!r})"
        if not self.source:  # nothing followed yet, or only samples without a run id
            if (src or self.strict) and self.expected is not None and src != self.expected and self.pinned is None:
                return FOREIGN, f"sample of run {shown!r}, not of the scenario's simulator ({self.expected[:80]!r})"
            if self.source == "" and not src:
                return SAME, None
            return NEW, None
        if not src:
            return FOREIGN, f"sample without a run id (following {self.current!r}): another publisher on the domain?"
        if src == self.source:
            if n == self.number:
                return SAME, None
            if n > self.number:
                return NEW, None
            return FOREIGN, f"sample of the earlier run {shown!r} (following {self.current!r})"
        if self.pinned is None and now_s - self.last_seen_s > self.silence_s:
            return NEW, None
        return FOREIGN, (f"sample of another run {shown!r} (following {self.current or '(no run id)'!r}): "
                         "another publisher of the run's topics on this domain?")

    def accepts_scenario(self, run_id: str, number: int, now_s: float) -> bool:
        """Whether a /tether/scenario of (``run_id``, ``number``) describes the followed run (or the next one)."""
        if not self.source:  # nothing followed, or a stream without run ids: its scenario cannot be told apart
            return self.pinned is None or run_id == self.pinned
        return self.classify(run_frame_id(run_id, number), now_s)[0] != FOREIGN

    def follow(self, frame_id: str, now_s: float, publisher: bytes = b"") -> None:
        """A sample of ``frame_id`` from writer ``publisher`` was taken (after :meth:`classify` said SAME or
        NEW)."""
        self.source, self.number = split_run(frame_id)
        self.last_seen_s = now_s
        if publisher:
            self.publisher = publisher
