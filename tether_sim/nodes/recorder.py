"""``recorder``: record every tether_sim topic, /clock and /diagnostics to a rosbag2 MCAP bag.

Usable alone (``recorder -o bags/run``, or ``python -m tether_sim.nodes.recorder``) or as a node in
another process's executor::

    from tether_sim.nodes.recorder import Recorder
    rec = Recorder(output="bags/run", context=ctx)   # BagError at once if the path cannot be written
    executor.add_node(rec)
    ...
    rec.close()                                      # writes the summary; also on destroy_node()

Messages are taken serialized (``raw=True``) and written as received.  Each
subscription matches its publishers' QoS the way rosbag2 adapts its
request (reliable when every publisher is reliable, transient local when
every publisher is, so latched events still arrive), with a deep queue
(:data:`REQUEST_DEPTH`) so a burst is queued, not dropped.  Log time is the simulated time of the
last /clock message, publish time the message's header stamp where it has
one.  A recorder stores bytes: a message whose stamp cannot be read (a
malformed payload, a /clock with negative seconds) is recorded as received
(log time = the run's sim time at its arrival, publish time = log time)
with a throttled warning, and never becomes the clock.  A second publisher
of a topic the simulator alone publishes (another run on the domain) is
warned about at once; its messages are recorded too (a recorder stores what
the domain carries; the run id in /tether/joint_states' frame_id tells the
runs apart).  "The last /clock
message" is the one its publisher sent last before the message (by the DDS
source timestamps), so the log time does not depend on the order in which
the executor serves the subscriptions.  The executor does not dispatch the
recorder's subscriptions one message at a time: a timer (every ``poll_period_s``, 5 ms) takes everything queued on every
topic, a small fraction of an executor cycle per message.  Recording still
costs the pipeline it records: benchmarks/bench_bag.py measures it 13-24 %
slower with the recorder (in the bringup's executor or in its own process).
The open chunk is written out every ``flush_interval_s`` (and metadata.yaml
rewritten), so a SIGKILL loses at most that much; SIGINT and SIGTERM close the
bag cleanly (also in the bringup, whose nodes are closed before the context).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from datetime import datetime
from pathlib import Path
from typing import Any

from rclpy.callback_groups import CallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from tether_sim import topics as topic_table
from tether_sim.bag import BagError, BagWriter, clock_ns, get_message_class, has_leading_stamp, qos_to_dict
from tether_sim.nodes import qos
from tether_sim.nodes.stamps import guard_time_source, steady_clock
from tether_sim.protocol.recorder import ClockIndex, HeldMessages

__all__ = ["Recorder", "TOPICS", "main"]

TOPICS: dict[str, str] = topic_table.types()
"""The topic contract of the tether_sim nodes (name -> type, from :mod:`tether_sim.topics`); all are
recorded by default."""

LATCHED = topic_table.LATCHED
"""Topics the contract publishes transient local (subscribed transient local before any publisher is seen)."""

SINGLE_PUBLISHER = frozenset(t.name for t in topic_table.TOPICS if t.publisher.startswith("simulator"))
"""Topics one node of a run publishes: a second publisher is another run on the domain (warned at once)."""

PREFIXES = ("/tether/", "/atmosphere/")
"""Topics under these namespaces that appear later are recorded too (with the type the graph reports)."""


class _Polled(CallbackGroup):
    """A callback group the executor never waits on: the recorder's timer takes these subscriptions' messages."""

    def can_execute(self, entity: Any) -> bool:
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False


class Recorder(Node):
    """A node that records ``topics`` (default: :data:`TOPICS` plus new /tether/*, /atmosphere/*) to ``output``.

    Parameters
    ----------
    output : str or Path
        Bag directory to create (``<output>/<name>_0.mcap`` + ``metadata.yaml``) or a ``.mcap`` path.
    topics : iterable of str, optional
        Only these topics (types from :data:`TOPICS` or from the graph); default all.
    node_name : str
        ROS node name (default ``recorder``).
    chunk_size, flush_interval_s, compression :
        Passed to :class:`~tether_sim.bag.BagWriter`.
    on_error : callable, optional
        Called with the :class:`BagError` when writing fails (disk full); recording then stops.
    **node_kwargs :
        Passed to :class:`rclpy.node.Node` (``context=``, ``namespace=``, ``cli_args=``, ...).

    Raises :class:`~tether_sim.errors.BagError` when ``output`` cannot be created.
    """

    def __init__(self, output: str | Path, *, topics: Iterable[str] | None = None, node_name: str = "recorder",
                 chunk_size: int = 512 * 1024, flush_interval_s: float = 1.0, compression: str = "zstd",
                 poll_period_s: float = 0.005, on_error: Callable[[BagError], None] | None = None,
                 **node_kwargs: Any):
        self.writer = BagWriter(output, chunk_size=chunk_size, flush_interval_s=0, compression=compression).open()
        # No parameter services: six fewer entities in every wait of a shared executor.
        node_kwargs.setdefault("start_parameter_services", False)
        super().__init__(node_name, **node_kwargs)
        guard_time_source(self)  # /clock with use_sim_time:=true (tether_sim.nodes.stamps)
        self.output = Path(output)
        self._explicit = list(topics) if topics is not None else None
        self._wanted: dict[str, str | None] = ({t: TOPICS.get(t) for t in self._explicit}
                                               if self._explicit is not None else dict(TOPICS))
        self._subs: dict[str, Any] = {}
        self._handles: dict[str, Callable[[bytes, int], None]] = {}
        self._matched: dict[str, int] = {}  # topic -> publishers matched to our subscription (logged)
        self._seen: dict[str, str] = {}  # topics that had a publisher (get a channel even with no message)
        self._sub_qos: dict[str, tuple[DurabilityPolicy, ReliabilityPolicy]] = {}
        # the publishers last seen per topic (offered QoS, type hash): a channel created after the context
        # was shut down (Ctrl-C) is registered with these, since the graph can no longer be asked
        self._offers: dict[str, tuple[list[dict[str, Any]], str]] = {}
        self._clock_index = ClockIndex()  # source (wall) time -> simulated time of the /clock messages
        # messages whose /clock may still be in flight: (the topic's write function, the message bytes)
        self._held: HeldMessages[tuple[Callable[[bytes, int], None], bytes]] = HeldMessages(self._clock_index)
        self._lock = threading.Lock()
        self.error: BagError | None = None
        self.unreadable = 0
        """Messages recorded without a readable stamp (malformed payloads, negative /clock)."""
        self._on_error = on_error
        self.closed = False
        self._flushed_count = 0
        steady = steady_clock()  # wall-clock timers, whatever use_sim_time says
        self._group = _Polled() if poll_period_s > 0 else None
        self._discover()
        self._discovery_timer = self.create_timer(0.1, self._discover, clock=steady)
        self._flush_timer = (self.create_timer(flush_interval_s, self._flush, clock=steady)
                             if flush_interval_s > 0 else None)
        self._poll_timer = (self.create_timer(poll_period_s, self._poll, clock=steady)
                            if poll_period_s > 0 else None)
        self.get_logger().info(f"recording to {self.writer.mcap_path}")

    # -- state ----------------------------------------------------------------------------------------------
    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self.writer.message_count

    def counts(self) -> dict[str, int]:
        """Messages written so far, per topic."""
        return {t.name: t.message_count for t in self.writer.topics.values()}

    # -- subscriptions --------------------------------------------------------------------------------------
    def _discover(self) -> None:
        if self.error is not None or self.closed:
            return
        self._log_matches()
        if self._explicit is None:
            for name, types in self.get_topic_names_and_types():
                if name.startswith(PREFIXES) and name not in self._wanted and len(types) == 1:
                    self._wanted[name] = types[0]
        for topic, type_name in list(self._wanted.items()):
            self._follow(topic, type_name)

    def _log_matches(self) -> None:
        """Log each change in a subscription's matched publisher count."""
        for topic, sub in self._subs.items():
            n = sub.get_publisher_count()
            if n != self._matched.get(topic, 0):
                self._matched[topic] = n
                self.get_logger().info(f"{topic}: {n} publisher{'s' if n != 1 else ''} matched")
                if n > 1 and topic in SINGLE_PUBLISHER:
                    self.get_logger().warning(
                        f"{topic}: {n} publishers, the run has one: another run publishes on this domain; its "
                        "messages are recorded too (the run id in /tether/joint_states' frame_id tells them apart)")

    def _follow(self, topic: str, type_name: str | None) -> None:
        """Subscribe to ``topic`` (again) when its publishers ask for a different QoS than the subscription has."""
        infos = self.get_publishers_info_by_topic(topic)
        if infos:
            self._offers[topic] = self._offer_of(infos, type_name or infos[0].topic_type)
        if type_name is None:
            if not infos:
                return
            type_name = self._wanted[topic] = infos[0].topic_type
        if infos:
            self._seen[topic] = type_name
        want = qos.adapt_request([i.qos_profile for i in infos], topic)
        if self._sub_qos.get(topic) == want:
            return
        if topic in self._subs:
            if not infos:
                return  # publishers gone: keep the subscription for when they return
            self.destroy_subscription(self._subs.pop(topic))
        try:
            cls = get_message_class(type_name)
        except BagError as exc:
            self.get_logger().warning(f"not recording {topic}: {exc}")
            self._wanted.pop(topic)
            return
        self._sub_qos[topic] = want
        self._subs[topic] = self.create_subscription(cls, topic, self._callback(topic, type_name),
                                                     qos.request_qos(*want), raw=True,
                                                     callback_group=self._group)

    @staticmethod
    def _offer_of(infos: Sequence[Any], type_name: str) -> tuple[list[dict[str, Any]], str]:
        offered = [qos_to_dict(i.qos_profile) for i in infos]
        hashes = {str(i.topic_type_hash) for i in infos if i.topic_type == type_name}
        type_hash = hashes.pop() if len(hashes) == 1 else ""
        return offered, type_hash if type_hash.startswith("RIHS") else ""

    def _register(self, topic: str, type_name: str) -> None:
        try:
            infos = self.get_publishers_info_by_topic(topic)
        except Exception:  # noqa: BLE001 -- RCLError "context is invalid" after Ctrl-C: the last publishers seen
            infos = []
        # a publisher that has left since (a finished player) is described by what was last seen of it
        offered, type_hash = self._offer_of(infos, type_name) if infos else self._offers.get(topic, ([], ""))
        self.writer.add_topic(topic, type_name, offered, type_hash)

    def _sim_time_at(self, source_ns: int) -> int:
        """Simulated time of the last /clock message published at or before wall time ``source_ns``."""
        latest = self._clock_index.latest_source_ns
        if latest is None or source_ns > latest:
            self._drain_clock()  # a newer /clock may be queued
        return self._clock_index.sim_time_at(source_ns)

    def _drain_clock(self) -> None:
        sub = self._subs.get("/clock")
        if sub is not None and sub is not self._in_clock:
            self._in_clock = sub
            try:
                self._drain(sub, "/clock", self._clock_writer, 1 << 30)
            finally:
                self._in_clock = None

    _in_clock = None

    @staticmethod
    def _drain(sub: Any, topic: str, handle: Callable[[bytes, int], None], limit: int) -> int:
        """Take what is already queued on ``sub`` (one executor wake-up serves a whole burst); returns how many."""
        for n in range(limit):
            with sub.handle:
                got = sub.handle.take_message(sub.msg_type, True)
            if got is None:
                return n
            handle(got[0], got[1].get("source_timestamp", 0))
        return limit

    def _clock_writer(self, data: bytes, source_ns: int) -> None:
        if "/clock" not in self.writer.topics:
            self._register("/clock", self._wanted.get("/clock") or "rosgraph_msgs/msg/Clock")
        try:
            sim = clock_ns(data)
        except ValueError as exc:
            sim, why = -1, str(exc)
        else:
            why = f"negative time {sim} ns"
        if sim < 0:  # recorded as received (log time = the run's sim time then), never taken as the clock
            self._unreadable("/clock", why)
            log = self._clock_index.sim_time_at(source_ns)
            self.writer.write("/clock", data, log, log)
            return
        self._clock_index.add(source_ns, sim)
        self.writer.write("/clock", data, sim, sim)

    def _unreadable(self, topic: str, why: str) -> None:
        self.unreadable += 1
        self.get_logger().warning(f"{topic}: recording a message without a readable stamp as received ({why}; "
                                  f"{self.unreadable} so far)", throttle_duration_sec=2.0)

    def _stamp_or(self, topic: str, data: bytes, log: int) -> int:
        """The header stamp of ``data``, or ``log`` when it has none that can be read."""
        try:
            return clock_ns(data)
        except ValueError as exc:
            self._unreadable(topic, str(exc))
            return log

    def _callback_handle(self, topic: str) -> Callable[[bytes, int], None]:
        """Write one message of ``topic`` given its bytes and DDS source timestamp."""
        h = self._handles.get(topic)
        if h is not None:
            return h
        type_name = self._wanted.get(topic) or ""
        stamped = has_leading_stamp(type_name)
        writer = self.writer

        if topic == "/clock":
            def handle(data: bytes, source_ns: int) -> None:
                self._clock_writer(data, source_ns)
        else:
            def write(data: bytes, log: int) -> None:
                writer.write(topic, data, log, self._stamp_or(topic, data, log) if stamped else log)

            def handle(data: bytes, source_ns: int) -> None:
                if topic not in writer.topics:
                    self._register(topic, type_name)
                if "/clock" not in self._subs:  # no /clock recorded: nothing to wait for
                    write(data, self._sim_time_at(source_ns))
                    return
                if self._clock_index.latest_source_ns is None or source_ns >= self._clock_index.latest_source_ns:
                    self._drain_clock()  # a newer /clock may be queued
                log = self._held.offer((write, data), source_ns, time.monotonic_ns())
                if log is not None:
                    write(data, log)

        self._handles[topic] = handle
        return handle

    def _callback(self, topic: str, type_name: str) -> Callable[[bytes, Any], None]:
        writer = self.writer
        handle = self._callback_handle(topic)

        def on_message(data: bytes, info: Any) -> None:
            if self.error is not None or self.closed:
                return
            try:
                if topic not in writer.topics:
                    self._register(topic, type_name)
                handle(data, info["source_timestamp"])
            except BagError as exc:
                self._fail(exc)
                return
            self.drain(2000)  # the rest of this burst, on every topic

        return on_message

    def _poll(self) -> None:
        self.drain(20000)

    def _fail(self, exc: BagError) -> None:
        self.error = exc
        self.get_logger().error(str(exc))
        for sub in self._subs.values():
            self.destroy_subscription(sub)
        self._subs.clear()
        if self._on_error is not None:
            self._on_error(exc)

    def _flush(self) -> None:
        if self.error is None and not self.closed and self.writer.message_count != self._flushed_count:
            try:
                self.writer.flush()
                self._flushed_count = self.writer.message_count
            except BagError as exc:
                self._fail(exc)

    # -- shutdown -------------------------------------------------------------------------------------------
    def drain(self, limit: int = 1 << 30) -> int:
        """Write the messages already queued on every subscription (without the executor; at most ``limit``
        per topic); returns how many.  One executor wake-up then serves a whole step of the pipeline."""
        if self.error is not None or self.closed:
            return 0
        before = self.writer.message_count
        taken = 0
        try:
            self._drain_clock()
            for topic, sub in list(self._subs.items()):
                if topic != "/clock":
                    taken += self._drain(sub, topic, self._callback_handle(topic), limit)
            self._release_held()
        except BagError as exc:
            self._fail(exc)
        return max(self.writer.message_count - before, taken)

    def _release_held(self, everything: bool = False) -> None:
        for (write, data), log in self._held.release(time.monotonic_ns(), everything):
            write(data, log)

    def close(self) -> None:
        """Stop recording and close the bag (summary, indexes, metadata.yaml).  Idempotent.

        Works after the context was shut down (Ctrl-C / SIGTERM in a process whose rclpy signal
        handler shut it down first): what is queued is still taken, topics seen before get their
        channels from the publishers last seen, and the writer is closed whatever happens.
        """
        if self.closed:
            return
        try:
            self._drain_until_quiet()
            if self.error is None:
                self._release_held(everything=True)
                # like rosbag2: a subscribed topic that had publishers is in the bag even without messages
                for topic, type_name in self._seen.items():
                    if topic not in self.writer.topics:
                        self._register(topic, type_name)
        except BagError as exc:
            self.error = exc
        except Exception as exc:  # noqa: BLE001 -- the middleware refusing after shutdown must not lose the bag
            self._log_safely("warning", f"while closing: {type(exc).__name__}: {exc}")
        finally:
            self.closed = True
            for sub in self._subs.values():
                with contextlib.suppress(Exception):  # already invalid after shutdown
                    self.destroy_subscription(sub)
            self._subs.clear()
            try:
                self.writer.close()
            except BagError as exc:
                if self.error is None:
                    self.error = exc
        written = self.writer.message_count_flushed
        lost = self.writer.message_count - written
        self._log_safely("info" if not lost else "error",
                         f"closed {self.writer.mcap_path}: {written} messages written"
                         + (f", {lost} taken but not written ({self.error})" if lost else ""))

    def _drain_until_quiet(self, quiet_s: float = 0.03, limit_s: float = 1.0) -> None:
        """Take queued messages until none has arrived for ``quiet_s`` (the last ones may still be in
        flight through the middleware when the executor stops), at most ``limit_s``."""
        deadline = time.monotonic() + limit_s
        quiet_since = time.monotonic()
        while self.error is None and time.monotonic() < deadline:
            if self.drain():
                quiet_since = time.monotonic()
            elif time.monotonic() - quiet_since >= quiet_s:
                return
            time.sleep(0.005)

    def _log_safely(self, level: str, text: str) -> None:
        try:
            getattr(self.get_logger(), level)(text)
        except Exception:  # noqa: BLE001 -- logging is finalized with the context
            print(f"[{level.upper()}] [{self.get_name()}]: {text}", file=sys.stderr, flush=True)

    def destroy_node(self) -> None:
        """Close the bag, then destroy the node."""
        self.close()
        super().destroy_node()


def _default_output() -> str:
    return str(Path("bags") / datetime.now().strftime("run_%Y_%m_%d-%H_%M_%S"))


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="recorder", description="Record the tether_sim topics, /clock and "
                                "/diagnostics to a rosbag2 bag (MCAP, ros2 profile).")
    p.add_argument("-o", "--output", default=None, help="bag directory to create, or a .mcap file "
                   "(default bags/run_<date-time>)")
    p.add_argument("--topics", nargs="+", default=None, help="record only these topics")
    p.add_argument("--chunk-size", type=int, default=512 * 1024, help="uncompressed chunk size, bytes")
    p.add_argument("--flush-interval", type=float, default=1.0,
                   help="write the open chunk out at least this often, s (what a crash can lose)")
    p.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd")
    p.add_argument("--poll-period", type=float, default=0.005,
                   help="take queued messages every S seconds (0: one executor callback per message)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``recorder`` (``argv`` without the program name; see :mod:`tether_sim.nodes.runner`)."""
    from tether_sim.nodes import runner

    args, full = runner.parse("recorder", argv, runner.first_line(__doc__), parser=build_parser())
    stop = threading.Event()

    def make() -> Recorder:
        return Recorder(args.output or _default_output(), topics=args.topics, chunk_size=args.chunk_size,
                        flush_interval_s=args.flush_interval, compression=args.compression,
                        poll_period_s=args.poll_period, on_error=lambda exc: stop.set())

    def loop(run: runner.Run) -> int:
        rec = run.nodes[0]
        assert isinstance(rec, Recorder)
        print(f"recorder: recording to {rec.writer.mcap_path}", flush=True)
        while not run.stop.is_set() and rec.error is None:
            run.executor.spin_once(timeout_sec=0.1)
        # Take what is already queued before closing.
        last, quiet, deadline = -1, 0, time.monotonic() + 2.0
        while rec.error is None and quiet < 3 and time.monotonic() < deadline:
            run.executor.spin_once(timeout_sec=0.02)
            quiet = quiet + 1 if rec.message_count == last else 0
            last = rec.message_count
        err = rec.error
        rec.close()
        err = err or rec.error
        counts = rec.counts()
        if err is not None:
            print(f"recorder: error: {err}", file=sys.stderr)
            return 1
        print(f"recorder: wrote {sum(counts.values())} messages on {len(counts)} topics to {rec.writer.path}",
              flush=True)
        return 0

    return runner.run("recorder", make, full, loop, stop)


if __name__ == "__main__":
    sys.exit(main())
