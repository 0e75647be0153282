"""``tether-sim watch``: print theta, Psi and the crossings of a running simulation, live.

::

    tether-sim watch                       # until the run ends (Ctrl-C to stop earlier)
    tether-sim watch --count 20            # the first 20 samples
    tether-sim watch --timeout 30 --period 0   # every sample, for at most 30 s

It listens, as any subscriber does, on ``/tether/joint_states`` (theta = position[0], the stamp's sim
time), ``/tether/scenario`` (Psi at the start, the orbital rate and Psi at the end: the watch ends with
the run) and ``/tether/horizontal_crossing`` (the monitor's crossings, latched: a late watcher still gets
them).  Without a scenario (a replayed bag that has none) Psi is the last ``/tether/psi``.  rclpy is
imported only by this command; discovery stays on loopback unless the shell chose otherwise
(:mod:`tether_sim.rosenv`), on the shell's ``ROS_DOMAIN_ID``.

Exit status: 0 when the run ended, ``--count`` samples arrived or ``--timeout`` passed after at least one
sample; 1 when no sample arrived within ``--timeout``; 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

__all__ = ["NAME", "HELP", "add_arguments", "run", "Watch"]

NAME = "watch"
HELP = "Print theta, Psi and the horizontal crossings of a running simulation, live (needs rclpy)"

TWO_PI = 2.0 * math.pi
END_TOL_RAD = 1e-9
"""A sample within this of the scenario's Psi at the end is the run's last."""


@dataclass
class Watch:
    """What the watch prints, from the messages it gets (no ROS here): one method per topic, lines out."""

    period_s: float = 0.5
    count: int = 0
    psi_start_rad: float | None = None
    psi_end_rad: float | None = None
    omega_rad_s: float | None = None
    run: int | None = None
    samples: int = 0
    crossings: int = 0
    done: bool = False
    last_psi_rad: float | None = None
    _last_print: float = -math.inf
    out: list[str] = field(default_factory=list)

    def scenario(self, text: str) -> None:
        """A /tether/scenario document (JSON): Psi at start and end, the orbital rate, the run number."""
        try:
            doc = json.loads(text)
            psi0, psi1 = float(doc["psi_start_rad"]), float(doc["psi_end_rad"])
            omega = float(doc["derived"]["omega_rad_s"])
        except (ValueError, KeyError, TypeError):
            self.out.append("watch: ignoring a /tether/scenario message that is not a tether_sim scenario")
            return
        if not (math.isfinite(psi0) and math.isfinite(psi1) and math.isfinite(omega) and omega > 0):
            self.out.append("watch: ignoring a /tether/scenario message with non-finite values")
            return
        self.psi_start_rad, self.psi_end_rad, self.omega_rad_s = psi0, psi1, omega
        run = doc.get("run")
        if run != self.run:
            self.run, self.done = run, False
            orbits = (psi1 - psi0) / TWO_PI
            self.out.append(f"run {run}: {orbits:g} orbits from Psi = {math.degrees(psi0):.2f} deg")

    def psi(self, value: float) -> None:
        """A /tether/psi sample (used only without a scenario)."""
        self.last_psi_rad = value

    def sample(self, t_s: float, theta_rad: float, now: float) -> None:
        """A /tether/joint_states sample at sim time ``t_s``, received at wall time ``now``."""
        self.samples += 1
        psi: float | None
        if self.omega_rad_s is not None and self.psi_start_rad is not None:
            psi = self.psi_start_rad + self.omega_rad_s * t_s
            orbit = f"orbit {self.omega_rad_s * t_s / TWO_PI:8.4f}  "
        else:
            psi, orbit = self.last_psi_rad, ""
        psi_text = f"{math.degrees(psi):10.3f} deg" if psi is not None else "   unknown"
        line = f"t = {t_s:10.1f} s  {orbit}theta = {math.degrees(theta_rad):8.3f} deg  Psi = {psi_text}"
        last = psi is not None and self.psi_end_rad is not None and psi >= self.psi_end_rad - END_TOL_RAD
        enough = self.count > 0 and self.samples >= self.count
        if last or enough or now - self._last_print >= self.period_s:
            self.out.append(line)
            self._last_print = now
        if last:
            self.out.append(f"run complete: {self.crossings} crossing(s) of the local horizontal seen")
            self.done = True
        elif enough:
            self.done = True

    def crossing(self, t_s: float, orbit: float, direction: float) -> None:
        """A /tether/horizontal_crossing event of the monitor."""
        self.crossings += 1
        way = "downward" if direction < 0 else "upward"
        self.out.append(f"CROSSING of the local horizontal ({way}) at orbit {orbit:.4f}, t = {t_s:.1f} s")

    def take(self) -> list[str]:
        """The lines to print since the last call."""
        lines, self.out = self.out, []
        return lines


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``tether-sim watch`` to ``parser``."""
    parser.add_argument("--count", type=int, default=0, metavar="N", help="stop after N samples (default: no limit)")
    parser.add_argument("--timeout", type=float, default=0.0, metavar="S",
                        help="stop after S wall seconds (default: no limit; exit 1 if no sample came)")
    parser.add_argument("--period", type=float, default=0.5, metavar="S",
                        help="print a sample at most every S wall seconds (0: every sample; crossings and the "
                        "last sample always)")


def _check(args: argparse.Namespace) -> None:
    from tether_sim.errors import ParameterError

    if args.count < 0:
        raise ParameterError("count", f"must be >= 0, got {args.count}")
    for name in ("timeout", "period"):
        v = getattr(args, name)
        if not (math.isfinite(v) and 0 <= v <= 1e7):
            raise ParameterError(name, f"must be in [0, 1e7] s, got {v!r}")


def run(args: argparse.Namespace, emit: Callable[[str], None] | None = None) -> int:
    """Print /tether/joint_states samples as they arrive (``emit`` receives each line); returns the exit status."""
    _check(args)
    from tether_sim.rosenv import apply_loopback

    apply_loopback(os.environ, force=False)  # before rcl reads the environment
    import rclpy
    from geometry_msgs.msg import PointStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, String

    from tether_sim import topics
    from tether_sim.nodes import qos

    def show(line: str) -> None:
        print(line, flush=True)

    say = emit or show
    w = Watch(period_s=args.period, count=args.count)
    context = rclpy.Context()
    rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
    node: Any = None
    try:
        node = rclpy.create_node("tether_sim_watch", context=context, start_parameter_services=False)

        def on_sample(msg: JointState) -> None:
            if not msg.position:
                return
            w.sample(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, float(msg.position[0]),
                     time.monotonic())

        def on_crossing(msg: PointStamped) -> None:
            w.crossing(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, msg.point.x, msg.point.y)

        node.create_subscription(String, topics.SCENARIO, lambda m: w.scenario(m.data), qos.STATIC_QOS)
        node.create_subscription(Float64, topics.PSI, lambda m: w.psi(m.data), qos.STATE_QOS)
        node.create_subscription(JointState, topics.JOINT_STATES, on_sample, qos.STATE_QOS)
        node.create_subscription(PointStamped, topics.CROSSING, on_crossing, qos.EVENT_QOS)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        domain = os.environ.get("ROS_DOMAIN_ID", "0")
        say(f"watching {topics.JOINT_STATES} and {topics.CROSSING} on ROS_DOMAIN_ID={domain} (Ctrl-C to stop)")
        deadline = time.monotonic() + args.timeout if args.timeout > 0 else math.inf
        try:
            while not w.done and time.monotonic() < deadline and context.ok():
                executor.spin_once(timeout_sec=min(0.1, max(deadline - time.monotonic(), 0.0)))
                for line in w.take():
                    say(line)
        except KeyboardInterrupt:
            for line in w.take():
                say(line)
            return 130
        for line in w.take():
            say(line)
        if w.samples == 0:
            print(f"watch: error: no sample on {topics.JOINT_STATES} within {args.timeout:g} s on "
                  f"ROS_DOMAIN_ID={domain} (is the simulator running, on this domain?)", file=sys.stderr)
            return 1
        return 0
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
