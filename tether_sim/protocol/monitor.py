"""The monitor's logic, ROS-free: samples ordered by their sim-time stamp, crossings of the local horizontal,
slack tether and out-of-plane events, the diagnostic level.  Tested in milliseconds (``test/test_protocol_monitor.py``).

Pairing by stamp: one /tether/joint_states message is a whole sample (stamp = sim
time t, theta, dtheta/dt, phi, l, tension), so nothing depends on DDS sequence
numbers or on the middleware, and a replayed bag is watched like a live run.

Which samples belong to the run: the run id in ``header.frame_id``
(:mod:`tether_sim.protocol.run`): samples of another run are ignored (with the reason, for a
throttled warning), a new run of the followed simulator (a reset) starts afresh.  Within the
run a sample whose stamp is the last one's is a duplicate (ignored), one stamped beyond the
run's end (``psi_end_rad`` of the scenario) is ignored, and an earlier stamp starts a new pass
only when /tether/scenario came again since the last sample (a replay from the start or a
loop announces itself so; for a stream without run ids, an earlier stamp alone does);
otherwise it is ignored.  So foreign traffic never clears a latched ERROR, invents a crossing
or hides one.  Samples that arrive before the scenario (which gives omega) wait, at most
:data:`MAX_WAITING` of them.

A beads tether's segments (/tether/segments, one message per sample: the lengths and
elastic tensions of the run's segments, same stamp and run id as the sample) are watched
too: a segment whose tension falls to 0 is a slack event naming the segment
(:meth:`Watch.on_segments`); segments of another run or stamped at or before the last
ones taken are ignored, and so are those that come before the scenario.

Between consecutive samples the crossing of theta = pi/2 + k pi is the root of the
cubic Hermite interpolant of (t, theta, dtheta/dt); at most
:data:`MAX_CROSSINGS_PER_SAMPLE` crossings are located per pair of samples (a
diverged run that jumps across more is counted, not enumerated), so the work per
message is bounded whatever arrives.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass
from typing import Any

from tether_sim.core.physics import TWO_PI
from tether_sim.protocol.run import FOREIGN, NEW, RunFilter

__all__ = ["Event", "EventKind", "Watch", "hermite_crossings", "MAX_WAITING", "MAX_CROSSINGS_PER_SAMPLE",
           "MAX_SEGMENTS", "OK", "WARN", "ERROR"]

MAX_WAITING = 5000
MAX_CROSSINGS_PER_SAMPLE = 8
MAX_SEGMENTS = 200
"""Most segments one /tether/segments message may carry (the schema's tether_segments limit)."""
OK, WARN, ERROR = 0, 1, 2


def _hermite(x0: float, y0: float, d0: float, x1: float, y1: float, d1: float, x: float) -> tuple[float, float]:
    """Cubic Hermite value and slope at ``x`` through (x0, y0, y0') and (x1, y1, y1')."""
    h = x1 - x0
    s = (x - x0) / h
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    y = h00 * y0 + h10 * h * d0 + h01 * y1 + h11 * h * d1
    dy = ((6 * s**2 - 6 * s) * y0 + (3 * s**2 - 4 * s + 1) * h * d0 + (-6 * s**2 + 6 * s) * y1
          + (3 * s**2 - 2 * s) * h * d1) / h
    return y, dy


def hermite_crossings(x0: float, y0: float, d0: float, x1: float, y1: float, d1: float,
                      limit: int = MAX_CROSSINGS_PER_SAMPLE) -> list[tuple[float, float, int]]:
    """Crossings of y = pi/2 + k pi between two samples: list of (x, horizontal crossed, direction +-1).

    At most ``limit`` crossings (the first ones); all inputs must be finite with x1 > x0.
    """
    k0 = math.floor((y0 - math.pi / 2) / math.pi)
    k1 = math.floor((y1 - math.pi / 2) / math.pi)
    out: list[tuple[float, float, int]] = []
    step = 1 if k1 > k0 else -1
    for k in range(k0, k0 + step * min(abs(k1 - k0), limit), step):
        target = math.pi / 2 + math.pi * (k + 1 if step > 0 else k)
        lo, hi = x0, x1
        flo = y0 - target
        for _ in range(80):  # bisection on the bracket, then Newton polish
            mid = 0.5 * (lo + hi)
            fm = _hermite(x0, y0, d0, x1, y1, d1, mid)[0] - target
            if (fm > 0) == (flo > 0):
                lo, flo = mid, fm
            else:
                hi = mid
            if hi - lo < 1e-13 * max(1.0, abs(x1)):
                break
        x = 0.5 * (lo + hi)
        y, dy = _hermite(x0, y0, d0, x1, y1, d1, x)
        if dy != 0.0 and math.isfinite(dy) and lo <= x - (y - target) / dy <= hi:
            x -= (y - target) / dy
        out.append((x, target, step))
    return out


class EventKind(enum.Enum):
    """What a flagged :class:`Event` is."""

    CROSSING = "crossing"
    """theta crossed the local horizontal."""
    SLACK = "slack"
    """The tether tension reached zero."""
    OUT_OF_PLANE = "out_of_plane"
    """|phi| went beyond ``out_of_plane_warn_deg``."""


@dataclass(frozen=True)
class Event:
    """One flagged event of ``kind``, at sim time ``time_s`` (orbit ``orbit``).

    crossing: ``value`` = direction (+1 / -1), ``ref`` = horizontal crossed (rad);
    slack: ``value`` = tension (N), ``ref`` = length (m) of the tether, or of the beads tether's segment
    ``segment`` (its name, e.g. ``segment_3``; "" for the whole tether); out_of_plane: ``value`` = phi (rad),
    ``ref`` = threshold.
    """

    kind: EventKind
    time_s: float
    orbit: float
    value: float
    ref: float
    segment: str = ""


class Watch:
    """Watches one stream of samples (see the module docstring)."""

    def __init__(self, warn_angle_rad: float, out_of_plane_rad: float):
        self.warn_angle_rad = warn_angle_rad
        self.out_of_plane_rad = out_of_plane_rad
        self.omega: float | None = None
        self.end_ns: int | None = None
        """The run's last stamp (from the scenario), ns; None: unknown."""
        self.runs = RunFilter()
        """The run followed (:mod:`tether_sim.protocol.run`)."""
        self.ignored = 0
        """Samples ignored as not the run's own (another run, beyond its end, earlier than the last)."""
        self._announced = False  # a scenario came since the last sample: an earlier stamp is a new pass
        self.waiting: deque[tuple[int, tuple[float, ...], str, float, bytes]] = deque(maxlen=MAX_WAITING)
        self.events: deque[Event] = deque(maxlen=10000)
        """The latest events flagged (bounded)."""
        self.dropped_waiting = 0
        self.waited_ignored: list[str] = []
        """Why each sample that waited for the last accepted scenario was ignored (at most MAX_WAITING)."""
        self._segments_run: str | None = None  # the run whose segments are watched (None: no beads tether seen)
        self._new_run()

    def _new_run(self) -> None:
        self.last: tuple[int, tuple[float, ...]] | None = None
        self.crossings = 0
        self.crossings_skipped = 0
        self.slack = False
        self.slack_events = 0
        self.out_of_plane = False
        self.max_abs_theta = 0.0
        self.max_abs_phi = 0.0
        self.level = OK
        self._new_segments()

    def _new_segments(self) -> None:
        self.slack_segments: set[str] = set()
        """Names of the segments slack at the latest /tether/segments message."""
        self.segment_slack_events = 0
        self._segments_last_ns = -1

    # --- inputs --------------------------------------------------------------------------------------------
    def on_scenario(self, doc: Any, now_s: float = 0.0) -> tuple[list[Event], str | None]:
        """The /tether/scenario document (at wall time ``now_s``); (events of the samples that waited for it,
        reason it was refused)."""
        try:
            omega = float(doc["derived"]["omega_rad_s"])
        except (TypeError, KeyError, ValueError):
            return [], "need a JSON object with derived.omega_rad_s"
        if not (math.isfinite(omega) and omega > 0.0):
            return [], f"derived.omega_rad_s must be finite and > 0, got {omega!r}"
        run_id, number = doc.get("run_id"), doc.get("run", 0)
        if isinstance(run_id, str) and isinstance(number, int) and number >= 0 and \
                not self.runs.accepts_scenario(run_id, number, now_s):
            return [], f"scenario of another run ({run_id[:80]!r}, following {self.runs.current!r})"
        try:
            span_s = (float(doc["psi_end_rad"]) - float(doc["psi_start_rad"])) / omega
        except (TypeError, KeyError, ValueError):
            span_s = math.nan
        # the last stamp of the run, with 1 ms for the stamps' rounding (unknown: no bound)
        if isinstance(run_id, str):
            self.runs.expected = run_id
        self.end_ns = int(span_s * 1e9) + 1_000_000 if math.isfinite(span_s) and 0.0 <= span_s < 1e10 else None
        self.omega = omega
        self._announced = True
        self._segments_last_ns = -1  # a new pass (a replay from the start) may begin at t = 0 again
        events: list[Event] = []
        self.waited_ignored = []
        while self.waiting:
            stamp, values, run, at, writer = self.waiting.popleft()
            evs, why = self._use(stamp, values, run, at, writer)
            events += evs
            if why:
                self.waited_ignored.append(why)
        return events, None

    def on_sample(self, stamp_ns: int, theta: float, rate: float, phi: float = 0.0, length: float = math.nan,
                  tension: float = math.nan, run: str = "", now_s: float = 0.0, publisher: bytes = b""
                  ) -> tuple[list[Event], str | None]:
        """One sample of run ``run`` (its frame_id) at wall time ``now_s`` from writer ``publisher`` (its GID);
        (events, reason it was ignored or None)."""
        if not (math.isfinite(theta) and math.isfinite(rate) and math.isfinite(phi)) or stamp_ns < 0:
            return [], f"sample at {stamp_ns} ns is not finite (theta {theta!r}, rate {rate!r}, phi {phi!r})"
        values = (theta, rate, phi, length, tension)
        if self.omega is None:
            if len(self.waiting) == self.waiting.maxlen:
                self.dropped_waiting += 1
            self.waiting.append((stamp_ns, values, run, now_s, publisher))
            return [], None
        return self._use(stamp_ns, values, run, now_s, publisher)

    def on_segments(self, stamp_ns: int, names: list[str], tensions_n: list[float], lengths_m: list[float],
                    run: str = "", now_s: float = 0.0) -> tuple[list[Event], str | None]:
        """One /tether/segments message of run ``run``; (slack events of segments newly slack, why it was ignored)."""
        if self.omega is None:
            return [], "segments before /tether/scenario (omega unknown)"
        if not (len(names) == len(tensions_n) == len(lengths_m) and 0 < len(names) <= MAX_SEGMENTS):
            return [], (f"need 1 to {MAX_SEGMENTS} names with one length and one effort each, got {len(names)} "
                        f"names, {len(lengths_m)} positions, {len(tensions_n)} efforts")
        if not all(math.isfinite(v) for v in (*tensions_n, *lengths_m)) or stamp_ns < 0:
            return [], f"segments at {stamp_ns} ns are not finite"
        if self.runs.classify(run, now_s)[0] == FOREIGN:
            return [], f"segments of run {run[:80]!r}, not the followed run ({self.runs.current!r})"
        if run != self._segments_run:
            self._segments_run = run
            self._new_segments()
        if stamp_ns <= self._segments_last_ns:
            return [], None  # a duplicate or an earlier message
        self._segments_last_ns = stamp_ns
        t = stamp_ns * 1e-9
        slack = {n for n, v in zip(names, tensions_n) if not v > 0.0}
        events = [Event(EventKind.SLACK, t, t * self.omega / TWO_PI, float(v), float(ln), n)
                  for n, v, ln in zip(names, tensions_n, lengths_m) if n in slack and n not in self.slack_segments]
        self.slack_segments = slack
        self.segment_slack_events += len(events)
        self.events.extend(events)
        if events and self.last is not None:
            self.level = self._level(self.last[1][0])
        return events, None

    # --- the watch -----------------------------------------------------------------------------------------
    def _use(self, stamp: int, values: tuple[float, ...], run: str = "",
             now_s: float = 0.0, publisher: bytes = b"") -> tuple[list[Event], str | None]:
        assert self.omega is not None
        verdict, why = self.runs.classify(run, now_s, publisher)
        if verdict == FOREIGN:
            self.ignored += 1
            return [], why
        if self.end_ns is not None and stamp > self.end_ns:
            self.ignored += 1
            return [], f"sample stamped {stamp} ns, beyond the run's end ({self.end_ns} ns): not this run's"
        if verdict == NEW and self.last is not None:
            self._new_run()  # a reset of the followed simulator, or another run once this one went silent
        elif self.last is not None:
            if stamp == self.last[0]:
                return [], None  # a duplicate
            if stamp < self.last[0]:
                if not (self._announced or self.runs.source == ""):
                    self.ignored += 1
                    return [], (f"sample stamped {stamp} ns, before the run's last one ({self.last[0]} ns): not "
                                "this run's (a new pass announces itself with /tether/scenario)")
                self._new_run()  # a replay from the start, a loop
        self.runs.follow(run, now_s, publisher)
        self._announced = False
        theta, rate, phi, length, tension = values
        t = stamp * 1e-9
        orbit = t * self.omega / TWO_PI
        events: list[Event] = []
        prev, self.last = self.last, (stamp, values)
        if prev is not None:
            t0 = prev[0] * 1e-9
            th0, r0 = prev[1][0], prev[1][1]
            k0 = math.floor((th0 - math.pi / 2) / math.pi)
            k1 = math.floor((theta - math.pi / 2) / math.pi)
            self.crossings_skipped += max(0, abs(k1 - k0) - MAX_CROSSINGS_PER_SAMPLE)
            for x, target, direction in hermite_crossings(t0, th0, r0, t, theta, rate):
                events.append(Event(EventKind.CROSSING, x, x * self.omega / TWO_PI, float(direction), target))
            self.crossings += abs(k1 - k0)
        slack = math.isfinite(tension) and tension <= 0.0
        if slack and not self.slack:
            events.append(Event(EventKind.SLACK, t, orbit, tension, length))
            self.slack_events += 1
        self.slack = slack
        oop = abs(phi) > self.out_of_plane_rad
        if oop and not self.out_of_plane:
            events.append(Event(EventKind.OUT_OF_PLANE, t, orbit, phi, self.out_of_plane_rad))
        self.out_of_plane = oop
        self.max_abs_theta = max(self.max_abs_theta, abs(theta))
        self.max_abs_phi = max(self.max_abs_phi, abs(phi))
        self.events.extend(events)
        self.level = self._level(theta)
        return events, None

    def _level(self, theta: float) -> int:
        if self.crossings or self.slack_events or self.segment_slack_events:
            return ERROR
        if abs(theta) > self.warn_angle_rad or self.out_of_plane:
            return WARN
        return OK

    def status(self) -> tuple[int, str, dict[str, str]] | None:
        """(level, message, values) of the latest sample, or None before the first."""
        if self.last is None or self.omega is None:
            return None
        t = self.last[0] * 1e-9
        theta, _r, phi, length, tension = self.last[1]
        msg = {OK: "libration bounded",
               WARN: (f"|phi| above {math.degrees(self.out_of_plane_rad):g} deg" if self.out_of_plane else
                      f"|theta| above {math.degrees(self.warn_angle_rad):g} deg"),
               ERROR: ("tether crossed the local horizontal" if self.crossings else "slack tether (tension <= 0)"
                       if self.slack_events else "slack tether segment (tension <= 0)")
               }[self.level]
        values = {"theta_deg": f"{math.degrees(theta):.4f}",
                  "max_abs_theta_deg": f"{math.degrees(self.max_abs_theta):.4f}",
                  "phi_deg": f"{math.degrees(phi):.4f}", "max_abs_phi_deg": f"{math.degrees(self.max_abs_phi):.4f}",
                  "length_m": f"{length:.3f}", "tension_n": f"{tension:.6g}",
                  "orbit": f"{t * self.omega / TWO_PI:.5f}", "horizontal_crossings": str(self.crossings),
                  "slack_events": str(self.slack_events)}
        if self._segments_run is not None:  # a beads tether
            values["slack_segment_events"] = str(self.segment_slack_events)
            values["slack_segments"] = ",".join(sorted(self.slack_segments, key=lambda n: (len(n), n)))
        return self.level, msg, values

