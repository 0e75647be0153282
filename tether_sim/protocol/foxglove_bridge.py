"""A live Foxglove WebSocket server for ROS 2 messages (no ROS import): the protocol side of ``bringup --foxglove``.

Built on foxglove-sdk (``foxglove.start_server``), which speaks the Foxglove WebSocket protocol
(subprotocol ``foxglove.sdk.v1``).  Every channel is advertised the way foxglove_bridge does it:
``encoding`` ``cdr``, ``schemaEncoding`` ``ros2msg``, ``schemaName`` the ROS type
(``std_msgs/msg/Float64``) and ``schema`` the concatenated message definition that rosbag2 stores
(:func:`tether_sim.bag.message_definition`), so the Foxglove app decodes the serialized CDR
bytes it receives exactly as it decodes a recorded bag.

:class:`LiveServer` keeps the protocol state that the ROS node acts on: which topics clients
are subscribed to right now (the node subscribes to a ROS topic only while a client wants it,
so an idle server costs the pipeline nothing) and the server time (sim time from ``/clock``,
broadcast with the ``time`` capability so the app's timeline is simulated time).
"""

from __future__ import annotations

import threading
from collections import Counter
from typing import Any, Iterable

from tether_sim.bag import message_definition
from tether_sim.errors import TetherSimError

__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "SCHEMA_ENCODING", "MESSAGE_ENCODING", "LiveServer", "FoxgloveError"]

DEFAULT_HOST = "127.0.0.1"
"""Loopback only unless the user asks for another interface."""
DEFAULT_PORT = 8765
"""Foxglove's usual port."""
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"


class FoxgloveError(TetherSimError):
    """The server could not start (port in use, bad host): one line naming the option."""


class LiveServer:
    """Foxglove WebSocket server with one ``cdr`` / ``ros2msg`` channel per ROS topic.

    Parameters
    ----------
    topics : iterable of (name, type)
        ROS topic names and types (``pkg/msg/Type``) to advertise.  A type whose message
        definition is not installed is skipped and listed in :attr:`skipped`.
    host, port :
        Where to listen (port 0: any free port; :attr:`port` tells which).
    name :
        Server name shown by the app.
    """

    def __init__(self, topics: Iterable[tuple[str, str]], *, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
                 name: str = "tether_sim"):
        import foxglove
        from foxglove import Channel, Context, Schema
        from foxglove.websocket import Capability

        if not isinstance(port, int) or not 0 <= port <= 65535:
            raise FoxgloveError("foxglove port", f"must be 0..65535, got {port!r}")
        self._lock = threading.Lock()
        self._subscribed: Counter[str] = Counter()
        self._clients: set[int] = set()
        self._context = Context()
        self.channels: dict[str, Any] = {}  # foxglove.Channel
        self.types: dict[str, str] = {}
        self.skipped: dict[str, str] = {}
        for topic, type_name in topics:
            try:
                definition = message_definition(type_name)
            except TetherSimError as exc:
                self.skipped[topic] = str(exc)
                continue
            schema = Schema(name=type_name, encoding=SCHEMA_ENCODING, data=definition.encode("utf-8"))
            self.channels[topic] = Channel(topic, schema=schema, message_encoding=MESSAGE_ENCODING,
                                           context=self._context)
            self.types[topic] = type_name
        self._by_id = {ch.id(): topic for topic, ch in self.channels.items()}
        try:
            self._server: Any = foxglove.start_server(  # duck-typed ServerListener (on_subscribe/on_unsubscribe)
                name=name, host=host, port=port, context=self._context, server_listener=self,  # type: ignore[arg-type]
                capabilities=[Capability.Time])
        except Exception as exc:  # the sdk raises its own error types (RuntimeError, OSError...)
            for ch in self.channels.values():
                ch.close()
            raise FoxgloveError("foxglove", f"cannot serve on {host}:{port}: {str(exc).splitlines()[0]}") from None
        self.host = host

    # -- ServerListener (called on the sdk's threads) ----------------------------------------------------
    def on_subscribe(self, client: Any, channel: Any) -> None:  # foxglove.websocket Client, ChannelView
        topic = self._by_id.get(channel.id)
        if topic is not None:
            with self._lock:
                self._subscribed[topic] += 1
                self._clients.add(client.id)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        topic = self._by_id.get(channel.id)
        if topic is not None:
            with self._lock:
                self._subscribed[topic] -= 1
                if self._subscribed[topic] <= 0:
                    del self._subscribed[topic]

    # -- state -----------------------------------------------------------------------------------------
    @property
    def port(self) -> int:
        """The port the server listens on."""
        return int(self._server.port)

    def subscribed(self) -> frozenset[str]:
        """Topics at least one client is subscribed to now."""
        with self._lock:
            return frozenset(self._subscribed)

    def log(self, topic: str, data: bytes, log_time_ns: int) -> None:
        """Send one serialized message (CDR with its encapsulation header) to the clients subscribed to ``topic``."""
        ch = self.channels.get(topic)
        if ch is not None:
            ch.log(data, log_time=max(int(log_time_ns), 0))

    def broadcast_time(self, t_ns: int) -> None:
        """Tell the clients the server's (simulated) time, ns."""
        self._server.broadcast_time(max(int(t_ns), 0))

    def stop(self) -> None:
        """Stop serving and close every channel.  Idempotent."""
        server, self._server = getattr(self, "_server", None), None
        if server is not None:
            server.stop()
            for ch in self.channels.values():
                ch.close()
