"""Write one bag: a rosbag2 directory ``<dir>/<name>_0.mcap`` + ``metadata.yaml``, or a lone ``.mcap``.

The constructor only stores the options; :meth:`BagWriter.open` creates the
directory and the file (refusing a directory that exists and is not empty, so a
recording never writes over another bag), :meth:`BagWriter.close` writes the
last chunk, the ``rosbag2`` metadata record, the summary and ``metadata.yaml``.
As a context manager it opens on entry and closes on exit::

    with BagWriter("bags/run") as w:
        w.add_topic("/tether/theta", "std_msgs/msg/Float64", [qos_to_dict(QoSProfile(depth=10))])
        w.write("/tether/theta", serialize_message(Float64(data=0.1)), log_time_ns=0)
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, TypeVar

from tether_sim.bag.metadata import MESSAGE_ENCODING, PROFILE, SCHEMA_ENCODING, TopicInfo, bagfile_information
from tether_sim.bag.msgdefs import message_definition, type_hash
from tether_sim.bag.qos import dump_qos_yaml
from tether_sim.bag.yaml_emit import dump_yaml
from tether_sim.errors import BagError

__all__ = ["BagWriter", "COMPRESSIONS"]

COMPRESSIONS = ("zstd", "lz4", "none")
_T = TypeVar("_T")


def _library() -> str:
    from tether_sim import __version__
    try:
        from mcap import __version__ as mv
    except ImportError:  # pragma: no cover - an mcap without a version attribute
        mv = "?"
    return f"tether_sim.bag/{__version__}; mcap-python/{mv}"


class BagWriter:
    """One bag being written.

    Parameters
    ----------
    path : str or Path
        A bag directory to create (must not exist, or be empty), or a file path ending in ``.mcap``
        (must not be an existing non-empty file).
    chunk_size : int
        Uncompressed bytes per chunk before it is compressed and written.
    flush_interval_s : float
        Wall-clock seconds after which a partly filled chunk is written anyway (and metadata.yaml
        rewritten), so that a killed recorder loses at most this much; 0 disables.
    compression : str
        ``"zstd"`` (default), ``"lz4"`` or ``"none"``.

    :meth:`open` raises :class:`BagError` when the path cannot be written; a write that fails
    later (disk full, file too large) raises it at the failure.  :meth:`close` then cuts the file
    back to the end of the last successful flush (a torn chunk frees its space) and writes a
    metadata.yaml of exactly that prefix, whose ``custom_data`` names the failure; the prefix is read
    with recovery (``BagReader(path, recover=True)``, ``--recover``).  No ``metadata.yaml.tmp`` is left.
    """

    def __init__(self, path: str | Path, *, chunk_size: int = 512 * 1024, flush_interval_s: float = 1.0,
                 compression: str = "zstd"):
        if compression not in COMPRESSIONS:
            raise BagError(f"unknown compression {compression!r} ({', '.join(COMPRESSIONS)})")
        path = Path(path)
        self.path = path
        self.dir: Path | None = None if path.suffix == ".mcap" else path
        self.mcap_path = path if self.dir is None else path / f"{path.name}_0.mcap"
        self.chunk_size = chunk_size
        self.compression = compression
        self.flush_interval_s = flush_interval_s
        self.topics: dict[str, TopicInfo] = {}
        self.message_count = 0
        self.message_count_flushed = 0
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.closed = False
        self._lock = threading.RLock()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._file: Any = None
        self._writer: Any = None
        self._failed: BagError | None = None
        self._last_flush = time.monotonic()
        # the end of the file and the topics' counts at the last successful flush: what a failure keeps
        self._prefix: tuple[int, dict[str, int], int | None, int | None] = (0, {}, None, None)
        # the prefix that the metadata.yaml on disk describes
        self._described: tuple[int, dict[str, int], int | None, int | None] = self._prefix

    @property
    def is_open(self) -> bool:
        """Whether the writer is open and not closed."""
        return self._writer is not None and not self.closed

    def open(self) -> BagWriter:
        """Create the directory and the file, write the MCAP header and a first metadata.yaml."""
        from mcap.writer import CompressionType, IndexType, Writer

        with self._lock:
            if self._writer is not None or self.closed:
                raise BagError(f"bag {self.path} is already {'closed' if self.closed else 'open'}")
            try:
                if self.dir is not None:
                    if self.dir.exists() and (not self.dir.is_dir() or any(self.dir.iterdir())):
                        raise BagError(f"cannot record to {self.dir}: it exists and is not an empty directory")
                    self.dir.mkdir(parents=True, exist_ok=True)
                elif self.mcap_path.is_dir():
                    raise BagError(f"cannot record to {self.mcap_path}: it is a directory")
                elif self.mcap_path.is_file() and self.mcap_path.stat().st_size > 0:
                    raise BagError(f"cannot record to {self.mcap_path}: the file exists (not overwriting a bag)")
                self._file = open(self.mcap_path, "xb" if self.dir is not None else "wb")  # noqa: SIM115 - held until close()
            except OSError as exc:
                raise BagError(f"cannot record to {self.path}: {exc.strerror or exc}") from None
            comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
            self._writer = Writer(self._file, chunk_size=self.chunk_size, compression=comp[self.compression],
                                  index_types=IndexType.ALL, repeat_channels=True, repeat_schemas=True,
                                  use_chunking=True, use_statistics=True, use_summary_offsets=True,
                                  enable_crcs=True)
            self._last_flush = time.monotonic()
            self._guard(lambda: self._writer.start(profile=PROFILE, library=_library()))
            self._guard(self._file.flush)
            self._mark_prefix()
            self._write_metadata_yaml()
            self._described = self._prefix
        return self

    def _mark_prefix(self) -> None:
        self._prefix = (self._file.tell(), {n: t.message_count for n, t in self.topics.items()},
                        self.start_ns, self.end_ns)

    # -- error handling -------------------------------------------------------------------------------------
    def _guard(self, fn: Callable[[], _T]) -> _T:
        if self._failed is not None:
            raise self._failed
        try:
            return fn()
        except OSError as exc:
            self._failed = BagError(f"writing {self.mcap_path} failed: {exc.strerror or exc} "
                                    f"(the {self.message_count_flushed} messages written before stay readable)")
            raise self._failed from None

    def _check_open(self) -> None:
        if self.closed:
            raise BagError(f"bag {self.path} is closed")
        if self._writer is None:
            raise BagError(f"bag {self.path} is not open")

    # -- API ------------------------------------------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, offered_qos_profiles: Sequence[Mapping[str, Any]] = (),
                  type_description_hash: str = "", message_definition_text: str | None = None) -> None:
        """Create the channel (and the schema of its type, once) for ``name``; a second call is a no-op."""
        with self._lock:
            self._check_open()
            if name in self.topics:
                return
            if type_name not in self._schemas:
                text = message_definition(type_name) if message_definition_text is None else message_definition_text
                self._schemas[type_name] = self._guard(
                    lambda: self._writer.register_schema(type_name, SCHEMA_ENCODING, text.encode("utf-8")))
            profiles = [dict(p) for p in offered_qos_profiles]
            type_description_hash = type_description_hash or type_hash(type_name)
            meta = {"offered_qos_profiles": dump_qos_yaml(profiles), "topic_type_hash": type_description_hash}
            self._channels[name] = self._guard(
                lambda: self._writer.register_channel(name, MESSAGE_ENCODING, self._schemas[type_name], meta))
            self.topics[name] = TopicInfo(name, type_name, MESSAGE_ENCODING, profiles, type_description_hash)

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None,
              sequence: int = 0) -> None:
        """Append one serialized message of a topic added with :meth:`add_topic`."""
        with self._lock:
            self._check_open()
            cid = self._channels.get(topic)
            if cid is None:
                raise BagError(f"topic {topic} was not added to bag {self.path}")
            log_time_ns = max(int(log_time_ns), 0)
            pub = log_time_ns if publish_time_ns is None else max(int(publish_time_ns), 0)
            self._guard(lambda: self._writer.add_message(cid, log_time_ns, bytes(data), pub, sequence))
            self.topics[topic].message_count += 1
            self.message_count += 1
            if self.start_ns is None or log_time_ns < self.start_ns:
                self.start_ns = log_time_ns
            if self.end_ns is None or log_time_ns > self.end_ns:
                self.end_ns = log_time_ns
            if self.flush_interval_s and time.monotonic() - self._last_flush > self.flush_interval_s:
                self.flush()

    def flush(self) -> None:
        """Write the open chunk and the file buffer out, and rewrite metadata.yaml (a crash keeps all this)."""
        with self._lock:
            if not self.is_open:
                return
            self._guard(self._writer.flush)
            self.message_count_flushed = self.message_count
            self._last_flush = time.monotonic()
            self._mark_prefix()
            self._write_metadata_yaml()
            self._described = self._prefix

    def metadata(self) -> dict[str, Any]:
        """rosbag2_bagfile_information of what was written so far."""
        return bagfile_information(self.mcap_path.name, list(self.topics.values()), self.message_count,
                                   self.start_ns, self.end_ns)

    def _write_metadata_yaml(self, info: dict[str, Any] | None = None) -> None:
        if self.dir is None:
            return
        text = dump_yaml({"rosbag2_bagfile_information": self.metadata() if info is None else info}) + "\n"
        tmp = self.dir / "metadata.yaml.tmp"
        try:
            tmp.write_text(text, encoding="utf-8")
            os.replace(tmp, self.dir / "metadata.yaml")
        except OSError as exc:
            with contextlib.suppress(OSError):
                tmp.unlink(missing_ok=True)
            if self._failed is None:
                self._failed = BagError(f"writing {self.dir / 'metadata.yaml'} failed: {exc.strerror or exc}")
            raise self._failed from None

    def _salvage(self) -> None:
        """After a failed write: cut the file back to the last flush and describe that prefix in metadata.yaml;
        when even metadata.yaml cannot be written (no space), cut it back to the prefix the metadata.yaml on
        disk describes (which frees the space) and try once more, so the two always agree."""
        with contextlib.suppress(OSError):
            self._file.close()  # its buffer cannot be written: the data after the prefix is dropped
        for prefix in (self._prefix, self._described):
            offset, counts, start, end = prefix
            try:
                os.truncate(self.mcap_path, offset)
            except OSError:
                return  # the file stays as it is; recovery reads its complete records
            self.message_count_flushed = sum(counts.values())
            topics = [replace(t, message_count=counts.get(n, 0)) for n, t in self.topics.items() if n in counts]
            info = bagfile_information(self.mcap_path.name, topics, self.message_count_flushed, start, end)
            info["custom_data"] = {"tether_sim.incomplete": f"{self._failed}; the first {self.message_count_flushed}"
                                                            " messages are read with recovery (--recover)"}
            try:
                self._write_metadata_yaml(info)
                return
            except BagError:
                continue

    def close(self) -> None:
        """Write the last chunk, the rosbag2 metadata record, the summary and metadata.yaml; close the file.

        Idempotent; a writer that was never opened is just marked closed.
        """
        with self._lock:
            if self.closed:
                return
            try:
                if self._writer is not None and self._failed is None:
                    self._guard(lambda: self._writer.add_metadata(
                        "rosbag2", {"serialized_metadata": dump_yaml(self.metadata())}))
                    self._guard(self._writer.finish)
                    self._guard(self._file.flush)
                    self.message_count_flushed = self.message_count
                    self._write_metadata_yaml()
            finally:
                if self._failed is not None and self._file is not None and self._writer is not None:
                    self._salvage()
                self.closed = True
                if self._file is not None:
                    with contextlib.suppress(OSError):
                        self._file.close()

    def __enter__(self) -> BagWriter:
        return self.open()

    def __exit__(self, *exc: Any) -> None:
        self.close()
