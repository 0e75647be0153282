"""``replay``: play a recorded bag back onto its topics, with /clock from the bag.

``replay <bag dir or .mcap> [--rate R] [--loop] [--topics T ...] [--start-offset S]``

Every message is published serialized, as stored, on its original topic with
its original type and the QoS its publishers offered (from the channel's
``offered_qos_profiles``: reliability and durability as recorded, so
transient-local topics stay transient local).  DDS does not tell a recorder
the publishers' history depth (rosbag2 stores ``history: unknown, depth: 0``
too), so the player keeps every message of a topic in its publisher history
(up to 100000 per volatile topic; ``--depth`` sets a minimum): a reliable
subscriber then gets everything even at ``--rate 0``, and a late subscriber
of a transient-local topic gets all its past messages.

Time: messages go out in log-time order, paced by log time / ``--rate``
(0 = as fast as possible).  The bag is read ahead (up to 500000 messages at a
time, kept for ``--loop``), so publishing runs at the speed of rclpy itself.
/clock is republished from the bag when it was
recorded (the recorder's /clock log times are the simulated times);
otherwise one /clock message is synthesized from the log time whenever it
advances.  A missing, empty, truncated, corrupt or non-ROS 2 file is one
line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time
from collections.abc import Iterable, Iterator, Sequence
from typing import TYPE_CHECKING, Any

from tether_sim.bag import MAX_DEPTH, BagError, BagMessage, BagReader, get_message_class, qos_from_dict

if TYPE_CHECKING:
    from rclpy.node import Node

__all__ = ["Player", "main"]

EXIT_BAD_FILE = 2
# MAX_DEPTH (tether_sim.bag): publisher history of a volatile topic: all its messages, up to this many (so a
# burst at --rate 0 is delivered to every reliable subscriber that keeps taking, not overwritten).


def _clock_first(messages: Iterable[BagMessage]) -> Iterator[BagMessage]:
    """Log-time order with /clock first among messages of equal log time.

    The recorder stamps a message with the simulated time of the last /clock
    sent before it, so /clock(t) precedes everything logged at t; playing it
    first keeps that true for whoever records or watches the replay.
    """
    group: list[BagMessage] = []
    for m in messages:
        if group and m.log_time_ns != group[0].log_time_ns:
            yield from _ordered(group)
            group = []
        group.append(m)
    yield from _ordered(group)


def _ordered(group: list[BagMessage]) -> list[BagMessage]:
    if len(group) > 1 and any(m.topic == "/clock" for m in group):
        return [m for m in group if m.topic == "/clock"] + [m for m in group if m.topic != "/clock"]
    return group


class Player:
    """Publish the messages of ``reader`` from ``node``; :meth:`play` runs one pass."""

    def __init__(self, node: Any, reader: BagReader, *, topics: Sequence[str] | None = None, depth: int = 1000,
                 clock: bool = True, preload: int = 500_000):
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock

        self.node = node
        self.reader = reader
        names = list(reader.topics) if not topics else [t for t in topics if t in reader.topics]
        missing = [t for t in (topics or []) if t not in reader.topics]
        if missing:
            raise BagError(f"{reader.path} has no topic {', '.join(missing)} "
                           f"(it has {', '.join(sorted(reader.topics))})")
        self.topics = names
        self.publishers: dict[str, Any] = {}
        for name in names:
            info = reader.topics[name]
            offered = info.offered_qos_profiles[0] if info.offered_qos_profiles else {}
            qos = qos_from_dict(offered, min_depth=depth, where=f"{reader.path}: topic {name[:300]}")
            if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL:
                qos.depth = max(qos.depth, min(info.message_count, MAX_DEPTH), 1)
            else:  # as fast as possible must not overrun a reliable subscriber: keep what it has not taken
                qos.depth = max(qos.depth, min(info.message_count, MAX_DEPTH))
            cls = get_message_class(info.type)
            try:
                self.publishers[name] = node.create_publisher(cls, name, qos)
            except Exception as exc:  # noqa: BLE001 -- a bag's topic name rclpy refuses (too long, bad chars)
                raise BagError(f"{reader.path}: cannot publish topic {name[:300]!r}: "
                               f"{str(exc).strip().splitlines()[0][:200] if str(exc).strip() else type(exc).__name__}"
                               ) from None
        self.clock_pub = None
        if clock and "/clock" not in names and reader.end_ns >= (2**31 - 1) * 1_000_000_000:
            raise BagError(f"{reader.path}: log time {reader.end_ns} ns is beyond what /clock can carry "
                           "(int32 seconds); play it with --no-clock")
        if clock and "/clock" not in names:
            self.clock_pub = node.create_publisher(Clock, "/clock", QoSProfile(
                depth=depth, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE))
            self._clock_msg = Clock()
        self.published = 0
        self.preload = preload
        self.load_s = 0.0
        self.publish_s = 0.0
        self._cache: tuple[int, list[tuple[int, Any, bytes]]] | None = None
        self.stop = threading.Event()

    def _publish_clock(self, ns: int) -> None:
        assert self.clock_pub is not None  # play() calls this only when it publishes /clock
        self._clock_msg.clock.sec, self._clock_msg.clock.nanosec = divmod(ns, 1_000_000_000)
        self.clock_pub.publish(self._clock_msg)

    def _load(self, start_ns: int) -> Iterator[list[tuple[int, Any, bytes]]]:
        """The selected messages as (log time, publish function, bytes), read ahead in batches.

        Reading and decompressing happen before a batch is published, so the
        publishing loop runs at the pace of rclpy alone; a single batch (the
        whole selection, up to ``preload`` messages) is kept for ``--loop``.
        """
        key = start_ns
        if self._cache is not None and self._cache[0] == key:
            yield self._cache[1]
            return
        pubs = self.publishers
        batch: list[tuple[int, Any, bytes]] = []
        whole = True
        t = time.monotonic()
        for m in _clock_first(self.reader.messages(self.topics, start_ns=start_ns)):
            batch.append((m.log_time_ns, pubs[m.topic].publish, m.data))
            if len(batch) >= self.preload:
                whole = False
                self.load_s += time.monotonic() - t
                yield batch
                batch = []
                t = time.monotonic()
        self.load_s += time.monotonic() - t
        if whole:
            self._cache = (key, batch)
        yield batch

    def play(self, rate: float = 1.0, start_offset_s: float = 0.0) -> int:
        """One pass through the bag; returns the number of messages published."""
        start = self.reader.start_ns + int(start_offset_s * 1e9)
        first = None
        last_clock = None
        n = 0
        clock = self.clock_pub is not None
        t0 = None
        for batch in self._load(start):
            tp = time.monotonic()
            if t0 is None:
                t0 = tp
            if rate == 0 and not clock:
                for _log, publish, data in batch:
                    if self.stop.is_set():
                        break
                    publish(data)
                    n += 1
            else:
                for log, publish, data in batch:
                    if self.stop.is_set():
                        break
                    if first is None:
                        first = log
                    if rate > 0 and self._sleep_until(t0 + (log - first) * 1e-9 / rate):
                        break
                    if clock and log != last_clock:
                        self._publish_clock(log)
                        last_clock = log
                    publish(data)
                    n += 1
            self.publish_s += time.monotonic() - tp
            if self.stop.is_set():
                break
        self.published += n
        return n

    def _sleep_until(self, due: float) -> bool:
        """Wait until monotonic time ``due`` in slices (any rate gives a valid timeout); True when stopped."""
        while True:
            left = due - time.monotonic()
            if left <= 0:
                return False
            if self.stop.wait(min(left, 1.0)):
                return True

    def wait_for_acks(self, timeout_s: float = 5.0) -> bool:
        """Wait until reliable subscribers have acknowledged everything (or the timeout)."""
        from rclpy.duration import Duration

        ok = True
        deadline = time.monotonic() + timeout_s
        for pub in list(self.publishers.values()) + ([self.clock_pub] if self.clock_pub else []):
            left = max(deadline - time.monotonic(), 0.0)
            ok = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))) and ok
        return ok


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="replay", description="Republish a recorded bag (rosbag2 MCAP) on its "
                                "topics with their QoS, /clock from the bag.")
    p.add_argument("bag", help="bag directory (metadata.yaml + .mcap) or .mcap file")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed x simulated time of the bag "
                   "(0 = as fast as possible; default 1)")
    p.add_argument("--loop", action="store_true", help="play again from the start when the end is reached")
    p.add_argument("--topics", nargs="+", default=None, help="play only these topics")
    p.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                   help="skip the first S seconds of the bag (log time)")
    p.add_argument("--recover", action="store_true",
                   help="play a bag whose recording did not finish (recorder killed): its complete chunks")
    p.add_argument("--depth", type=int, default=1000,
                   help=f"publisher history depth (volatile topics), 1..{MAX_DEPTH}")
    p.add_argument("--wait-for-subscribers", nargs="*", default=None, metavar="TOPIC",
                   help="before playing, wait until these topics (no names: every played topic) have a subscriber")
    p.add_argument("--wait-timeout", type=float, default=10.0,
                   help=f"seconds for --wait-for-subscribers, 0..{MAX_WAIT_S:g}")
    p.add_argument("--no-clock", action="store_true", help="do not synthesize /clock (when the bag has none)")
    return p


MIN_RATE, MAX_RATE = 1e-6, 1e9
MAX_OFFSET_S = 1e12
MAX_WAIT_S = 1e6


def check_args(args: argparse.Namespace) -> str | None:
    """The one-line problem with the numeric options, or None (NaN and inf are refused everywhere)."""
    if not (math.isfinite(args.rate) and (args.rate == 0 or MIN_RATE <= args.rate <= MAX_RATE)):
        return f"--rate must be 0 (as fast as possible) or in [{MIN_RATE:g}, {MAX_RATE:g}], got {args.rate!r}"
    if not (math.isfinite(args.start_offset) and 0 <= args.start_offset <= MAX_OFFSET_S):
        return f"--start-offset must be in [0, {MAX_OFFSET_S:g}] s, got {args.start_offset!r}"
    if not 1 <= args.depth <= MAX_DEPTH:
        return f"--depth must be in [1, {MAX_DEPTH}], got {args.depth}"
    if not (math.isfinite(args.wait_timeout) and 0 <= args.wait_timeout <= MAX_WAIT_S):
        return f"--wait-timeout must be in [0, {MAX_WAIT_S:g}] s, got {args.wait_timeout!r}"
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``replay`` (``argv`` without the program name; see :mod:`tether_sim.nodes.runner`)."""
    import rclpy

    from tether_sim.nodes import runner

    parser = build_parser()
    args, full = runner.parse("replay", argv, runner.first_line(__doc__), parser=parser)
    problem = check_args(args)
    if problem:
        parser.exit(EXIT_BAD_FILE, f"replay: error: {problem}\n")
    try:
        # no validating pass at open: the read-ahead checks every chunk's CRC before anything is published
        reader = BagReader(args.bag, recover=args.recover, validate=False).open()
    except BagError as exc:
        print(f"replay: error: {exc}", file=sys.stderr)
        return EXIT_BAD_FILE
    stop = threading.Event()
    players: list[Player] = []

    def make() -> Node:
        node = rclpy.create_node("replay")
        try:
            players.append(Player(node, reader, topics=args.topics, depth=args.depth, clock=not args.no_clock))
        except BaseException:
            node.destroy_node()
            raise
        players[0].stop = stop
        return node

    def loop(run: runner.Run) -> int:
        player = players[0]
        if args.wait_for_subscribers is not None:
            wait = args.wait_for_subscribers or player.topics
            deadline = time.monotonic() + args.wait_timeout
            while not stop.is_set() and any(player.publishers[t].get_subscription_count() == 0
                                            for t in wait if t in player.publishers):
                if time.monotonic() > deadline:
                    print(f"replay: error: no subscriber on {', '.join(wait)} within {args.wait_timeout:g} s",
                          file=sys.stderr)
                    return 1
                stop.wait(0.02)
        print(f"replay: playing {reader.path} ({reader.message_count} messages, {reader.duration_ns / 1e9:.3f} s "
              f"of log time) at rate {args.rate:g}", flush=True)
        t = time.monotonic()
        try:
            while True:
                n = player.play(args.rate, args.start_offset)
                if not args.loop or stop.is_set():
                    break
                if n == 0:  # --loop over nothing would spin at 100 % CPU
                    print("replay: nothing to play from this offset; not looping", file=sys.stderr)
                    break
        except BagError as exc:
            print(f"replay: error: {exc}", file=sys.stderr)
            return EXIT_BAD_FILE
        dt = time.monotonic() - t
        player.wait_for_acks(5.0)
        ps = player.publish_s
        print(f"replay: published {player.published} messages in {ps:.3f} s "
              f"({player.published / ps if ps > 0 else 0:.0f} msg/s); reading the bag took {player.load_s:.3f} s, "
              f"{dt:.3f} s in all", flush=True)
        return 0

    return runner.run("replay", make, full, loop, stop)


if __name__ == "__main__":
    sys.exit(main())
