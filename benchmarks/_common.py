"""What the ROS benchmarks (``bench_ros.py``, ``bench_bag.py``) share: the loopback guard, ``spin_until`` and the
Fig. 4 ``bringup`` pipeline run (the child process, paused until ``~/resume``, and this process counting every
/tether/theta message).

Not a benchmark (``make bench`` runs ``benchmarks/bench_*.py``).  The scripts run as
``python benchmarks/bench_x.py`` and import it as ``_common`` after putting this folder on ``sys.path``;
they call :func:`loopback_only` before importing rclpy, so nothing here imports ROS at module level.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))


def loopback_only(prog: str) -> None:
    """Loopback discovery only (exit otherwise) and a domain id of this run's own unless one is given.

    Call before importing rclpy.
    """
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] != "LOCALHOST":
        sys.exit(f"{prog}: run with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (loopback only)")
    os.environ.setdefault("ROS_DOMAIN_ID", str(10 + os.getpid() % 90))


def spin_until(executor, cond, timeout: float, what: str, *, prog: str, period: float) -> None:
    """Spin ``executor`` (``period`` s at the most per turn) until ``cond()``; exit naming ``prog`` on timeout."""
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise SystemExit(f"{prog}: timed out waiting for {what}")
        executor.spin_once(timeout_sec=period)


class Pipeline:
    """One Fig. 4 ``bringup`` run with every step published, as fast as possible, seen from ``node``.

    On construction: the library run of the same scenario (``sim``, ``res``, ``steps``), a /tether/theta
    subscription on ``node`` that keeps every value (``got``) and the arrival time of the last, and the
    ``bringup --exit-when-done`` child process (``child``; ``bringup_args`` go before ``--ros-args``), paused.
    Then :meth:`wait_ready`, :meth:`run` (the wall time from ``~/resume`` to the last theta) and :meth:`finish`.
    ``spin_until(executor, cond, timeout, what)`` is the script's own.
    """

    def __init__(self, node, spin_until, scenario: str, step_deg: float, bringup_args=()):
        from std_msgs.msg import Float64
        from std_srvs.srv import Trigger

        from tether_sim.config.scenario import load_scenario
        from tether_sim.core.simulation import Simulation
        from tether_sim.nodes import qos

        self._trigger = Trigger
        self.node = node
        self.spin_until = spin_until
        self.sim = Simulation(load_scenario(scenario, {"step_deg": step_deg}))
        self.res = self.sim.run()
        self.steps = self.res.theta.size - 1
        self.got: list[float] = []
        self.last = 0.0
        self.future = None

        def on_theta(msg: Float64) -> None:
            self.got.append(msg.data)
            self.last = time.perf_counter()

        self.sub = node.create_subscription(Float64, qos.THETA, on_theta, qos.STATE_QOS)
        self.child = subprocess.Popen(
            [sys.executable, "-m", "tether_sim.nodes.bringup", "--exit-when-done", *bringup_args, "--ros-args",
             "--params-file", scenario, "-p", f"step_deg:={step_deg}", "-p", "autostart:=false",
             "-p", "publish_every:=1", "-p", "realtime_factor:=0.0", "--log-level", "error"], cwd=REPO)
        self.client = node.create_client(Trigger, "/simulator/resume")

    def wait_ready(self, executor, also=lambda: True, timeout: float = 60) -> None:
        """Until the bringup's theta writer is matched, its ``~/resume`` is up and ``also()``."""
        self.spin_until(executor, lambda: self.sub.get_publisher_count() >= 1 and self.client.service_is_ready()
                        and also(), timeout, "the bringup")

    def run(self, executor, timeout: float) -> float:
        """Resume the simulator and spin until every step's theta arrived; the wall time from the call to the last."""
        t0 = time.perf_counter()
        self.future = self.client.call_async(self._trigger.Request())
        self.spin_until(executor, lambda: len(self.got) >= self.steps, timeout, f"{self.steps} theta messages")
        return self.last - t0

    def finish(self, exit_timeout: float) -> None:
        """Wait for the bringup to exit, and drop the theta subscription."""
        self.child.wait(timeout=exit_timeout)
        self.node.destroy_subscription(self.sub)


def arg_parser(doc: str) -> argparse.ArgumentParser:
    """The options every ROS benchmark takes (``--step-deg``, ``--scenario``).

    ``doc``'s first paragraph describes it.
    """
    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("--step-deg", type=float, default=0.5)
    ap.add_argument("--scenario", default=str(REPO / "msg_configs" / "paper_fig4.yaml"))
    return ap


def open_node(name: str):
    """A context of this run's own, a node ``name`` in it and a single-threaded executor spinning it."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node(name, context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    return ctx, node, executor


def close_node(ctx, node, executor) -> None:
    """Undo :func:`open_node`."""
    import rclpy

    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
