"""``controller``: closes the libration loop over DDS with a reel-rate law of :mod:`tether_sim.control`.

Run alone (the same parameter file as the simulator, so both know the orbit)::

    python -m tether_sim.nodes.controller --ros-args --params-file msg_configs/paper_fig4.yaml -p controller:=robust

or in bringup: ``bringup --controller robust``.  For every /tether/joint_states
sample it publishes one /tether/reel_rate_cmd (sensor_msgs/JointState, name
["tether_length"], velocity [dl/dt m/s], header.stamp = the sample's stamp),
the law's command for the step that starts at that sample; the simulator in
``reel_rate_source: command`` holds it over that step (lockstep).  The protocol
state (stamps, repeats, resets, bad samples) is
:class:`tether_sim.protocol.controller.ControllerSession`; a sample it cannot use
gets no command and a throttled warning, and so does a sample of another run (the run id in
``header.frame_id``, :mod:`tether_sim.protocol.run`).

With ``sensing: realistic`` the sensor model (:mod:`tether_sim.control.sensor`) and
the Kalman filter (:mod:`tether_sim.control.estimator`) run inside this node, in
front of the law (:class:`tether_sim.control.sensing.SensedLaw`): the node turns
each true state of the simulator into the samples a deployer's angle sensor and
reel encoder would give by then (seeded by ``seed``), filters them, and the law
sees the estimate only.  Inside one node the chain is lockstep by construction
and equals the library closed loop of the same seed (a separate sensor node
would add a DDS hop per sample at 1 Hz, ~30 per step, for no other reader).
Parameters: the schema's physics,
atmosphere, orbit, initial, integration and control groups; a change rebuilds
the law, which starts over.
Clock: none needed (every time it uses is a message stamp; its timers are steady): no /clock
subscription unless ``use_sim_time:=true`` is given, and then a /clock that is not a time is ignored
with a warning (:func:`tether_sim.nodes.stamps.guard_time_source`).
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from tether_sim.config.schema import PARAMS
from tether_sim.nodes import qos, runner
from tether_sim.nodes.params import (
    add_parameter_callbacks,
    answer_set_parameters,
    declare_schema_parameters,
    schema_params,
)
from tether_sim.nodes.run_filter import RunSubscription
from tether_sim.nodes.stamps import guard_time_source

if TYPE_CHECKING:
    from tether_sim.protocol.controller import ControllerSession

__all__ = ["ControllerNode", "main", "CONTROLLER_GROUPS"]

CONTROLLER_GROUPS = ("physics", "atmosphere", "initial", "integration")
_EXTRA = tuple(p.name for p in PARAMS if p.group in ("orbit", "tether", "control"))
WARN_PERIOD_S = 5.0


class ControllerNode(Node):
    """Subscribes to the stamped state, publishes the reel-rate command of the configured law."""

    def __init__(self, follow_run_id: str | None = None, **node_kwargs: Any):
        """``follow_run_id``: answer only the runs of that simulator from the start (:meth:`follow_only`)."""
        # python-control and slycot are imported with the first node, not with the module (``--help`` is quick)
        from tether_sim.protocol.controller import LENGTH, ControllerSession

        super().__init__("controller", **node_kwargs)
        guard_time_source(self)  # no foreign clock needed (tether_sim.nodes.stamps)
        self._session_class: type[ControllerSession] = ControllerSession
        self._length_name = LENGTH
        self._values = declare_schema_parameters(self, CONTROLLER_GROUPS, names=_EXTRA, build=ControllerSession)
        self.session = ControllerSession(self._values)
        self._pub = self.create_publisher(JointState, qos.REEL_RATE_CMD, qos.STATE_QOS)
        if follow_run_id:
            self.session.runs.pin(follow_run_id)  # before the subscription: its filter is set at creation
        self._js = RunSubscription(self, JointState, qos.JOINT_STATES, self._on_sample, qos.STATE_QOS,
                                   self.session.runs)  # DDS drops the samples of other runs (nodes/run_filter.py)
        self.create_subscription(String, qos.SCENARIO, self._on_scenario, qos.STATIC_READER_QOS)
        add_parameter_callbacks(self, self._on_set_parameters, self._after_set_parameters)
        self.published = 0
        self.get_logger().info(f"controller {self._values['controller']}: answering {qos.JOINT_STATES} on "
                               f"{qos.REEL_RATE_CMD} (|dl/dt| <= {self._values['controller_max_reel_rate_m_s']:g} m/s)")

    def follow_only(self, run_id: str) -> None:
        """Answer only the runs of simulator ``run_id`` (bringup: its own), in DDS too."""
        self.session.runs.pin(run_id)
        self._js.update()

    def _on_scenario(self, msg: String) -> None:
        """The scenario names the run to follow (its run_id) until a sample of it has come."""
        try:
            run_id = json.loads(msg.data).get("run_id") if len(msg.data) <= 1_000_000 else None
        except (ValueError, AttributeError):
            run_id = None
        if isinstance(run_id, str) and run_id:
            self.session.runs.expected = run_id[:1000]
            self._js.update()

    def _on_sample(self, msg: JointState, publisher: bytes = b"") -> None:
        """One sample from the writer with GID ``publisher`` (:class:`RunSubscription` passes it; b"": unknown)."""
        law = self.session.law
        solves = getattr(law, "schedule_solves", 0)
        t0 = time.monotonic()
        try:
            stamp_ns = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
            ans = self.session.answer(stamp_ns, list(msg.name), list(msg.position), list(msg.velocity),
                                      run=msg.header.frame_id, now_s=time.monotonic(),
                                      publisher=publisher)
        except Exception as exc:  # a callback never raises: a law failure is a warning, not a crash
            self.get_logger().warning(f"no command for a {qos.JOINT_STATES} sample: {exc}",
                                      throttle_duration_sec=WARN_PERIOD_S)
            return
        if ans.command_m_s is None:
            self.get_logger().warning(ans.problem, throttle_duration_sec=WARN_PERIOD_S)
            return
        self._js.update()
        if ans.reset:
            self.get_logger().info("the simulator started over (a new run): the law starts over")
        if getattr(law, "schedule_solves", 0) != solves:  # the robust law solved its periodic schedule (P1)
            sched = getattr(law, "schedule", None)
            what = ("none inside the region: the (H3) preview law" if sched is None else
                    f"{sched.pp_deg:.2f} deg peak to peak for rho day/night {sched.rho_kg_m3[0]:.4g}/"
                    f"{sched.rho_kg_m3[1]:.4g} kg/m^3")
            self.get_logger().info(f"periodic schedule solved in {time.monotonic() - t0:.2f} s: {what}")
        out = JointState()
        out.header.stamp = msg.header.stamp
        out.header.frame_id = msg.header.frame_id
        out.name = [self._length_name]
        out.velocity = [float(ans.command_m_s)]
        self._pub.publish(out)
        self.published += 1

    def _on_set_parameters(self, params: list[Parameter[Any]]) -> SetParametersResult:
        return answer_set_parameters(self._values, params, build=self._session_class)

    def _after_set_parameters(self, params: list[Parameter[Any]]) -> None:
        changed = {p.name: p.value for p in params if p.name in self._values}
        if changed:
            self._values.update(changed)
            runs = self.session.runs
            self.session = self._session_class(self._values)
            # the same simulator: the law starts over, the identity stays
            self.session.runs.pinned, self.session.runs.expected = runs.pinned, runs.expected
            self._js.runs = self.session.runs
            self.get_logger().info(f"parameters changed ({', '.join(sorted(changed))}): the law starts over")


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``controller`` (``argv`` without the program name)."""
    return runner.main("controller", lambda _args: ControllerNode(), argv, runner.first_line(__doc__),
                       schema_params(CONTROLLER_GROUPS, _EXTRA))


if __name__ == "__main__":
    raise SystemExit(main())
