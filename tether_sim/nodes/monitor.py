"""``monitor``: flags every crossing of the local horizontal and reports the libration on /diagnostics.

Run alone::

    python -m tether_sim.nodes.monitor

Pairing the samples: theta, theta_rate and Psi arrive on three std_msgs/Float64
topics without stamps, and the executor may serve them in any order (a late
start may also join the three streams at different samples).  The simulator
publishes exactly one message on each state topic per sample, from writers
created together, so the DDS publication sequence number of a message (in the
rclpy MessageInfo) is the sample number on all three topics.  The monitor keys
every message by it and only uses a sample once all three parts with the same
number are in; a part whose partners can no longer come (every topic is
delivered in order) is dropped, never paired with a neighbour.  Time and orbit
come from Psi and /tether/scenario: t = (Psi - Psi_start) / omega.

Between consecutive samples the crossing of theta = pi/2 + k pi is found on the
cubic Hermite interpolant of (Psi, theta, dtheta/dPsi) (theta_rate / omega).
"""

from __future__ import annotations

import json
import math
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64, String

from . import qos
from .params import answer_set_parameters, check_update, declare_schema_parameters, run_node, use_sim_time_by_default
from .simulator import sim_time_msg

__all__ = ["MonitorNode", "hermite_crossings", "main"]

_LEVEL_NAME = {DiagnosticStatus.OK: "OK", DiagnosticStatus.WARN: "WARN", DiagnosticStatus.ERROR: "ERROR"}


def _hermite(x0: float, y0: float, d0: float, x1: float, y1: float, d1: float, x: float) -> tuple[float, float]:
    """Cubic Hermite value and slope at ``x`` through (x0, y0, y0') and (x1, y1, y1')."""
    h = x1 - x0
    s = (x - x0) / h
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    y = h00 * y0 + h10 * h * d0 + h01 * y1 + h11 * h * d1
    dy = ((6 * s**2 - 6 * s) * y0 + (3 * s**2 - 4 * s + 1) * h * d0 + (-6 * s**2 + 6 * s) * y1
          + (3 * s**2 - 2 * s) * h * d1) / h
    return y, dy


def hermite_crossings(x0: float, y0: float, d0: float, x1: float, y1: float,
                      d1: float) -> list[tuple[float, float, int]]:
    """Crossings of y = pi/2 + k pi between two samples: list of (x, horizontal crossed, direction +-1).

    Parameters
    ----------
    x0, y0, d0, x1, y1, d1 : float
        Abscissa (Psi, rad), theta (rad) and dtheta/dPsi of both samples.
    """
    k0 = math.floor((y0 - math.pi / 2) / math.pi)
    k1 = math.floor((y1 - math.pi / 2) / math.pi)
    out = []
    step = 1 if k1 > k0 else -1
    for k in range(k0, k1, step):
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
        if dy != 0.0 and lo <= x - (y - target) / dy <= hi:
            x -= (y - target) / dy
        out.append((x, target, step))
    return out


class MonitorNode(Node):
    """Horizontal-crossing events (transient local) and libration diagnostics."""

    def __init__(self, **node_kwargs: Any):
        super().__init__("monitor", **node_kwargs)
        use_sim_time_by_default(self)
        self._values = declare_schema_parameters(self, (), names=("warn_angle_deg",))
        self._pub_cross = self.create_publisher(PointStamped, qos.CROSSING, qos.EVENT_QOS)
        self._pub_diag = self.create_publisher(DiagnosticArray, qos.DIAGNOSTICS, qos.DIAGNOSTICS_QOS)
        self.create_subscription(Float64, qos.THETA, lambda m, i: self._part(0, m, i), qos.STATE_QOS)
        self.create_subscription(Float64, qos.THETA_RATE, lambda m, i: self._part(1, m, i), qos.STATE_QOS)
        self.create_subscription(Float64, qos.PSI, lambda m, i: self._part(2, m, i), qos.STATE_QOS)
        self.create_subscription(String, qos.SCENARIO, self._on_scenario, qos.STATIC_QOS)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_timer(1.0, self._publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._parts: dict[int, list[float | None]] = {}
        self._last_seq = [0, 0, 0]
        self._done_seq = 0
        self._waiting: list[tuple[float, float, float]] = []  # complete samples before the scenario is known
        self._psi_start: float | None = None
        self._omega = 0.0
        self._prev: tuple[float, float, float] | None = None
        self._sample: tuple[float, float, float] | None = None
        self._crossings = 0
        self._max_abs = 0.0
        self._level = DiagnosticStatus.OK
        self.crossings: list[tuple[float, float, int, float]] = []
        """Every crossing flagged: (orbit, horizontal rad, direction, sim time s)."""

    # --- pairing -------------------------------------------------------------------------------------
    def _part(self, which: int, msg: Float64, info: dict) -> None:
        seq = info.get("publication_sequence_number") if isinstance(info, dict) else None
        if seq is None:  # an rmw without sequence numbers: per-topic arrival order instead
            seq = self._last_seq[which] + 1
        if seq <= self._last_seq[which]:  # a new simulator (writers restarted): start over
            self._parts.clear()
            self._last_seq = [0, 0, 0]
            self._done_seq = 0
            self._prev = None
        self._last_seq[which] = seq
        if seq <= self._done_seq:
            return
        entry = self._parts.setdefault(seq, [None, None, None])
        entry[which] = msg.data
        if None in entry:
            return
        del self._parts[seq]
        for old in [s for s in self._parts if s < seq]:  # their missing parts were skipped: never mis-pair
            del self._parts[old]
        self._done_seq = seq
        self._on_sample(entry[2], entry[0], entry[1])

    def _on_scenario(self, msg: String) -> None:
        doc = json.loads(msg.data)
        self._psi_start = float(doc["psi_start_rad"])
        self._omega = float(doc["derived"]["omega_rad_s"])
        waiting, self._waiting = self._waiting, []
        for s in waiting:
            self._on_sample(*s)

    # --- crossings and diagnostics ---------------------------------------------------------------------
    def _on_sample(self, psi: float, theta: float, rate: float) -> None:
        if self._psi_start is None:
            self._waiting.append((psi, theta, rate))
            return
        cur = (psi, theta, rate / self._omega)
        prev = self._prev
        if prev is not None and psi <= prev[0]:  # Psi went back: the simulator was reset
            prev = None
            self._crossings = 0
            self._max_abs = 0.0
        self._prev, self._sample = cur, cur
        self._max_abs = max(self._max_abs, abs(theta))
        if prev is not None:
            for x, target, direction in hermite_crossings(*prev, *cur):
                self._flag(x, target, direction)
        self._update_level()

    def _flag(self, psi: float, target: float, direction: int) -> None:
        orbit = (psi - self._psi_start) / (2 * math.pi)
        t = (psi - self._psi_start) / self._omega
        ev = PointStamped()
        ev.header.stamp = sim_time_msg(t)
        ev.header.frame_id = "orbit"
        ev.point.x, ev.point.y, ev.point.z = orbit, float(direction), target
        self._pub_cross.publish(ev)
        self._crossings += 1
        self.crossings.append((orbit, target, direction, t))
        self.get_logger().warning(
            f"tether crossed the local horizontal (theta = {math.degrees(target):+.0f} deg, "
            f"{'increasing' if direction > 0 else 'decreasing'}) at orbit {orbit:.4f} "
            f"(during orbit {math.floor(orbit) + 1}), t = {t:.1f} s")

    def _update_level(self) -> None:
        if self._crossings:
            level = DiagnosticStatus.ERROR
        elif self._sample is not None and abs(self._sample[1]) > math.radians(self._values["warn_angle_deg"]):
            level = DiagnosticStatus.WARN
        else:
            level = DiagnosticStatus.OK
        if level != self._level:
            self._level = level
            self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        if self._sample is None:
            return
        psi, theta, _ = self._sample
        t = (psi - self._psi_start) / self._omega
        status = DiagnosticStatus(level=self._level, name="tether_sim: libration", hardware_id="tether")
        status.message = {DiagnosticStatus.OK: "libration bounded",
                          DiagnosticStatus.WARN: f"|theta| above {self._values['warn_angle_deg']:g} deg",
                          DiagnosticStatus.ERROR: "tether crossed the local horizontal"}[self._level]
        status.values = [KeyValue(key="theta_deg", value=f"{math.degrees(theta):.4f}"),
                         KeyValue(key="max_abs_theta_deg", value=f"{math.degrees(self._max_abs):.4f}"),
                         KeyValue(key="orbit", value=f"{(psi - self._psi_start) / (2 * math.pi):.5f}"),
                         KeyValue(key="horizontal_crossings", value=str(self._crossings))]
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = sim_time_msg(t)
        self._pub_diag.publish(arr)

    @property
    def level(self) -> str:
        """Current diagnostic level: OK, WARN or ERROR."""
        return _LEVEL_NAME[self._level]

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        result = answer_set_parameters(self._values, params)
        if result.successful:
            self._values = check_update(self._values, params)
        return result


def main(argv: list[str] | None = None) -> int:
    """Console script ``monitor``."""
    return run_node(MonitorNode, "monitor", argv)


if __name__ == "__main__":
    raise SystemExit(main())
