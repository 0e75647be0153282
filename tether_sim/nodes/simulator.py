"""``simulator``: steps Eq. (1) in lockstep with the density source and publishes the state (the time authority).

Run alone::

    python -m tether_sim.nodes.simulator --ros-args --params-file msg_configs/paper_fig4.yaml

Lockstep exchange with the density source (stop-and-wait, one request open at a time):

1. For the next step of the library schedule (:meth:`Stepper.peek`) the simulator
   publishes a request on ``/atmosphere/density_request`` (geometry_msgs/PointStamped:
   ``point.x`` = Psi at the step start, rad; ``point.y`` = Psi at the step end, rad;
   ``point.z`` = request number, unique per simulator; ``header.stamp`` = sim time of
   the step start; ``header.frame_id`` = ``"orbit"``).
2. A density source answers with one std_msgs/Float64 on ``/atmosphere/density``
   (kg/m^3 at the step's midpoint, ``(point.x + point.y) / 2``).  The first reply
   that arrives while the request is open is the density of that step; replies that
   arrive when no request is open are ignored, so nothing is ever integrated with a
   stale rho.
3. The step is integrated with that rho, the state is published, then the next
   request goes out.

Both topics are reliable and volatile: a source that starts late or restarts sees
only requests sent after it connected.  While a request stays open the simulator
re-sends it (same number) every 0.25 s and at once when a new subscriber appears,
warns after ``density_timeout_s`` and holds; it resumes with the first reply of the
new source.  A source answers each request number of a given simulator once, so a
re-send never produces a second reply (see ``density_model``).  Because the
density of a step is that at its midpoint and the schedule is the library's, the
day/night switch lands exactly where :meth:`Simulation.run` puts it, and the
result does not depend on load, executor or process layout.

Control requests (pause, reset, new physics parameters) apply at a step boundary:
the open request is answered first (and its reply discarded on reset).
"""

from __future__ import annotations

import json
import math
import time
from typing import Any

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped, Vector3Stamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

from .. import kernels
from ..simulation import Simulation
from . import qos
from .params import (
    GROUPS, answer_set_parameters, check_update, declare_schema_parameters, json_safe, run_node,
    warn_unknown_overrides,
)

__all__ = ["SimulatorNode", "sim_time_msg", "count_steps", "main"]

RESEND_S = 0.25
"""Re-send period of an unanswered density request, s (wall clock)."""
WATCHDOG_S = 0.05
"""Period of the wait watchdog (re-send, warn), s (steady clock)."""
RUNTIME = {"realtime_factor", "publish_every", "density_timeout_s", "autostart", "warn_angle_deg"}
"""Parameters that take effect at once; all others at the next reset."""


def sim_time_msg(t_s: float) -> Time:
    """builtin_interfaces/Time for a simulated time ``t_s`` >= 0, s."""
    ns = int(round(t_s * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def count_steps(sim: Simulation) -> int:
    """Number of integration steps of ``sim`` (the library schedule)."""
    psi, n = sim.psi_start, 0
    while psi < sim.psi_end - kernels.SNAP:
        b, k = kernels.arc_steps(psi, sim.psi_end, sim.psi1, sim.step_rad)
        psi, n = b, n + k
    return n


class SimulatorNode(Node):
    """The libration simulator: all schema parameters, state topics, /clock, pause/resume/reset."""

    def __init__(self, **node_kwargs: Any):
        super().__init__("simulator", **node_kwargs)
        self._values = declare_schema_parameters(self, GROUPS, build=Simulation)
        warn_unknown_overrides(self)
        self._sim = Simulation(self._values)
        self._stepper = self._sim.stepper()
        self._physics_dirty = False
        self._run = 0

        self._pub_theta = self.create_publisher(Float64, qos.THETA, qos.STATE_QOS)
        self._pub_rate = self.create_publisher(Float64, qos.THETA_RATE, qos.STATE_QOS)
        self._pub_psi = self.create_publisher(Float64, qos.PSI, qos.STATE_QOS)
        self._pub_drag = self.create_publisher(Vector3Stamped, qos.DRAG, qos.STATE_QOS)
        self._pub_clock = self.create_publisher(ClockMsg, qos.CLOCK, qos.CLOCK_QOS)
        self._pub_scenario = self.create_publisher(String, qos.SCENARIO, qos.STATIC_QOS)
        self._pub_request = self.create_publisher(PointStamped, qos.DENSITY_REQUEST, qos.REQUEST_QOS)
        self.create_subscription(Float64, qos.DENSITY, self._on_density, qos.DENSITY_QOS)
        self.create_service(Trigger, "~/pause", self._srv_pause)
        self.create_service(Trigger, "~/resume", self._srv_resume)
        self.create_service(Trigger, "~/reset", self._srv_reset)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)

        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(WATCHDOG_S, self._watchdog, clock=self._steady)
        self.create_timer(1.0, self._check_sources, clock=self._steady)
        self._many_sources = False
        self._request_id = 0
        self._open: PointStamped | None = None  # the request waiting for its density
        self._open_since = 0.0
        self._last_send = 0.0
        self._last_warn = 0.0
        self._warned = False
        self._subscribers = 0
        self._pace_timer = None
        self._reset_pending = False
        self._running = bool(self._values["autostart"])
        self._anchor()
        self._publish_scenario()
        self.get_logger().info(
            f"{self._describe()}; {'stepping' if self._running else 'paused (autostart false): call ~/resume'}")
        self._request_next()

    @property
    def done(self) -> bool:
        """True once the run is complete (until a reset)."""
        return self._stepper.done and self._open is None and self._pace_timer is None

    @property
    def stepper(self):
        """The core stepper (state of the run)."""
        return self._stepper

    # --- helpers -------------------------------------------------------------------------------
    def _describe(self) -> str:
        p = self._values
        return (f"run {self._run}: {p['orbits']:g} orbits, step <= {p['step_deg']:g} deg "
                f"({count_steps(self._sim)} steps), density model {p['density_model']}, "
                f"realtime_factor {p['realtime_factor']:g}")

    def _anchor(self) -> None:
        """Restart realtime pacing from the current state (start, resume, factor change, after a hold)."""
        self._anchor_wall = time.monotonic()
        self._anchor_sim = self._stepper.time_s

    def _publish_scenario(self) -> None:
        sim = self._sim
        doc = {
            "run": self._run,
            "parameters": json_safe(self._values),
            "derived": json_safe(sim.summary()),
            "psi_start_rad": sim.psi_start,
            "psi_end_rad": sim.psi_end,
            "theta_start_rad": sim.theta_start,
            "theta_rate_start_rad_s": sim.theta_prime_start * sim.config.omega_rad_s,
            "steps": count_steps(sim),
            "frame_id": "lvlh",
        }
        self._pub_scenario.publish(String(data=json.dumps(doc)))

    # --- the lockstep exchange -------------------------------------------------------------------
    def _request_next(self) -> None:
        """Send the density request of the next step, unless paused, done, busy or a reset is due."""
        if self._open is not None or self._pace_timer is not None:
            return
        if self._reset_pending:
            self._apply_reset()
        if not self._running or self._stepper.done:
            return
        psi_a, psi_b = self._stepper.peek()
        self._request_id += 1
        req = PointStamped()
        req.header.stamp = sim_time_msg(self._stepper.time_s)
        req.header.frame_id = "orbit"
        req.point.x, req.point.y, req.point.z = psi_a, psi_b, float(self._request_id)
        self._open = req
        self._open_since = self._last_send = time.monotonic()
        self._pub_request.publish(req)

    def _on_density(self, msg: Float64) -> None:
        if self._open is None:
            return  # nobody asked: a free-running source between steps, or a late duplicate
        rho = msg.data
        if not math.isfinite(rho) or rho < 0.0:
            self.get_logger().warning(f"ignoring density {rho!r} kg/m^3 on {qos.DENSITY}: need a finite value >= 0",
                                   throttle_duration_sec=1.0)
            return
        if self._warned:
            self.get_logger().info(f"density source is back after {time.monotonic() - self._open_since:.1f} s: "
                                   f"resuming at step {self._stepper.steps + 1}")
            self._warned = False
            self._anchor()
        self._open = None
        if self._reset_pending:
            self._request_next()  # applies the reset; this reply belonged to the old run
            return
        rho_used = rho
        self._stepper.advance(rho)
        rtf = self._values["realtime_factor"]
        if rtf > 0.0:
            due = self._anchor_wall + (self._stepper.time_s - self._anchor_sim) / rtf - time.monotonic()
            if due > 1e-4:
                self._pace_timer = self.create_timer(due, lambda: self._paced(rho_used), clock=self._steady)
                return
        self._finish_step(rho_used)

    def _paced(self, rho: float) -> None:
        if self._pace_timer is not None:
            self.destroy_timer(self._pace_timer)
            self._pace_timer = None
        self._finish_step(rho)

    def _finish_step(self, rho: float) -> None:
        st = self._stepper
        if st.steps % self._values["publish_every"] == 0 or st.done:
            self._publish_state(rho)
        if st.done:
            self.get_logger().info(f"run {self._run} complete: {st.steps} steps, t = {st.time_s:.1f} s, "
                                   f"theta = {math.degrees(st.theta):.3f} deg")
        self._request_next()

    def _publish_state(self, rho: float) -> None:
        """One message on each state topic (always all of them, so their sequence numbers stay aligned)."""
        st, cfg = self._stepper, self._sim.config
        stamp = sim_time_msg(st.time_s)
        # /clock first: a recorder (or any sim-time consumer) then stamps this sample with its own time
        self._pub_clock.publish(ClockMsg(clock=stamp))
        self._pub_theta.publish(Float64(data=st.theta))
        self._pub_rate.publish(Float64(data=st.theta_prime * cfg.omega_rad_s))
        self._pub_psi.publish(Float64(data=st.psi))
        drag = Vector3Stamped()
        drag.header.stamp = stamp
        drag.header.frame_id = "lvlh"
        drag.vector.x = -cfg.drag_force_n(rho)  # opposes the orbital velocity (+x); y = z = 0 in plane
        self._pub_drag.publish(drag)

    def _watchdog(self) -> None:
        """While a request is open: re-send it, warn when the source is gone (hold, never a stale rho)."""
        if self._open is None:
            return
        now = time.monotonic()
        subs = self._pub_request.get_subscription_count()
        if subs > self._subscribers or now - self._last_send >= RESEND_S:
            self._last_send = now
            self._pub_request.publish(self._open)
        self._subscribers = subs
        waited = now - self._open_since
        timeout = self._values["density_timeout_s"]
        if waited >= timeout and now - self._last_warn >= timeout:
            self._last_warn = now
            self._warned = True
            self.get_logger().warning(
                f"no density on {qos.DENSITY} for step {self._stepper.steps + 1} (Psi = {self._open.point.x:.6f} "
                f"rad) for {waited:.1f} s: holding until a density source answers "
                f"({self.count_publishers(qos.DENSITY)} publishers)")

    def _check_sources(self) -> None:
        """Warn once when more than one node publishes densities (replies are matched by order)."""
        n = self.count_publishers(qos.DENSITY)
        if n > 1 and not self._many_sources:
            self.get_logger().warning(
                f"{n} publishers on {qos.DENSITY}: the first reply to a request is taken as its density, so run "
                "one density source at a time")
        self._many_sources = n > 1

    # --- services ----------------------------------------------------------------------------------
    def _status(self) -> str:
        st = self._stepper
        return (f"run {self._run}, step {st.steps}, orbit {(st.psi - self._sim.psi_start) / kernels.TWO_PI:.4f}, "
                f"t = {st.time_s:.1f} s" + (", done" if st.done else ""))

    def _srv_pause(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        self._running = False
        res.success = True
        res.message = "paused at " + self._status() + (" (the open step completes first)" if self._open else "")
        return res

    def _srv_resume(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        was = self._running
        self._running = True
        self._anchor()
        self._request_next()
        res.success = True
        res.message = ("already running: " if was else "resumed at ") + self._status()
        return res

    def _srv_reset(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        self._reset_pending = True
        if self._open is None and self._pace_timer is None:
            self._request_next()
            res.message = "reset: " + self._status()
        else:
            res.message = "reset pending: applies when the open step's density arrives"
        res.success = True
        return res

    def _apply_reset(self) -> None:
        self._reset_pending = False
        if self._physics_dirty:
            self._sim = Simulation(self._values)
            self._stepper = self._sim.stepper()
            self._physics_dirty = False
        else:
            self._stepper.reset()
        self._run += 1
        self._anchor()
        self._publish_scenario()
        self.get_logger().info("reset: " + self._describe())

    # --- parameters --------------------------------------------------------------------------------
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        return answer_set_parameters(self._values, params, build=Simulation)

    def _after_set_parameters(self, params: list[Parameter]) -> None:
        self._values = check_update(self._values, params, build=None)
        names = {p.name for p in params} & set(self._values)
        if names - RUNTIME:
            self._physics_dirty = True
            self.get_logger().info(f"{', '.join(sorted(names - RUNTIME))} changed: applies at the next reset")
        if "realtime_factor" in names:
            self._anchor()
        if "autostart" in names and self._stepper.steps == 0 and self._values["autostart"] and not self._running:
            self._running = True
            self._request_next()


def main(argv: list[str] | None = None) -> int:
    """Console script ``simulator``."""
    return run_node(SimulatorNode, "simulator", argv)


if __name__ == "__main__":
    raise SystemExit(main())
