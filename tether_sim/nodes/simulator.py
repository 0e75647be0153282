"""``simulator``: steps the libration and publishes the state (the time authority); wiring over
:class:`tether_sim.protocol.simulator.Lockstep`, which holds every protocol decision (see its docstring).

Run alone (its own density model, paced so one orbit takes about 5 s)::

    python -m tether_sim.nodes.simulator --ros-args --params-file msg_configs/paper_fig4.yaml

Density exchange (``density_source`` external, or auto with a source on the graph):
a geometry_msgs/PointStamped request on ``/atmosphere/density_request`` (``point.x`` /
``point.y`` = Psi at the step start / end, rad; ``point.z`` = request number;
``header.stamp`` = sim time of the step start; ``header.frame_id`` = this simulator's
run id), answered by one PointStamped on ``/atmosphere/density_stamped`` that copies
the header and the number (``point.x`` = rho kg/m^3 at the step midpoint, ``point.y`` =
midpoint Psi).  Only the reply to the open request of this simulator drives a step.
Every /tether/joint_states sample carries the run identity ``header.frame_id =
"<run_id>:<run number>"`` (:mod:`tether_sim.protocol.run`; /tether/scenario carries both too),
so the monitor and the controller follow this run and ignore any other publisher's samples.
With the internal model the simulator publishes the same density topics itself.
"""

from __future__ import annotations

import json
import math
import time
import uuid
from collections.abc import Sequence
from typing import Any

from geometry_msgs.msg import Point, PointStamped, Pose, PoseArray, Vector3Stamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64, String
from std_srvs.srv import Trigger

from tether_sim.core.physics import TWO_PI
from tether_sim.core.results import SlackEvent
from tether_sim.core.simulation import Simulation
from tether_sim.core.stepper import Stepper
from tether_sim.errors import TetherSimError
from tether_sim.nodes import qos, runner
from tether_sim.nodes.params import (
    GROUPS,
    add_parameter_callbacks,
    answer_set_parameters,
    check_update,
    declare_schema_parameters,
    schema_params,
    warn_unknown_overrides,
)
from tether_sim.nodes.stamps import guard_time_source, sim_time_msg, stamp_ns, steady_clock
from tether_sim.protocol.joint_state import joint_state_values
from tether_sim.protocol.run import run_frame_id
from tether_sim.protocol.scene import FRAME as ORBIT_FRAME
from tether_sim.protocol.scene import to_orbit_frame
from tether_sim.protocol.simulator import ActionKind, Lockstep, LockstepConfig, Request, scenario_document
from tether_sim.topics import JOINT_NAMES, segment_names

__all__ = ["SimulatorNode", "sim_time_msg", "stamp_ns", "build", "main"]  # stamps re-exported

DECLARED_NAMES = ("controller_max_reel_rate_m_s",)
"""Declared beside the groups: the simulator refuses reel-rate commands beyond the controller's limit."""

WATCHDOG_S = 0.05
"""Period of the graph / re-send / timeout check, s (steady clock)."""
SLICE_S = 0.02
"""At full speed the simulator yields to the executor after this much stepping, s."""
RUNTIME = {"realtime_factor", "publish_every", "density_timeout_s", "command_timeout_s", "autostart", "warn_angle_deg",
           "out_of_plane_warn_deg", "density_source", "start_wait_s", "start_timeout_s", "wait_for_subscribers"}
"""Parameters that take effect at once; all others at the next reset."""


def build(values: dict[str, Any]) -> Simulation:
    """The full check of a value set (the run must be possible), as at start and on every parameter change."""
    from tether_sim.errors import ParameterError

    f = values.get("realtime_factor", 0.0)
    if 0.0 < f < 1e-3:
        raise ParameterError("realtime_factor", f"must be 0 (full speed) or >= 0.001, got {f:g}")
    return Simulation(values)


class SimulatorNode(Node):
    """The libration simulator: all schema parameters, state topics, /clock, pause/resume/reset."""

    def __init__(self, **node_kwargs: Any):
        super().__init__("simulator", **node_kwargs)
        guard_time_source(self)  # /clock with use_sim_time:=true (tether_sim.nodes.stamps)
        # controller_max_reel_rate_m_s: the simulator refuses commands beyond the controller's limit
        self._values = declare_schema_parameters(self, GROUPS, names=DECLARED_NAMES, build=build)
        warn_unknown_overrides(self)
        self._sim = Simulation(self._values)
        self._stepper = self._sim.stepper()
        self._physics_dirty = False
        self._failed = False
        self._run = 0
        self._rho = self._sim.model.density(self._sim.psi_start)  # for the initial sample's drag (internal model)
        self._command: float | None = None
        pub = self.create_publisher
        self._pubs = {n: pub(t, n, q) for n, t, q in (
            (qos.JOINT_STATES, JointState, qos.STATE_QOS), (qos.THETA, Float64, qos.STATE_QOS),
            (qos.THETA_RATE, Float64, qos.STATE_QOS), (qos.PSI, Float64, qos.STATE_QOS),
            (qos.DRAG, Vector3Stamped, qos.STATE_QOS), (qos.CLOCK, ClockMsg, qos.CLOCK_QOS),
            (qos.SCENARIO, String, qos.STATIC_QOS), (qos.DENSITY_REQUEST, PointStamped, qos.REQUEST_QOS))}
        self._bead_writers()
        self.create_subscription(PointStamped, qos.DENSITY_STAMPED, self._on_density, qos.DENSITY_QOS)
        self.create_subscription(JointState, qos.REEL_RATE_CMD, self._on_command, qos.STATE_QOS)
        for name, cb in (("pause", self._srv_pause), ("resume", self._srv_resume), ("reset", self._srv_reset)):
            self.create_service(Trigger, "~/" + name, cb)
        add_parameter_callbacks(self, lambda params: answer_set_parameters(self._values, params, build=build),
                                self._after_set_parameters)
        self._steady = steady_clock()
        self._wake = self.create_timer(1.0, self._woken, clock=self._steady)
        self._wake.cancel()
        self._kick = self.create_guard_condition(self._pump)
        v = self._values
        self.run_id = f"{self.get_fully_qualified_name()}#{uuid.uuid4().hex[:8]}"
        self.lock = Lockstep(self.run_id, time.monotonic(), LockstepConfig.from_values(v), running=bool(v["autostart"]))
        self._publish_scenario()
        self.get_logger().info(f"{self._describe()}; "
                               + ("starting" if v["autostart"] else "paused (autostart false): call ~/resume"))
        self.create_timer(WATCHDOG_S, self._watchdog, clock=self._steady)

    @property
    def done(self) -> bool:
        """True once the run is complete or stopped (until a reset)."""
        return self._stepper.done or self._failed

    @property
    def stepper(self) -> Stepper:
        """The library stepper the node drives."""
        return self._stepper

    # --- helpers -------------------------------------------------------------------------------------------
    def _describe(self) -> str:
        p = self._values
        return (f"run {self._run}: {p['orbits']:g} orbits, step <= {p['step_deg']:g} deg "
                f"({self._sim.schedule.n_steps} steps), density model {p['density_model']}, "
                f"realtime_factor {p['realtime_factor']:g}, density_source {p['density_source']}")

    def _bead_writers(self) -> None:
        """/tether/beads and /tether/segments exist while the run's tether is beads (a rigid run has no such writer)."""
        for name, kind in ((qos.BEADS, PoseArray), (qos.SEGMENTS, JointState)):
            if self._stepper.beads is not None and name not in self._pubs:
                self._pubs[name] = self.create_publisher(kind, name, qos.STATE_QOS)
            elif self._stepper.beads is None and name in self._pubs:
                self.destroy_publisher(self._pubs.pop(name))

    def _publish_beads(self, stamp: Any, frame_id: str) -> None:
        """The bead shape in orbit_frame and the segments' lengths and tensions of the sample at ``stamp``."""
        st = self._stepper
        shape = PoseArray()
        shape.header.stamp, shape.header.frame_id = stamp, ORBIT_FRAME
        shape.poses = [Pose(position=Point(x=x, y=y, z=z)) for x, y, z in to_orbit_frame(st.psi, st.bead_positions_m)]
        self._pubs[qos.BEADS].publish(shape)
        seg = JointState(name=segment_names(len(st.segment_tensions_n)))
        seg.header.stamp, seg.header.frame_id = stamp, frame_id
        seg.position = [float(v) for v in st.segment_lengths_m]
        seg.effort = [float(v) for v in st.segment_tensions_n]
        self._pubs[qos.SEGMENTS].publish(seg)

    def _publish_scenario(self) -> None:
        doc = scenario_document(self._sim, self._values, self._run, self.run_id)
        self._pubs[qos.SCENARIO].publish(String(data=json.dumps(doc)))

    def _next_step(self) -> tuple[float, float, float, float]:
        a, b = self._stepper.peek()
        om, p0 = self._sim.config.omega_rad_s, self._sim.psi_start
        return a, b, (a - p0) / om, (b - p0) / om

    def _external_sources(self) -> int:
        return self.count_publishers(qos.DENSITY_STAMPED) - (qos.DENSITY_STAMPED in self._pubs)

    # --- the pump: carry out the lockstep's actions ---------------------------------------------------------
    def _pump(self) -> None:
        start = time.monotonic()
        while True:
            now = time.monotonic()
            a = self.lock.poll(now, self._stepper.time_s, self._next_step)
            match a.kind:
                case ActionKind.WAIT:
                    self._schedule(a.wake_at, now)
                    return
                case ActionKind.LOG if a.level == "warning":  # one call site per severity (rclpy insists)
                    self.get_logger().warning(a.text)
                case ActionKind.LOG:
                    self.get_logger().info(a.text)
                case ActionKind.PREPARE if a.internal and qos.DENSITY not in self._pubs:
                    # the internal source's writers exist only while it is used (one density publisher per run)
                    for n, t in ((qos.DENSITY_STAMPED, PointStamped), (qos.DENSITY, Float64), (qos.IS_DAY, Bool)):
                        self._pubs[n] = self.create_publisher(t, n, qos.STATE_QOS)
                case ActionKind.START:
                    self.get_logger().info(a.text)
                    self._publish_sample()  # the initial state, once the start gate is open
                case ActionKind.RESET:
                    self._apply_reset(now)
                case ActionKind.REQUEST | ActionKind.RESEND:
                    assert a.request is not None  # the lockstep's request and resend actions carry the open request
                    self._send(a.request, a.internal)
                case ActionKind.STEP:
                    self._step(a.request, a.rho, a.command)
                    if now - start > SLICE_S:  # full speed: let services, parameters and signals in
                        self._kick.trigger()
                        return

    def _schedule(self, wake_at: float | None, now: float) -> None:
        """One persistent one-shot timer, re-armed (creating timers per step would rebuild the wait set)."""
        if wake_at is None or wake_at - now >= 2 * WATCHDOG_S:  # the watchdog polls in time
            self._wake.cancel()
            return
        self._wake.timer_period_ns = int(max(wake_at - now, 1e-4) * 1e9)
        self._wake.reset()

    def _woken(self) -> None:
        self._wake.cancel()
        self._pump()

    def _send(self, req: Request, internal: bool) -> None:
        msg = PointStamped()
        msg.header.stamp = sim_time_msg(req.time_a_s)
        msg.header.frame_id = self.run_id
        msg.point.x, msg.point.y, msg.point.z = req.psi_a, req.psi_b, float(req.number)
        if not internal:
            self._pubs[qos.DENSITY_REQUEST].publish(msg)
            return
        model = self._sim.model  # the library's own model and rule: the run equals Simulation.run()
        rho = model.step_density(req.psi_a, req.psi_b)
        self.lock.answer_internally(req.number, rho)
        mid = 0.5 * (req.psi_a + req.psi_b)
        msg.point.x, msg.point.y = rho, mid
        self._pubs[qos.DENSITY_STAMPED].publish(msg)
        self._pubs[qos.DENSITY].publish(Float64(data=rho))
        self._pubs[qos.IS_DAY].publish(Bool(data=model.is_day(mid)))

    def _step(self, req: Request | None, rho: float, command: float | None) -> None:
        st = self._stepper
        try:
            events = st.advance(rho) if command is None else st.advance(rho, command)
        except (TetherSimError, RuntimeError, ArithmeticError, ValueError) as exc:
            self.get_logger().error(f"run {self._run} stopped at step {st.steps + 1}: {exc}")
            self.lock.stepped(True)
            self._failed = True
            return
        self._rho, self._command = rho, command
        self.lock.stepped(st.done)
        if any(isinstance(e, SlackEvent) for e in events):
            self.get_logger().warning(f"tether slack at t = {st.time_s:.1f} s: the run ends there (rigid tether)")
        if st.steps % self._values["publish_every"] == 0 or st.done:
            self._publish_sample(after_step=True)
        if st.done:
            self.get_logger().info(f"run {self._run} complete: {st.steps} steps, t = {st.time_s:.1f} s, "
                                   f"theta = {math.degrees(st.theta):.3f} deg")

    def _publish_sample(self, after_step: bool = False) -> None:
        """The JointState; after a step (not for the initial sample) also /clock, the Float64 topics and the drag."""
        st, cfg = self._stepper, self._sim.config
        t = st.time_s
        stamp = sim_time_msg(t)
        if after_step:  # /clock first: a recorder stamps the sample with it (the initial sample: t = 0, no /clock)
            self._pubs[qos.CLOCK].publish(ClockMsg(clock=stamp))
        js = JointState(name=list(JOINT_NAMES))
        js.header.stamp = stamp
        js.header.frame_id = run_frame_id(self.run_id, self._run)  # the run identity (tether_sim.protocol.run)
        if st.beads is not None:  # before the joint state: a scene drawing this sample has the shape already
            self._publish_beads(stamp, js.header.frame_id)
        js.position, js.velocity, js.effort = joint_state_values(st, cfg, self._rho)
        self._pubs[qos.JOINT_STATES].publish(js)
        self.lock.published(stamp_ns(t), time.monotonic())
        if not after_step:
            return
        self._pubs[qos.THETA].publish(Float64(data=st.theta))
        self._pubs[qos.THETA_RATE].publish(Float64(data=st.theta_prime * cfg.omega_rad_s))
        self._pubs[qos.PSI].publish(Float64(data=st.psi))
        drag = Vector3Stamped()
        drag.header.stamp = stamp
        drag.header.frame_id = "lvlh"
        drag.vector.x = -cfg.drag_force_n(self._rho)  # opposes the orbital velocity (+x); y = z = 0 in plane
        self._pubs[qos.DRAG].publish(drag)

    # --- inputs --------------------------------------------------------------------------------------------
    def _on_density(self, msg: PointStamped) -> None:
        if msg.header.frame_id != self.run_id or self.lock.source == "internal":
            return  # another requester's reply, or our own internal answer: never a step of ours
        z = msg.point.z
        number = int(z) if math.isfinite(z) and abs(z) < 2**62 else -1
        reason = self.lock.on_density(msg.header.frame_id, number, msg.point.x)
        if reason == "":
            return
        if reason is not None:
            self.get_logger().warning(f"ignoring {qos.DENSITY_STAMPED}: {reason}", throttle_duration_sec=2.0)
            return
        self.lock.note_answered(time.monotonic())
        self._pump()

    def _on_command(self, msg: JointState) -> None:
        try:
            i = list(msg.name).index("tether_length") if msg.name else 0
            rate = float(msg.velocity[i])
        except (ValueError, IndexError):
            self.get_logger().warning(f"ignoring {qos.REEL_RATE_CMD}: need name [tether_length] and a velocity",
                                      throttle_duration_sec=2.0)
            return
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        a, b = self._stepper.peek()  # the step the command is for: the floor of the model (80 km) holds
        reason = (self._sim.command_floor_reason(self._stepper.length_m, rate, (b - a) / self._sim.config.omega_rad_s)
                  if self.lock.reel == "command" else None) or self.lock.on_command(ns, rate, time.monotonic())
        if reason is not None:
            self.get_logger().warning(f"ignoring {qos.REEL_RATE_CMD}: {reason}", throttle_duration_sec=2.0)
            return
        self._pump()

    def _watchdog(self) -> None:
        subs = sum(self._pubs[t].get_subscription_count() for t in (qos.JOINT_STATES, qos.THETA))
        self.lock.graph(time.monotonic(), self._external_sources(), subs)
        if self._wake.is_canceled():
            self._pump()

    # --- services ------------------------------------------------------------------------------------------
    def _status(self) -> str:
        st = self._stepper
        return (f"run {self._run}, step {st.steps}, orbit {(st.psi - self._sim.psi_start) / TWO_PI:.4f}, "
                f"t = {st.time_s:.1f} s" + (", done" if st.done else ""))

    def _srv_pause(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        self.lock.pause()
        res.success, res.message = True, "paused at " + self._status()
        return res

    def _srv_resume(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        was = self.lock.resume(time.monotonic(), self._stepper.time_s)
        self._kick.trigger()
        res.success, res.message = True, ("already running: " if was else "resumed at ") + self._status()
        return res

    def _srv_reset(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        self.lock.reset()
        self._kick.trigger()
        res.success, res.message = True, f"reset: run {self._run + 1} starts from the initial state"
        return res

    def _apply_reset(self, now: float) -> None:
        if self._physics_dirty:
            self._sim = Simulation(self._values)
            self._stepper = self._sim.stepper()
            self._physics_dirty = False
            self._bead_writers()
        else:
            self._stepper.reset()
        self._run += 1
        self._failed = False
        self._rho = self._sim.model.density(self._sim.psi_start)
        self.lock.reset_applied(now, self._stepper.done)
        self._publish_scenario()
        self.get_logger().info("reset: " + self._describe())
        if self.lock.started:
            self._publish_sample()

    # --- parameters ----------------------------------------------------------------------------------------
    def _after_set_parameters(self, params: list[Parameter[Any]]) -> None:
        self._values = check_update(self._values, params, build=None)
        names = {p.name for p in params} & set(self._values)
        v, lock, now = self._values, self.lock, time.monotonic()
        if names - RUNTIME:
            self._physics_dirty = True
            self.get_logger().info(f"{', '.join(sorted(names - RUNTIME))} changed: applies at the next reset")
        lock.configure(LockstepConfig.from_values(v), now, self._stepper.time_s)
        if "autostart" in names and self._stepper.steps == 0 and v["autostart"] and not lock.running:
            lock.resume(now, self._stepper.time_s)
        self._kick.trigger()


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``simulator`` (``argv`` without the program name; see :mod:`tether_sim.nodes.runner`)."""
    return runner.main("simulator", lambda _args: SimulatorNode(), argv, runner.first_line(__doc__),
                       schema_params(GROUPS, DECLARED_NAMES))


if __name__ == "__main__":
    raise SystemExit(main())
