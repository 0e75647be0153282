"""The live Foxglove WebSocket server: the protocol as a real WebSocket client sees it, and ``bringup --foxglove``.

The client is ``websockets`` speaking the Foxglove WebSocket protocol (subprotocol ``foxglove.sdk.v1``, the
one foxglove-sdk serves, or ``foxglove.websocket.v1``, its older name, which the server's front also accepts):
serverInfo, advertise, subscribe, binary message data (opcode 1: subscription
id u32, log time u64, payload), time (opcode 2).  Payloads are decoded twice: by rclpy and by mcap_ros2's
decoder built from the advertised ros2msg schema only (as the Foxglove app decodes them).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import re
import struct

import numpy as np
import pytest
from conftest import SCENARIOS

from tether_sim.bag import message_definition

SUBPROTOCOL = "foxglove.sdk.v1"
TIMEOUT = 30.0


class Client:
    """A Foxglove WebSocket protocol client (the parts the tests need)."""

    def __init__(self, ws):
        self.ws = ws
        self.server_info: dict | None = None
        self.channels: dict[str, dict] = {}  # topic -> advertised channel
        self.messages: dict[int, list[tuple[int, bytes]]] = {}  # subscription id -> [(log time ns, payload)]
        self.times: list[int] = []

    @classmethod
    async def connect(cls, port: int, subprotocol: str = SUBPROTOCOL) -> Client:
        import websockets

        ws = await asyncio.wait_for(websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[subprotocol],
                                                       max_size=None), TIMEOUT)
        assert ws.subprotocol == subprotocol
        return cls(ws)

    def _handle(self, frame) -> None:
        if isinstance(frame, str):
            msg = json.loads(frame)
            if msg["op"] == "serverInfo":
                self.server_info = msg
            elif msg["op"] == "advertise":
                for ch in msg["channels"]:
                    self.channels[ch["topic"]] = ch
            return
        op = frame[0]
        if op == 1:  # message data
            sub_id, log_ns = struct.unpack_from("<IQ", frame, 1)
            self.messages.setdefault(sub_id, []).append((log_ns, bytes(frame[13:])))
        elif op == 2:  # time
            self.times.append(struct.unpack_from("<Q", frame, 1)[0])

    async def until(self, cond, what: str, timeout: float = TIMEOUT, closing_ok: bool = False) -> None:
        """Read frames until ``cond()``; ``closing_ok``: the server may close first (then return)."""
        import websockets

        loop = asyncio.get_running_loop()
        end = loop.time() + timeout
        while not cond():
            left = end - loop.time()
            if left <= 0:
                raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")
            try:
                self._handle(await asyncio.wait_for(self.ws.recv(), left))
            except asyncio.TimeoutError:
                continue
            except websockets.exceptions.ConnectionClosed:
                if closing_ok:
                    return
                raise

    async def subscribe(self, sub_id: int, topic: str) -> None:
        await self.ws.send(json.dumps({"op": "subscribe",
                                       "subscriptions": [{"id": sub_id, "channelId": self.channels[topic]["id"]}]}))

    async def unsubscribe(self, sub_id: int) -> None:
        await self.ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": [sub_id]}))


def _mcap_decode(channel: dict, payload: bytes):
    """Decode with mcap_ros2 from the advertised schema text alone (no ROS type support involved)."""
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    schema = Schema(id=1, name=channel["schemaName"], encoding=channel["schemaEncoding"],
                    data=channel["schema"].encode())
    return DecoderFactory().decoder_for(channel["encoding"], schema)(payload)


def test_live_server_protocol():
    """LiveServer alone (no ROS graph): advertise as foxglove_bridge does, subscribe/unsubscribe state, data, time,
    and a taken port refused in one line."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from tether_sim.protocol.foxglove_bridge import FoxgloveError, LiveServer

    topics = [("/tether/theta", "std_msgs/msg/Float64"), ("/tether/joint_states", "sensor_msgs/msg/JointState"),
              ("/tether/scene", "visualization_msgs/msg/MarkerArray"), ("/x/bad", "nopkg/msg/Nothing")]
    server = LiveServer(topics, port=0)
    try:
        assert "/x/bad" in server.skipped and "/x/bad" not in server.channels

        async def run():
            c = await Client.connect(server.port)
            try:
                await c.until(lambda: c.server_info is not None and len(c.channels) == 3, "serverInfo and advertise")
                assert "time" in c.server_info["capabilities"]
                for topic, type_name in topics[:3]:
                    ch = c.channels[topic]
                    assert (ch["encoding"], ch["schemaEncoding"], ch["schemaName"]) == ("cdr", "ros2msg", type_name)
                    assert ch["schema"] == message_definition(type_name)
                await c.subscribe(5, "/tether/joint_states")
                await c.subscribe(6, "/tether/theta")
                await asyncio.to_thread(_wait, lambda: server.subscribed() == {"/tether/joint_states",
                                                                               "/tether/theta"})
                js = JointState(name=["in_plane_libration"], position=[0.75])
                js.header.stamp.sec = 12
                server.log("/tether/joint_states", serialize_message(js), 12_000_000_000)
                server.log("/tether/theta", serialize_message(Float64(data=-1.5)), 13_000_000_001)
                server.log("/tether/scene", b"\x00\x01\x00\x00", 1)  # nobody subscribed: not sent
                server.broadcast_time(14_000_000_000)
                await c.until(lambda: 5 in c.messages and 6 in c.messages and c.times, "data and time")
                (t5, p5), = c.messages[5]
                (t6, p6), = c.messages[6]
                assert t5 == 12_000_000_000 and t6 == 13_000_000_001 and c.times == [14_000_000_000]
                dec = _mcap_decode(c.channels["/tether/joint_states"], p5)
                assert list(dec.name) == ["in_plane_libration"] and list(dec.position) == [0.75]
                assert dec.header.stamp.sec == 12
                assert _mcap_decode(c.channels["/tether/theta"], p6).data == -1.5
                await c.unsubscribe(5)
                await asyncio.to_thread(_wait, lambda: server.subscribed() == {"/tether/theta"})
            finally:
                await c.ws.close()
            await asyncio.to_thread(_wait, lambda: server.subscribed() == frozenset())  # a gone client unsubscribes

        asyncio.run(run())
        with pytest.raises(FoxgloveError) as exc:
            LiveServer(topics[:1], port=server.port)
        assert str(server.port) in str(exc.value) and "\n" not in str(exc.value)
    finally:
        server.stop()


THETA = [("/tether/theta", "std_msgs/msg/Float64")]


@pytest.mark.parametrize("subprotocol", ["foxglove.sdk.v1", "foxglove.websocket.v1"])
def test_each_subprotocol_name_alone_gets_theta(subprotocol):
    """A client that asks for only one of the two names (Foxglove Studio 1.x and ws-protocol's FoxgloveClient ask
    for foxglove.websocket.v1 only) is served on the same port and decodes theta from the advertised schema."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from tether_sim.protocol.foxglove_bridge import LiveServer

    server = LiveServer(THETA, port=0)
    try:
        async def run():
            c = await Client.connect(server.port, subprotocol)
            try:
                await c.until(lambda: "/tether/theta" in c.channels, "advertise")
                await c.subscribe(1, "/tether/theta")
                await asyncio.to_thread(_wait, lambda: server.subscribed() == {"/tether/theta"})
                server.log("/tether/theta", serialize_message(Float64(data=0.25)), 7)
                await c.until(lambda: 1 in c.messages, "theta")
                (t, payload), = c.messages[1]
                assert t == 7 and _mcap_decode(c.channels["/tether/theta"], payload).data == 0.25
            finally:
                await c.ws.close()

        asyncio.run(run())
    finally:
        server.stop()


def test_a_client_without_a_served_subprotocol_is_refused():
    import websockets

    from tether_sim.protocol.foxglove_bridge import LiveServer

    server = LiveServer(THETA, port=0)
    try:
        async def run():
            with pytest.raises(websockets.exceptions.InvalidStatus) as exc:
                await websockets.connect(f"ws://127.0.0.1:{server.port}", subprotocols=["foxglove.other.v9"])
            assert exc.value.response.status_code == 400

        asyncio.run(run())
    finally:
        server.stop()


def test_a_flooding_client_is_limited_and_throttled_and_stalls_no_one():
    """One client sends subscribe messages with thousands of unknown channels, unknown operations, binary frames
    and one message beyond the size limit; the warnings stay a handful of lines, the oversize message closes
    that client (1009), and meanwhile another client keeps its stream and a new client connects."""
    import websockets
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from tether_sim.protocol.foxglove_bridge import MAX_CLIENT_MESSAGE_BYTES, LiveServer

    lines: list[str] = []
    server = LiveServer(THETA, port=0, log=lines.append)
    try:
        async def run():
            good = await Client.connect(server.port)
            bad = await Client.connect(server.port)
            try:
                await good.until(lambda: "/tether/theta" in good.channels, "advertise")
                await good.subscribe(1, "/tether/theta")
                await asyncio.to_thread(_wait, lambda: server.subscribed() == {"/tether/theta"})
                entries = [{"id": i, "channelId": 10_000 + i} for i in range(6000)]
                flood = json.dumps({"op": "subscribe", "subscriptions": entries})
                assert len(flood) < MAX_CLIENT_MESSAGE_BYTES
                for k in range(20):
                    await bad.ws.send(flood)
                    await bad.ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": list(range(5000))}))
                    await bad.ws.send(json.dumps({"op": f"noSuchOp{k}"}))
                    await bad.ws.send(b"\x01" + bytes(100))
                    server.log("/tether/theta", serialize_message(Float64(data=float(k))), k)
                await bad.ws.send("x" * (MAX_CLIENT_MESSAGE_BYTES + 1))
                await bad.until(lambda: False, "the close", closing_ok=True)
                assert bad.ws.close_code == 1009
                late = await Client.connect(server.port)  # new connections are served during and after a flood
                await late.until(lambda: "/tether/theta" in late.channels, "advertise to a new client", timeout=5)
                await late.ws.close()
                await good.until(lambda: len(good.messages.get(1, [])) == 20, "every theta of the good client")
                assert [round(_mcap_decode(good.channels["/tether/theta"], p).data) for _t, p in good.messages[1]] \
                    == list(range(20))
            finally:
                await good.ws.close()
                with contextlib.suppress(websockets.exceptions.ConnectionClosed):
                    await bad.ws.close()

        asyncio.run(run())
        _wait(lambda: server.subscribed() == frozenset())  # the close reaches the server after run() returns
        # 20 x (6000 unknown channels + 5000 unknown unsubscribes + 1 op + 1 binary frame): one line per kind
        assert 1 <= len(lines) <= 8, lines
        assert any("ignoring 6000 subscribe entries naming unknown channels" in ln for ln in lines), lines
    finally:
        server.stop()


def _wait(cond, timeout: float = TIMEOUT) -> None:
    from conftest import wait_for

    wait_for(cond, timeout, "the server's subscription state")


def test_bringup_foxglove_serves_theta(ros_env, procs):
    """``bringup --foxglove`` (port 0 = a free one; loopback): a WebSocket client sees every tether_sim topic
    advertised, subscribes to /tether/theta, /tether/joint_states and /tether/scene before the run starts, and
    receives every sample: theta decoded from the CDR (Float64 and JointState) equals the library run to 1e-12 rad,
    log times = sim times (1 us; the joint states' = their stamps), and the scene decodes from its schema."""
    from rclpy.serialization import deserialize_message
    from rosutil import Listener, Tail
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from tether_sim import topics
    from tether_sim.core.simulation import Simulation

    sim = Simulation.from_scenario("paper_fig4", orbits=2.0)
    res = sim.run()
    steps = res.psi.size - 1
    listener = None
    try:
        p = procs.module("tether_sim.nodes.bringup", "--foxglove", "--foxglove-port", "0", "--exit-when-done",
                         "--ros-args", "--params-file", str(SCENARIOS / "paper_fig4.yaml"),
                         "-p", "orbits:=2.0", "-p", "autostart:=false", "-p", "realtime_factor:=0.0")
        tail = Tail(p)
        tail.wait("Foxglove WebSocket server on ws://127.0.0.1:", 60)
        port = int(re.search(r"ws://127\.0\.0\.1:(\d+)", tail.text()).group(1))
        listener = Listener(int(ros_env["ROS_DOMAIN_ID"]))

        def bridge_subscribed(topic: str) -> bool:
            listener.spin()
            return any(i.node_name == "foxglove_bridge" for i in listener.node.get_subscriptions_info_by_topic(topic))

        async def run():
            c = await Client.connect(port)
            try:
                await c.until(lambda: c.server_info is not None and len(c.channels) >= len(topics.TOPICS),
                              "every topic advertised")
                assert set(c.channels) == {t.name for t in topics.TOPICS}
                assert all(ch["encoding"] == "cdr" and ch["schemaEncoding"] == "ros2msg" for ch in c.channels.values())
                await c.subscribe(1, topics.THETA)
                await c.subscribe(2, topics.JOINT_STATES)
                await c.subscribe(3, topics.SCENE)
                await asyncio.to_thread(_wait, lambda: all(bridge_subscribed(t) for t in
                                                           (topics.THETA, topics.JOINT_STATES, topics.SCENE)))
                ok = await asyncio.to_thread(listener.call, "/simulator/resume")
                assert ok.success
                await c.until(lambda: len(c.messages.get(1, [])) >= steps, f"{steps} theta samples", timeout=120)
                t_end_ns = res.time_s[-1] * 1e9
                await c.until(lambda: len(c.messages.get(2, [])) >= steps and c.times
                              and max(c.times) >= t_end_ns - 1e3, "the joint states and the last time", timeout=30,
                              closing_ok=True)  # bringup --exit-when-done closes the server after the run
            finally:
                await c.ws.close()
            return c

        c = asyncio.run(run())
        theta = np.array([deserialize_message(b, Float64).data for _, b in c.messages[1]])
        log_s = np.array([t for t, _ in c.messages[1]]) * 1e-9
        assert theta.size == steps
        assert np.max(np.abs(theta - res.theta[1:])) < 1e-12
        assert np.max(np.abs(log_s - res.time_s[1:])) < 1e-6
        assert c.times and max(c.times) == pytest.approx(res.time_s[-1] * 1e9, abs=1e3)
        js = c.messages.get(2, [])
        assert len(js) >= steps  # every sample's joint state (the initial one too, if the run had not started)
        for log_ns, data in js:  # stamped type: log time = header stamp; theta by joint name = the library's
            m = deserialize_message(data, JointState)
            assert m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == log_ns
        by_stamp = sorted((log_ns, deserialize_message(d, JointState).position[0]) for log_ns, d in js)[-steps:]
        assert np.max(np.abs(np.array([t for t, _ in by_stamp]) * 1e-9 - res.time_s[1:])) < 1e-6
        assert np.max(np.abs(np.array([x for _, x in by_stamp]) - res.theta[1:])) < 1e-12
        scenes = c.messages.get(3, [])
        assert scenes  # the scene node of the bringup, decoded as the app would, from the advertised schema only
        arr = _mcap_decode(c.channels[topics.SCENE], scenes[-1][1])
        assert {m.ns for m in arr.markers} >= {"tether", "subsatellite", "local_horizontal", "status"}
        assert all(m.header.frame_id == "orbit_frame" for m in arr.markers)
        assert p.wait(timeout=60) == 0, tail.text()[-2000:]
    finally:
        if listener is not None:
            listener.close()


def test_bringup_foxglove_port_taken(ros_env, procs):
    """A port already in use: bringup exits with status 2 and one line naming the option, before any run."""
    from tether_sim.protocol.foxglove_bridge import LiveServer

    server = LiveServer([("/tether/theta", "std_msgs/msg/Float64")], port=0)
    try:
        p = procs.module("tether_sim.nodes.bringup", "--foxglove", "--foxglove-port", str(server.port),
                         "--exit-when-done", "--ros-args", "-p", "orbits:=1.0")
        out, _ = p.communicate(timeout=120)
        assert p.returncode == 2, out
        lines = [ln for ln in out.splitlines() if "foxglove" in ln and str(server.port) in ln]
        assert len(lines) == 1 and "cannot serve" in lines[0], out
    finally:
        server.stop()
