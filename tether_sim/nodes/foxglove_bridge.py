"""``foxglove_bridge``: serve every tether_sim topic live to the Foxglove app over its WebSocket protocol.

::

    bringup --foxglove                                  # in the bringup process, ws://127.0.0.1:8765
    bringup --foxglove --foxglove-host 0.0.0.0 --foxglove-port 9000   # other interfaces, on request only
    python -m tether_sim.nodes.foxglove_bridge [--host H] [--port P]  # beside running nodes

Foxglove app: *Open connection* -> *Foxglove WebSocket* -> ``ws://127.0.0.1:8765``.  Both subprotocol
names are served on that port (``foxglove.sdk.v1`` and ``foxglove.websocket.v1``: Foxglove Studio 1.x,
Lichtblick, @foxglove/ws-protocol clients), with a size limit on client messages and throttled warnings
(:class:`tether_sim.protocol.foxglove_bridge.Front`).  No ROS is needed on
the viewing side: the channels carry the serialized CDR bytes with ``ros2msg`` schemas, as
foxglove_bridge's do (:mod:`tether_sim.protocol.foxglove_bridge`).

Every topic of :data:`tether_sim.topics.TOPICS` is advertised at start.  A ROS subscription
(``raw=True``: the bytes are forwarded as received, never decoded) exists only while a client
is subscribed to its channel, so an idle server costs the pipeline nothing; latched topics
(``/tether/scenario``, ``/tether/horizontal_crossing``) are subscribed transient local, so a
client that subscribes late still gets them.  The subscriptions are not dispatched one message
at a time: a steady-clock timer (every :data:`POLL_S`) takes everything queued.  Log time of a
message = its header stamp when its type starts with a std_msgs/Header, else the sim time of the
last ``/clock``; that sim time is also broadcast as the server time (``time`` capability), so
the app's timeline is simulated time.  A client that reads slower than the pipeline publishes
loses the oldest messages beyond the sdk's per-client backlog (1024), not the pipeline's speed.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

from rclpy.callback_groups import CallbackGroup
from rclpy.node import Node

from tether_sim import topics
from tether_sim.bag import clock_ns, get_message_class, has_leading_stamp
from tether_sim.errors import TetherSimError
from tether_sim.nodes import qos, runner
from tether_sim.nodes.stamps import steady_clock
from tether_sim.protocol.foxglove_bridge import DEFAULT_HOST, DEFAULT_PORT, SUBPROTOCOLS, LiveServer

__all__ = ["FoxgloveBridge", "POLL_S", "build_parser", "main"]

POLL_S = 0.01
"""Period of the timer that forwards what is queued on the subscriptions, s (steady clock)."""
RECONCILE_S = 0.1
"""Period of the check that matches the ROS subscriptions to the clients' subscriptions, s."""


class _Polled(CallbackGroup):
    """A callback group the executor never dispatches: the poll timer takes these subscriptions' messages."""

    def can_execute(self, entity: Any) -> bool:
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False


class FoxgloveBridge(Node):
    """Forwards the tether_sim topics that Foxglove clients subscribe to (see the module docstring).

    Raises :class:`~tether_sim.protocol.foxglove_bridge.FoxgloveError` when the server cannot listen on ``host:port``.
    """

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, **node_kwargs: Any):
        node_kwargs.setdefault("start_parameter_services", False)
        super().__init__("foxglove_bridge", **node_kwargs)
        wanted = [(t.name, t.type) for t in topics.TOPICS]
        logger = self.get_logger()

        def warn(text: str) -> None:  # the front's own throttle decides how often
            logger.warning(text)

        self.server = LiveServer(wanted, host=host, port=port, log=warn)
        for topic, why in self.server.skipped.items():
            self.get_logger().warning(f"not serving {topic}: {why}")
        self._group = _Polled()
        self._subs: dict[str, Any] = {}
        self._stamped = {t: has_leading_stamp(ty) for t, ty in self.server.types.items()}
        self._sim_ns = 0
        steady = steady_clock()
        self.create_timer(RECONCILE_S, self._reconcile, clock=steady)
        self.create_timer(POLL_S, self._poll, clock=steady)
        self.forwarded = 0
        """Messages handed to the server so far."""
        self.get_logger().info(f"Foxglove WebSocket server on ws://{host}:{self.server.port} "
                               f"({len(self.server.channels)} topics; subprotocol {' or '.join(SUBPROTOCOLS)})")

    def _reconcile(self) -> None:
        want = set(self.server.subscribed())
        if want:
            want.add(topics.CLOCK)  # the server time follows /clock while anyone watches
        for topic in [t for t in self._subs if t not in want]:
            self.destroy_subscription(self._subs.pop(topic))
        for topic in sorted(want - set(self._subs)):
            type_name = self.server.types.get(topic)
            if type_name is None:
                continue
            try:
                cls = get_message_class(type_name)
            except TetherSimError as exc:
                self.get_logger().warning(f"not serving {topic}: {exc}", throttle_duration_sec=10.0)
                continue
            self._subs[topic] = self.create_subscription(cls, topic, lambda _m: None, qos.TOPICS[topic][1],
                                                         raw=True, callback_group=self._group)

    def _poll(self) -> None:  # a timer callback takes no argument and returns nothing
        self.forward()

    def forward(self, limit: int = 20000) -> int:
        """Hand everything queued on the subscriptions to the server (at most ``limit`` per topic); returns how many.

        The messages of all topics are merged by their DDS source timestamps, so each unstamped message
        gets the sim time of the last ``/clock`` published before it (the recorder's rule)."""
        batch: list[tuple[int, int, str, bytes]] = []
        for k, (topic, sub) in enumerate(list(self._subs.items())):
            order = -1 if topic == topics.CLOCK else k  # at equal source times the /clock first
            for _ in range(limit):
                with sub.handle:
                    got = sub.handle.take_message(sub.msg_type, True)
                if got is None:
                    break
                batch.append((int(got[1].get("source_timestamp", 0)), order, topic, got[0]))
        batch.sort(key=lambda m: (m[0], m[1]))
        for _src, _order, topic, data in batch:
            try:
                if topic == topics.CLOCK:
                    self._sim_ns = clock_ns(data)
                    self.server.broadcast_time(self._sim_ns)
                    t = self._sim_ns
                else:
                    t = clock_ns(data) if self._stamped.get(topic, False) else self._sim_ns
            except Exception:  # a malformed payload (struct.error): forward it with the last sim time
                t = self._sim_ns
            self.server.log(topic, data, t)
        self.forwarded += len(batch)
        return len(batch)

    def close(self) -> None:
        """Stop the server.  Idempotent."""
        self.server.stop()

    def destroy_node(self) -> None:
        """Stop the server, then destroy the node."""
        self.close()
        super().destroy_node()


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``foxglove_bridge``."""
    p = argparse.ArgumentParser(prog="foxglove_bridge", description="Serve the tether_sim topics to the Foxglove "
                                "app over its WebSocket protocol (cdr / ros2msg, like foxglove_bridge).")
    p.add_argument("--host", default=DEFAULT_HOST, help=f"interface to listen on (default {DEFAULT_HOST})")
    p.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"port (default {DEFAULT_PORT}; 0 = any free)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``foxglove_bridge`` (``argv`` without the program name)."""
    return runner.main("foxglove_bridge", lambda args: FoxgloveBridge(args.host, args.port), argv,
                       runner.first_line(__doc__), parser=build_parser())


if __name__ == "__main__":
    raise SystemExit(main())
