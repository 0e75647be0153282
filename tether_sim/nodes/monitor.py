"""``monitor``: flags every crossing of the local horizontal, a slack tether and a large out-of-plane angle,
and reports the libration on /diagnostics; wiring over :class:`tether_sim.protocol.monitor.Watch`.

Run alone::

    python -m tether_sim.nodes.monitor

Input: /tether/joint_states (one whole sample per message, stamp = sim time: paired by
stamp, so it works with any middleware and with a replayed bag), /tether/scenario
(omega) and, for a beads tether, /tether/segments (a slack segment is a /tether/slack event
with ``header.frame_id`` the segment's name).  Events: /tether/horizontal_crossing, /tether/slack, /tether/out_of_plane
(transient local).  A message it cannot use is ignored with a throttled warning, and so is a
sample that is not the run's own: the run is identified by the run id in ``header.frame_id``
(:mod:`tether_sim.protocol.run`), and its stamps advance along the run's schedule
(:mod:`tether_sim.protocol.monitor`); a latched ERROR stays latched until a new run starts.
Clock: none needed (every time it uses is a message stamp; its timers are steady): no /clock
subscription unless ``use_sim_time:=true`` is given, and then a /clock that is not a time is ignored
with a warning (:func:`tether_sim.nodes.stamps.guard_time_source`).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from tether_sim.nodes import qos, runner
from tether_sim.nodes.params import (
    add_parameter_callbacks,
    answer_set_parameters,
    check_update,
    declare_schema_parameters,
    schema_params,
)
from tether_sim.nodes.run_filter import RunSubscription
from tether_sim.nodes.stamps import guard_time_source, sim_time_msg, steady_clock
from tether_sim.protocol.monitor import ERROR, OK, WARN, Event, EventKind, Watch, hermite_crossings
from tether_sim.topics import JOINT_NAMES

__all__ = ["MonitorNode", "hermite_crossings", "main"]

DECLARED_NAMES = ("warn_angle_deg", "out_of_plane_warn_deg")
"""The schema parameters this node declares."""

_LEVEL = {OK: DiagnosticStatus.OK, WARN: DiagnosticStatus.WARN, ERROR: DiagnosticStatus.ERROR}
_LEVEL_NAME = {OK: "OK", WARN: "WARN", ERROR: "ERROR"}
MAX_SCENARIO_CHARS = 1_000_000
WARN_PERIOD_S = 2.0
"""Ignored messages: at most one warning per topic and kind of reason in this many seconds."""


class MonitorNode(Node):
    """Horizontal-crossing, slack and out-of-plane events (transient local) and libration diagnostics."""

    def __init__(self, follow_run_id: str | None = None, **node_kwargs: Any):
        """``follow_run_id``: watch only the runs of that simulator from the start (:meth:`follow_only`)."""
        super().__init__("monitor", **node_kwargs)
        guard_time_source(self)  # no foreign clock needed (tether_sim.nodes.stamps)
        self._values = declare_schema_parameters(self, (), names=DECLARED_NAMES)
        self.watch = Watch(math.radians(self._values["warn_angle_deg"]),
                           math.radians(self._values["out_of_plane_warn_deg"]))
        self._pubs = {t: self.create_publisher(PointStamped, t, qos.EVENT_QOS)
                      for t in (qos.CROSSING, qos.SLACK, qos.OUT_OF_PLANE)}
        self._pub_diag = self.create_publisher(DiagnosticArray, qos.DIAGNOSTICS, qos.DIAGNOSTICS_QOS)
        if follow_run_id:
            self.watch.runs.pin(follow_run_id)  # before the subscription: its filter is set at creation
        self._js = RunSubscription(self, JointState, qos.JOINT_STATES, self._on_joint_state, qos.STATE_QOS,
                                   self.watch.runs)  # DDS drops the samples of other runs (nodes/run_filter.py)
        self.create_subscription(String, qos.SCENARIO, self._on_scenario, qos.STATIC_READER_QOS)
        self.create_subscription(JointState, qos.SEGMENTS, self._on_segments, qos.STATE_QOS)
        add_parameter_callbacks(self, lambda params: answer_set_parameters(self._values, params),
                                self._after_set_parameters)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady_clock())
        self._level = OK
        self._warned_at: dict[tuple[str, str], float] = {}
        self._ignored: dict[tuple[str, str], int] = {}
        self.crossings: list[tuple[float, float, int, float]] = []
        """Crossings flagged (the latest 10000): (orbit, horizontal rad, direction, sim time s)."""

    def follow_only(self, run_id: str) -> None:
        """Watch only the runs of simulator ``run_id`` (bringup: its own), in DDS too."""
        self.watch.runs.pin(run_id)
        self._js.update()

    def _ignore(self, topic: str, reason: str) -> None:
        """A warning per topic and kind of reason at most every :data:`WARN_PERIOD_S` (one flood hides no other)."""
        key = (topic, " ".join(reason.split()[:3]))
        now = time.monotonic()
        self._ignored[key] = self._ignored.get(key, 0) + 1
        if now - self._warned_at.get(key, -math.inf) >= WARN_PERIOD_S:
            self._warned_at[key] = now
            n, self._ignored[key] = self._ignored[key], 0
            if len(self._warned_at) > 1000:  # bounded, whatever the reasons
                self._warned_at.clear()
            self.get_logger().warning(f"ignoring a message on {topic}: {reason}"
                                      + (f" ({n} like it since the last warning)" if n > 1 else ""))

    def _on_joint_state(self, msg: JointState, publisher: bytes = b"") -> None:
        """One sample from the writer with GID ``publisher`` (:class:`RunSubscription` passes it; b"": unknown)."""
        names = list(msg.name)
        idx = [(names.index(n) if n in names else -1) if names else i for i, n in enumerate(JOINT_NAMES)]

        def get(seq: Sequence[float], i: int, default: float) -> float:
            return float(seq[i]) if 0 <= i < len(seq) else default

        if idx[0] < 0 or idx[0] >= min(len(msg.position), len(msg.velocity)):
            self._ignore(qos.JOINT_STATES, f"need joint {JOINT_NAMES[0]!r} with a position and a velocity")
            return
        theta, rate = get(msg.position, idx[0], math.nan), get(msg.velocity, idx[0], math.nan)
        phi = get(msg.position, idx[1], 0.0)
        length, tension = get(msg.position, idx[2], math.nan), get(msg.effort, idx[2], math.nan)
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        events, reason = self.watch.on_sample(ns, theta, rate, phi, length, tension, run=msg.header.frame_id,
                                              now_s=time.monotonic(), publisher=publisher)
        if reason:
            self._ignore(qos.JOINT_STATES, reason)
        else:
            self._js.update()
        self._handle(events)

    def _on_segments(self, msg: JointState) -> None:
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        events, reason = self.watch.on_segments(ns, list(msg.name), list(msg.effort), list(msg.position),
                                                run=msg.header.frame_id, now_s=time.monotonic())
        if reason:
            self._ignore(qos.SEGMENTS, reason)
        self._handle(events)

    def _on_scenario(self, msg: String) -> None:
        try:
            doc = json.loads(msg.data[:MAX_SCENARIO_CHARS]) if len(msg.data) <= MAX_SCENARIO_CHARS else None
        except ValueError as exc:
            self._ignore(qos.SCENARIO, f"not JSON ({exc})")
            return
        events, reason = self.watch.on_scenario(doc, now_s=time.monotonic())
        if reason:
            self._ignore(qos.SCENARIO, reason)
        for why in self.watch.waited_ignored:  # samples that came before the scenario, judged now
            self._ignore(qos.JOINT_STATES, why)
        self._js.update()
        self._handle(events)

    def _handle(self, events: list[Event]) -> None:
        for ev in events:
            self._flag(ev)
        if self.watch.level != self._level:
            self._level = self.watch.level
            self._publish_diagnostics()

    def _flag(self, ev: Event) -> None:
        out = PointStamped()
        out.header.stamp = sim_time_msg(ev.time_s)
        out.header.frame_id = ev.segment or "orbit"  # a beads tether's slack segment: its name
        out.point.x, out.point.y, out.point.z = ev.orbit, ev.value, ev.ref
        where = f"at orbit {ev.orbit:.4f} (during orbit {math.floor(ev.orbit) + 1}), t = {ev.time_s:.1f} s"
        if ev.kind is EventKind.CROSSING:
            self._pubs[qos.CROSSING].publish(out)
            self.crossings.append((ev.orbit, ev.ref, int(ev.value), ev.time_s))
            del self.crossings[:-10000]
            self.get_logger().warning(
                f"tether crossed the local horizontal (theta = {math.degrees(ev.ref):+.0f} deg, "
                f"{'increasing' if ev.value > 0 else 'decreasing'}) {where}")
        elif ev.kind is EventKind.SLACK:
            self._pubs[qos.SLACK].publish(out)
            what = f"slack tether {ev.segment}" if ev.segment else "slack tether"
            self.get_logger().warning(f"{what} (tension {ev.value:.4g} N, length {ev.ref:.1f} m) {where}")
        else:
            self._pubs[qos.OUT_OF_PLANE].publish(out)
            self.get_logger().warning(f"out-of-plane angle {math.degrees(ev.value):+.2f} deg beyond "
                                      f"{math.degrees(ev.ref):g} deg {where}")

    def _publish_diagnostics(self) -> None:
        st, last = self.watch.status(), self.watch.last
        if st is None or last is None:  # (last is set whenever status() is not None)
            return
        level, message, values = st
        status = DiagnosticStatus(level=_LEVEL[level], name="tether_sim: libration", hardware_id="tether",
                                  message=message, values=[KeyValue(key=k, value=v) for k, v in values.items()])
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = sim_time_msg(last[0] * 1e-9)
        self._pub_diag.publish(arr)

    @property
    def level(self) -> str:
        """Current diagnostic level: OK, WARN or ERROR."""
        return _LEVEL_NAME[self.watch.level]

    def _after_set_parameters(self, params: list[Parameter[Any]]) -> None:
        """Only after the on-set check accepted the whole set: change the state."""
        if {p.name for p in params} & set(self._values):
            self._values = check_update(self._values, params)
            self.watch.warn_angle_rad = math.radians(self._values["warn_angle_deg"])
            self.watch.out_of_plane_rad = math.radians(self._values["out_of_plane_warn_deg"])


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``monitor`` (``argv`` without the program name)."""
    return runner.main("monitor", lambda _args: MonitorNode(), argv, runner.first_line(__doc__),
                       schema_params((), DECLARED_NAMES))


if __name__ == "__main__":
    raise SystemExit(main())
