"""Test helpers for the ROS node tests: an in-process listener (a plain rclpy node) and a process log tail."""

from __future__ import annotations

import contextlib
import json
import math
import subprocess
import threading
import time
from typing import Any

import rclpy
from conftest import wait_for
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

from tether_sim.nodes import qos


class Tail:
    """Collects a child process's output lines in a thread, so a test can wait for a line."""

    def __init__(self, proc: subprocess.Popen):
        self.proc = proc
        self.lines: list[str] = []
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            with self._lock:
                self.lines.append(line.rstrip("\n"))

    def text(self) -> str:
        with self._lock:
            return "\n".join(self.lines)

    def count(self, needle: str) -> int:
        with self._lock:
            return sum(needle in line for line in self.lines)

    def wait(self, needle: str, timeout: float, times: int = 1) -> None:
        try:
            wait_for(lambda: self.count(needle) >= times, timeout, f"{needle!r} in the output")
        except AssertionError as exc:
            raise AssertionError(f"{exc}; output so far:\n{self.text()[-3000:]}") from None


class PlainNode:
    """A plain rclpy node named ``name`` in a context of its own on ``domain_id``, with its own executor."""

    def __init__(self, domain_id: int, name: str):
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)

    def spin(self) -> None:
        self.executor.spin_once(timeout_sec=0.02)

    def wait(self, cond, timeout: float, what: str) -> None:
        wait_for(cond, timeout, what, poll=self.spin)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


class Listener(PlainNode):
    """A plain rclpy subscriber, as another tool would be: theta, psi, crossings, diagnostics, scenario."""

    def __init__(self, domain_id: int):
        super().__init__(domain_id, "test_listener")
        self.theta: list[float] = []
        self.psi: list[float] = []
        self.crossings: list[PointStamped] = []
        self.levels: list[int] = []
        self.scenario: dict[str, Any] | None = None
        n = self.node
        self.subs = [
            n.create_subscription(Float64, qos.THETA, lambda m: self.theta.append(m.data), qos.STATE_QOS),
            n.create_subscription(Float64, qos.PSI, lambda m: self.psi.append(m.data), qos.STATE_QOS),
            n.create_subscription(PointStamped, qos.CROSSING, self.crossings.append, qos.EVENT_QOS),
            n.create_subscription(DiagnosticArray, qos.DIAGNOSTICS,
                                  lambda m: self.levels.extend(ord(s.level) for s in m.status), qos.DIAGNOSTICS_QOS),
            n.create_subscription(String, qos.SCENARIO, self._on_scenario, qos.STATIC_QOS),
        ]

    def _on_scenario(self, msg: String) -> None:
        with contextlib.suppress(ValueError):  # a hostile test's own junk
            self.scenario = json.loads(msg.data)

    def wait_connected(self, timeout: float = 30.0, monitor: bool = True) -> None:
        """Until the simulator's state writers (and the monitor's events) are matched to this node."""
        self.wait(lambda: all(s.get_publisher_count() >= 1 for s in self.subs[:2] + [self.subs[4]])
                  and (not monitor or self.subs[2].get_publisher_count() >= 1), timeout, "the simulator's topics")

    def hold(self, seconds: float) -> None:
        """Keep spinning for ``seconds`` (to observe that nothing arrives)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.spin()

    def call(self, service: str, srv_type=Trigger, request=None, timeout: float = 30.0):
        client = self.node.create_client(srv_type, service)
        try:
            self.wait(client.service_is_ready, timeout, f"service {service}")
            future = client.call_async(request if request is not None else srv_type.Request())
            self.wait(future.done, timeout, f"reply of {service}")
            return future.result()
        finally:
            self.node.destroy_client(client)


def max_diff(a, b) -> float:
    return max((abs(x - y) for x, y in zip(a, b, strict=True)), default=0.0) if len(a) == len(b) else math.inf


def by_topic(reader) -> dict:
    """Every message of an open BagReader grouped by topic, in log-time order: one pass over the file (each
    ``messages([topic])`` call reads the whole file again)."""
    out: dict = {}
    for m in reader.messages():
        out.setdefault(m.topic, []).append(m)
    return out
