"""A live Foxglove WebSocket server for ROS 2 messages (no ROS import): the protocol side of ``bringup --foxglove``.

Built on foxglove-sdk (``foxglove.start_server``), which speaks the Foxglove WebSocket protocol under
the subprotocol name ``foxglove.sdk.v1`` only.  Clients that ask for ``foxglove.websocket.v1`` (Foxglove
Studio 1.x, older Lichtblick releases, @foxglove/ws-protocol's FoxgloveClient, roslibjs-foxglove) speak
the same protocol under its older name, so the port the user sees is a small WebSocket front
(:class:`Front`, the ``websockets`` library) that accepts either name (:data:`SUBPROTOCOLS`) and relays
each client to the sdk server, which listens on an ephemeral loopback port of its own.  The front also
guards the server against its clients: a client message larger than :data:`MAX_CLIENT_MESSAGE_BYTES`
closes that client's connection (1009), subscribe entries naming unknown channels, unsubscribes of
unknown subscriptions, binary client messages and operations the server does not offer are dropped
with one warning per client and kind every :data:`WARN_PERIOD_S` (with the count dropped), and each
client is served by its own tasks, so one client's flood never stalls another's stream.

Every channel is advertised the way foxglove_bridge does it:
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

import asyncio
import contextlib
import json
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable
from typing import Any

from tether_sim.bag import message_definition
from tether_sim.errors import TetherSimError

__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "SCHEMA_ENCODING", "MESSAGE_ENCODING", "LiveServer", "FoxgloveError",
           "SUBPROTOCOLS", "MAX_CLIENT_MESSAGE_BYTES", "MAX_SUBSCRIPTIONS", "WARN_PERIOD_S", "Front", "Throttle",
           "ClientFilter"]

DEFAULT_HOST = "127.0.0.1"
"""Loopback only unless the user asks for another interface."""
DEFAULT_PORT = 8765
"""Foxglove's usual port."""
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")
"""The subprotocol names served (the same protocol; the first is foxglove-sdk's, the second its older name)."""
MAX_CLIENT_MESSAGE_BYTES = 256 * 1024
"""The largest message a client may send (a subscribe of every channel is about 2 kB); larger closes it (1009)."""
MAX_SUBSCRIPTIONS = 1024
"""Subscriptions one client may hold at once (the entries beyond are dropped with a warning)."""
WARN_PERIOD_S = 5.0
"""At most one warning per client and kind of dropped request in this many seconds."""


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
    log :
        Where the front's (throttled) warnings about clients go; stderr by default.
    """

    def __init__(self, topics: Iterable[tuple[str, str]], *, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
                 name: str = "tether_sim", log: Callable[[str], None] | None = None):
        from foxglove.websocket import Capability

        import foxglove
        from foxglove import Channel, Context, Schema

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
                name=name, host="127.0.0.1", port=0, context=self._context,
                server_listener=self,  # type: ignore[arg-type]
                capabilities=[Capability.Time])
        except Exception as exc:  # the sdk raises its own error types (RuntimeError, OSError...)
            for ch in self.channels.values():
                ch.close()
            raise FoxgloveError("foxglove", f"cannot start the server: {str(exc).splitlines()[0]}") from None
        try:
            self.front = Front(int(self._server.port), self._by_id, host, port, **({"log": log} if log else {}))
        except OSError as exc:
            self.stop()
            raise FoxgloveError("foxglove", f"cannot serve on {host}:{port}: {exc.strerror or exc}") from None
        self.host = host

    # -- ServerListener (called on the sdk's threads) ----------------------------------------------------
    def on_subscribe(self, client: Any, channel: Any) -> None:  # foxglove.websocket Client, ChannelView
        """Count a client's subscription to a channel."""
        topic = self._by_id.get(channel.id)
        if topic is not None:
            with self._lock:
                self._subscribed[topic] += 1
                self._clients.add(client.id)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        """Count a client's unsubscription from a channel."""
        topic = self._by_id.get(channel.id)
        if topic is not None:
            with self._lock:
                self._subscribed[topic] -= 1
                if self._subscribed[topic] <= 0:
                    del self._subscribed[topic]

    # -- state -----------------------------------------------------------------------------------------
    @property
    def port(self) -> int:
        """The port clients connect to (the front's)."""
        return self.front.port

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
        front = getattr(self, "front", None)
        if front is not None:
            front.stop()
        server, self._server = getattr(self, "_server", None), None
        if server is not None:
            server.stop()
            for ch in self.channels.values():
                ch.close()


class Throttle:
    """At most one line per key every ``period_s``; the next line says how many were suppressed."""

    def __init__(self, log: Callable[[str], None], period_s: float = WARN_PERIOD_S,
                 clock: Callable[[], float] = time.monotonic):
        self._log, self._period, self._clock = log, period_s, clock
        self._last: dict[str, float] = {}
        self._suppressed: Counter[str] = Counter()
        self.lines = 0

    def warn(self, key: str, text: str, count: int = 1) -> None:
        """Log ``text`` for ``key`` (standing for ``count`` dropped items) unless one was logged recently."""
        now = self._clock()
        if now - self._last.get(key, -float("inf")) < self._period:
            self._suppressed[key] += count
            return
        more = self._suppressed.pop(key, 0)
        self._last[key] = now
        self.lines += 1
        self._log(text + (f" (and {more} more since the last warning)" if more else ""))


class ClientFilter:
    """What one client may ask of the server: the filter of its messages (no I/O; :class:`Front` relays).

    ``channel_ids`` are the channels the server advertises.  :meth:`filter` returns the message to
    forward (possibly with entries removed) or None to drop it, warning through ``throttle``.
    """

    def __init__(self, client: str, channel_ids: Iterable[int], throttle: Throttle):
        self.client = client
        self.channel_ids = frozenset(channel_ids)
        self.subscriptions: set[int] = set()
        self._throttle = throttle

    def _drop(self, kind: str, text: str, count: int = 1) -> None:
        self._throttle.warn(f"{self.client}:{kind}", f"Foxglove client {self.client}: {text}", count)

    def filter(self, message: str | bytes) -> str | None:
        """The message to forward to the server, or None."""
        if isinstance(message, bytes):
            self._drop("binary", "ignoring binary messages (the server takes no client publishing or service "
                       "calls)")
            return None
        try:
            doc = json.loads(message)
        except ValueError:
            self._drop("json", "ignoring a message that is not JSON")
            return None
        op = doc.get("op") if isinstance(doc, dict) else None
        if op == "subscribe":
            return self._subscribe(doc.get("subscriptions"))
        if op == "unsubscribe":
            return self._unsubscribe(doc.get("subscriptionIds"))
        self._drop("op", f"ignoring operation {str(op)[:40]!r} (not offered by this server)")
        return None

    def _subscribe(self, entries: Any) -> str | None:
        if not isinstance(entries, list):
            self._drop("subscribe", "ignoring a subscribe without a list of subscriptions")
            return None
        kept: list[dict[str, int]] = []
        unknown = malformed = over = 0
        for e in entries:
            sid = e.get("id") if isinstance(e, dict) else None
            cid = e.get("channelId") if isinstance(e, dict) else None
            if type(sid) is not int or type(cid) is not int or sid in self.subscriptions:
                malformed += 1
            elif cid not in self.channel_ids:
                unknown += 1
            elif len(self.subscriptions) >= MAX_SUBSCRIPTIONS:
                over += 1
            else:
                self.subscriptions.add(sid)
                kept.append({"id": sid, "channelId": cid})
        if unknown:
            self._drop("unknown-channel", f"ignoring {unknown} subscribe entries naming unknown channels", unknown)
        if malformed:
            self._drop("bad-entry", f"ignoring {malformed} malformed or repeated subscribe entries", malformed)
        if over:
            self._drop("too-many", f"ignoring {over} subscriptions beyond {MAX_SUBSCRIPTIONS}", over)
        return json.dumps({"op": "subscribe", "subscriptions": kept}) if kept else None

    def _unsubscribe(self, ids: Any) -> str | None:
        if not isinstance(ids, list):
            self._drop("unsubscribe", "ignoring an unsubscribe without a list of subscription ids")
            return None
        kept = [i for i in ids if type(i) is int and i in self.subscriptions]
        if len(kept) < len(ids):
            self._drop("unknown-subscription", f"ignoring {len(ids) - len(kept)} unsubscribes of unknown "
                       "subscriptions", len(ids) - len(kept))
        self.subscriptions.difference_update(kept)
        return json.dumps({"op": "unsubscribe", "subscriptionIds": kept}) if kept else None


def _stderr(text: str) -> None:
    print(f"[WARN] [foxglove_bridge]: {text}", file=sys.stderr, flush=True)


class Front:
    """The WebSocket port clients see: negotiates :data:`SUBPROTOCOLS`, filters, relays to the sdk server.

    Runs its own asyncio loop on a daemon thread.  Raises OSError when ``host:port`` cannot be bound.
    """

    def __init__(self, upstream_port: int, channel_ids: Iterable[int], host: str, port: int,
                 log: Callable[[str], None] = _stderr):
        self._upstream = f"ws://127.0.0.1:{upstream_port}"
        self._channel_ids = frozenset(channel_ids)
        self.throttle = Throttle(log)
        self._clients = 0
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, name="foxglove-front", daemon=True)
        self._thread.start()
        try:
            self._server = asyncio.run_coroutine_threadsafe(self._serve(host, port), self._loop).result(30)
        except BaseException:
            self._shutdown_loop()
            raise
        self.port = int(self._server.sockets[0].getsockname()[1])

    async def _serve(self, host: str, port: int) -> Any:
        from websockets.asyncio.server import serve

        return await serve(self._handle, host, port, subprotocols=list(SUBPROTOCOLS),  # type: ignore[arg-type]
                           select_subprotocol=_select_subprotocol, max_size=MAX_CLIENT_MESSAGE_BYTES,
                           compression=None, ping_interval=None)

    async def _handle(self, ws: Any) -> None:
        from websockets.asyncio.client import connect
        from websockets.exceptions import ConnectionClosed

        self._clients += 1
        flt = ClientFilter(f"#{self._clients} ({ws.remote_address[0]})", self._channel_ids, self.throttle)
        try:
            inner = await connect(self._upstream, subprotocols=[SUBPROTOCOLS[0]],  # type: ignore[list-item]
                                  max_size=None, compression=None, ping_interval=None)
        except (OSError, ConnectionClosed) as exc:
            await ws.close(1011, f"server unavailable: {exc}"[:120])
            return

        async def up() -> None:
            async for message in ws:
                out = flt.filter(message)
                if out is not None:
                    await inner.send(out)

        async def down() -> None:
            async for message in inner:
                await ws.send(message)

        tasks = [asyncio.create_task(up()), asyncio.create_task(down())]
        try:
            done, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
            for t in done:
                err = t.exception()
                if err is not None and not isinstance(err, ConnectionClosed):
                    self.throttle.warn("relay", f"Foxglove client {flt.client}: relay ended: "
                                       f"{type(err).__name__}: {err}")
        finally:
            for t in tasks:
                t.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
            await inner.close()
            await ws.close()

    async def _close(self) -> None:
        self._server.close()  # closes every client connection too
        await self._server.wait_closed()

    def _shutdown_loop(self) -> None:
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(10)
        if not self._thread.is_alive():
            self._loop.close()

    def stop(self) -> None:
        """Close the port and every client connection, stop the loop.  Idempotent."""
        if self._loop.is_closed():
            return
        with contextlib.suppress(Exception):  # closing: a connection that does not close cleanly is dropped
            asyncio.run_coroutine_threadsafe(self._close(), self._loop).result(10)
        self._shutdown_loop()


def _select_subprotocol(_connection: Any, offered: Any) -> Any:
    """The first of the client's subprotocols that is served; a client that offers none is refused (400)."""
    from websockets.exceptions import NegotiationError

    for name in offered:
        if name in SUBPROTOCOLS:
            return name
    raise NegotiationError(f"missing expected sec-websocket-protocol header: one of {', '.join(SUBPROTOCOLS)}")
