"""Read a rosbag2 directory (``metadata.yaml`` + ``.mcap``) or a lone ``.mcap`` file.

The constructor only stores the options; :meth:`BagReader.open` finds the
file, reads its summary (or, with ``recover``, its complete records) and, with
``validate``, every chunk once.  Every problem with a file is one
:class:`~tether_sim.errors.BagError` line::

    with BagReader("bags/reference/paper_fig4") as r:
        print(r.message_count, sorted(r.topics))
        for m, msg in r.decoded(["/tether/theta"]):
            ...
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, BinaryIO, NamedTuple

from tether_sim.bag.metadata import (
    MESSAGE_ENCODING,
    PROFILE,
    SCHEMA_ENCODING,
    TopicInfo,
    first_line,
    read_metadata_yaml,
)
from tether_sim.bag.msgdefs import get_message_class
from tether_sim.bag.qos import parse_qos_yaml
from tether_sim.errors import BagError

__all__ = ["BagReader", "BagMessage"]

_MAGIC = b"\x89MCAP0\r\n"
_MAX_RECORD = 1 << 30
"""No MCAP record is read larger than this (nor larger than the file): a damaged length allocates nothing."""


class BagMessage(NamedTuple):
    """One stored message: its topic and type, the serialized bytes and the two MCAP times."""

    topic: str
    type: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


class BagReader:
    """A bag opened for reading.

    Parameters
    ----------
    path : str or Path
        Bag directory or .mcap file.
    recover : bool
        Read a file whose recording did not finish (no summary: the recorder was killed, the disk
        filled up): everything up to the last complete chunk.  Without it such a file is a
        :class:`BagError` saying so.
    validate : bool
        Read every chunk once at open (CRC, decompression, record counts), so a damaged file is an
        error before anything uses it.  A caller that reads the whole bag before acting on it (the
        player) can skip this: message reads check every chunk's CRC as they go.

    After :meth:`open` (or entering ``with``): ``topics`` (name -> :class:`TopicInfo` with counts),
    ``message_count``, ``start_ns``, ``end_ns``, ``duration_ns``, ``complete`` (False when
    recovered), ``library``, ``mcap_path``.
    """

    def __init__(self, path: str | Path, *, recover: bool = False, validate: bool = True):
        self.path = Path(path)
        self._recover = recover
        self._validate = validate
        self._open_state = False
        self._mcap_path: Path | None = None
        self._topics: dict[str, TopicInfo] = {}
        self._channels: dict[int, tuple[str, str]] = {}
        self._recovered: list[BagMessage] = []
        self._complete = True
        self._library = ""
        self._profile = ""
        self._message_count = 0
        self._start_ns = 0
        self._end_ns = 0
        self._size = 0

    # -- open / close ---------------------------------------------------------------------------------------
    def open(self) -> BagReader:
        """Find the MCAP file, read its summary (or recover its complete records); returns ``self``."""
        if self._open_state:
            raise BagError(f"bag {self.path} is already open")
        self._mcap_path = self._locate()
        self._scan()
        self._open_state = True
        return self

    def close(self) -> None:
        """Forget what was read (idempotent)."""
        self._open_state = False
        self._recovered = []

    def __enter__(self) -> BagReader:
        return self.open()

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _check_open(self) -> None:
        if not self._open_state:
            raise BagError(f"bag {self.path} is not open (call open() or use it in a with statement)")

    # -- what open() found ----------------------------------------------------------------------------------
    @property
    def is_open(self) -> bool:
        """Whether :meth:`open` succeeded and :meth:`close` has not been called."""
        return self._open_state

    @property
    def mcap_path(self) -> Path:
        """The MCAP file read."""
        self._check_open()
        assert self._mcap_path is not None
        return self._mcap_path

    @property
    def topics(self) -> dict[str, TopicInfo]:
        """Topic name -> its metadata and message count."""
        self._check_open()
        return self._topics

    @property
    def message_count(self) -> int:
        """Messages in the bag, all topics."""
        self._check_open()
        return self._message_count

    @property
    def start_ns(self) -> int:
        """Log time of the first message, ns."""
        self._check_open()
        return self._start_ns

    @property
    def end_ns(self) -> int:
        """Log time of the last message, ns."""
        self._check_open()
        return self._end_ns

    @property
    def duration_ns(self) -> int:
        """Log time from the first message to the last, ns (0 for an empty bag)."""
        return max(self.end_ns - self.start_ns, 0)

    @property
    def complete(self) -> bool:
        """Whether the file has its summary (the recording finished)."""
        self._check_open()
        return self._complete

    @property
    def library(self) -> str:
        """The writing library named in the MCAP header."""
        self._check_open()
        return self._library

    @property
    def size_bytes(self) -> int:
        """Size of the MCAP file, bytes."""
        self._check_open()
        return self._size

    # -- locating and scanning ------------------------------------------------------------------------------
    def _locate(self) -> Path:
        p = self.path
        try:
            exists, is_dir = p.exists(), p.is_dir()
        except (OSError, ValueError) as exc:
            raise BagError(f"bag {str(p)[:300]} cannot be read: {first_line(exc)}") from None
        if not exists:
            raise BagError(f"bag {p} does not exist")
        if is_dir:
            if (p / "metadata.yaml").is_file():
                return read_metadata_yaml(p)
            mcaps = sorted(p.glob("*.mcap"))
            if len(mcaps) == 1:
                return mcaps[0]
            if not mcaps:
                raise BagError(f"{p} is not a bag: no metadata.yaml and no .mcap file in it")
            raise BagError(f"{p} has no metadata.yaml and {len(mcaps)} .mcap files")
        return p

    def _file(self) -> BinaryIO:
        assert self._mcap_path is not None
        try:
            return open(self._mcap_path, "rb")
        except OSError as exc:
            raise BagError(f"cannot read {self._mcap_path}: {exc.strerror or exc}") from None

    def _record_limit(self) -> int:
        return max(min(self._size, _MAX_RECORD), 1)

    def _scan(self) -> None:
        from mcap.reader import SeekingReader

        path = self._mcap_path
        try:
            self._size = path.stat().st_size  # type: ignore[union-attr]
        except OSError as exc:
            raise BagError(f"cannot read {path}: {exc.strerror or exc}") from None
        if self._size == 0:
            raise BagError(f"{path} is empty")
        with self._file() as f:
            if f.read(8) != _MAGIC:
                raise BagError(f"{path} is not an MCAP file")
            f.seek(0)
            try:
                reader = SeekingReader(f, validate_crcs=True, record_size_limit=self._record_limit())
                header = reader.get_header()
                self._profile, self._library = header.profile, header.library
                summary = reader.get_summary()
                why = "no summary"
            except Exception as exc:  # noqa: BLE001 -- any failure to find the summary
                summary, why = None, first_line(exc)
        if summary is None or summary.statistics is None:
            if not self._recover:
                raise BagError(f"{path} is truncated or unfinished ({why}); the recording did not "
                               "close cleanly (open with recover=True / --recover to read its complete chunks)")
            self._complete = False
            self._scan_stream()
            return
        self._check_profile()
        st = summary.statistics
        if not summary.chunk_indexes and st.message_count:
            raise BagError(f"{path} has no chunk index (not written by a rosbag2-style writer)")
        for ch in summary.channels.values():
            self._add_channel(ch, summary.schemas.get(ch.schema_id))
        for cid, n in st.channel_message_counts.items():
            if cid in self._channels:
                self._topics[self._channels[cid][0]].message_count += n
        self._message_count = st.message_count
        self._start_ns, self._end_ns = (st.message_start_time, st.message_end_time) if st.message_count else (0, 0)
        if not self._validate:
            return
        # A full pass validates every chunk (CRC, decompression, record structure) before anyone relies on it.
        n = sum(1 for _ in self._iter_raw())
        if n != self._message_count:
            raise BagError(f"{path} is corrupt: summary counts {self._message_count} messages, chunks hold {n}")

    def _check_profile(self) -> None:
        if self._profile != PROFILE:
            raise BagError(f"{self._mcap_path} is an MCAP file but not a ROS 2 bag (profile {self._profile[:40]!r}, "
                           f"expected 'ros2')")

    def _add_channel(self, ch: Any, sch: Any) -> None:
        where = f"{self._mcap_path}: topic {ch.topic[:300]}"
        if ch.message_encoding != MESSAGE_ENCODING:
            raise BagError(f"{where} has message encoding {ch.message_encoding[:40]!r}, not cdr")
        if sch is None or sch.encoding not in (SCHEMA_ENCODING, "ros2idl"):
            raise BagError(f"{where} has no ros2msg schema")
        known = self._topics.get(ch.topic)
        if known is not None and known.type != sch.name:
            raise BagError(f"{where} is stored with two types, {known.type[:100]} and {sch.name[:100]}")
        self._channels[ch.id] = (ch.topic, sch.name)
        if known is None:
            self._topics[ch.topic] = TopicInfo(
                ch.topic, sch.name, ch.message_encoding,
                parse_qos_yaml(ch.metadata.get("offered_qos_profiles", ""), f"{where}: offered_qos_profiles"),
                ch.metadata.get("topic_type_hash", ""), 0)

    def _scan_stream(self) -> None:
        """Recovery: read records in file order up to the first incomplete one."""
        from mcap.records import Channel, Header, Message, Schema

        schemas: dict[int, Any] = {}
        counts: dict[str, int] = {}
        start = end = None
        for rec in self._stream_records():
            if isinstance(rec, Header):
                self._profile, self._library = rec.profile, rec.library
                self._check_profile()
            elif isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                if rec.id not in self._channels:
                    self._add_channel(rec, schemas.get(rec.schema_id))
            elif isinstance(rec, Message):
                ch = self._channels.get(rec.channel_id)
                if ch is None:
                    continue
                self._recovered.append(BagMessage(ch[0], ch[1], bytes(rec.data), rec.log_time, rec.publish_time))
                counts[ch[0]] = counts.get(ch[0], 0) + 1
                start = rec.log_time if start is None else min(start, rec.log_time)
                end = rec.log_time if end is None else max(end, rec.log_time)
        if not self._profile:
            raise BagError(f"{self._mcap_path} is truncated before its header")
        for name, n in counts.items():
            self._topics[name].message_count = n
        self._message_count = len(self._recovered)
        self._start_ns, self._end_ns = (start or 0, end or 0)
        self._recovered.sort(key=lambda m: m.log_time_ns)

    def _stream_records(self) -> Iterator[Any]:
        from mcap.stream_reader import StreamReader

        with self._file() as f:
            it = StreamReader(f, validate_crcs=True, record_size_limit=self._record_limit()).records
            while True:
                try:
                    rec = next(it)
                except StopIteration:
                    return
                except Exception:  # noqa: BLE001 -- the incomplete tail of a killed recording
                    return
                yield rec

    def _iter_raw(self, topics: Iterable[str] | None = None, start_ns: int | None = None) -> Iterator[BagMessage]:
        """Messages in log-time order through the mcap library's indexed reader (chunk CRCs checked)."""
        from mcap.reader import SeekingReader

        with self._file() as f:
            reader = SeekingReader(f, validate_crcs=True, record_size_limit=self._record_limit())
            it = reader.iter_messages(topics=None if topics is None else list(topics), starting_at=start_ns,
                                      log_time_order=True)
            while True:
                try:
                    _schema, channel, msg = next(it)
                except StopIteration:
                    return
                except Exception as exc:  # noqa: BLE001 -- any damage inside the data section
                    raise BagError(f"{self._mcap_path} is corrupt: {first_line(exc)}") from None
                known = self._channels.get(channel.id)
                if known is None:
                    raise BagError(f"{self._mcap_path} is corrupt: a message of channel {channel.id}, "
                                   "which the summary does not list")
                yield BagMessage(known[0], known[1], bytes(msg.data), msg.log_time, msg.publish_time)

    # -- API ------------------------------------------------------------------------------------------------
    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None) -> Iterator[BagMessage]:
        """Every message in log-time order (optionally only ``topics``, from log time ``start_ns`` on)."""
        self._check_open()
        want = set(topics) if topics is not None else None
        if not self._complete:
            for m in self._recovered:
                if (want is None or m.topic in want) and (start_ns is None or m.log_time_ns >= start_ns):
                    yield m
            return
        yield from self._iter_raw(want, start_ns)

    def decoded(self, topics: Iterable[str] | None = None) -> Iterator[tuple[BagMessage, Any]]:
        """(message, ROS message object) pairs, deserialized with rclpy."""
        from rclpy.serialization import deserialize_message

        classes: dict[str, Any] = {}
        for m in self.messages(topics):
            cls = classes.get(m.type)
            if cls is None:
                cls = classes[m.type] = get_message_class(m.type)
            try:
                msg = deserialize_message(m.data, cls)
            except Exception as exc:  # noqa: BLE001 -- whatever the middleware says about bad bytes
                raise BagError(f"{self._mcap_path}: a {m.type} message on {m.topic[:300]} does not deserialize: "
                               f"{first_line(exc)}") from None
            yield m, msg

    def summary(self) -> dict[str, Any]:
        """JSON-able description: path, file, duration, counts per topic."""
        self._check_open()
        return {"path": str(self.path), "file": str(self._mcap_path), "complete": self._complete,
                "library": self._library, "message_count": self._message_count,
                "start_ns": self._start_ns, "end_ns": self._end_ns, "duration_s": self.duration_ns / 1e9,
                "topics": [{"name": t.name, "type": t.type, "count": t.message_count,
                            "qos": t.offered_qos_profiles, "type_hash": t.type_description_hash}
                           for t in sorted(self._topics.values(), key=lambda t: t.name)]}
