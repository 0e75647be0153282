"""Reading and writing ROS 2 bags: MCAP by the ``ros2`` profile, in a rosbag2 bag directory.

The one module for bag files, shared by the recorder, the player and the
``tether-sim bag`` commands.  The files are the ones rosbag2's MCAP storage
plugin (``rosbag2_storage_mcap``) writes, so ``ros2 bag info``/``ros2 bag
play``, Foxglove, the ``mcap``/``mcap-ros2-support`` packages and the
``rosbags`` package read them as their own:

* MCAP header profile ``ros2``; one schema per message type, named
  ``pkg/msg/Type``, encoding ``ros2msg``, data the full ``.msg`` text with its
  dependencies appended the way rosbag2 does (``"\\n" + "=" * 80 + "\\nMSG: pkg/Type\\n"``
  before each dependency, depth first, each type once, in sorted order);
* one channel per topic, message encoding ``cdr``, metadata
  ``offered_qos_profiles`` (the publishers' QoS as rosbag2 serializes it, a
  YAML sequence in text, metadata version 9 spelling) and ``topic_type_hash``
  (RIHS01);
* chunked, zstd-compressed chunks with CRCs, message indexes, chunk indexes,
  repeated schemas/channels, statistics and summary offsets; a ``rosbag2``
  metadata record with ``serialized_metadata``, as rosbag2 writes at close;
* a bag directory ``<name>/`` with ``<name>_0.mcap`` and ``metadata.yaml``
  (``rosbag2_bagfile_information``, version 9).

Messages are stored as the serialized CDR bytes received (never decoded and
re-encoded).  Every problem with a file is a :class:`BagError` with a one-line
message.

>>> with BagWriter("/tmp/example_bag") as w:                       # doctest: +SKIP
...     w.add_topic("/tether/theta", "std_msgs/msg/Float64", [qos_to_dict(QoSProfile(depth=10))])
...     w.write("/tether/theta", serialize_message(Float64(data=0.1)), log_time_ns=0)
>>> r = BagReader("/tmp/example_bag"); r.topics["/tether/theta"].message_count  # doctest: +SKIP
1
"""

from __future__ import annotations

import importlib
import io
import json
import math
import os
import re
import struct
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping, NamedTuple, Sequence

import yaml

from .errors import BagError

__all__ = [
    "BagError", "BagWriter", "BagReader", "BagMessage", "TopicInfo", "message_definition", "qos_to_dict",
    "qos_from_dict", "dump_qos_yaml", "parse_qos_yaml", "get_message_class", "stamp_ns", "clock_ns", "type_hash",
    "load_series", "LibrationSeries", "METADATA_VERSION",
]

METADATA_VERSION = 9
"""rosbag2 metadata version written (Jazzy and later: QoS policies as strings)."""
SEPARATOR = "=" * 80 + "\n"
PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
STORAGE_ID = "mcap"
_INFINITE = {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE as rosbag2 writes it
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
               "uint32", "int64", "uint64", "string", "wstring"}
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_TYPE_NAME = re.compile(r"^([a-zA-Z][a-zA-Z0-9_]*)/((?:msg|srv)/)?([a-zA-Z][a-zA-Z0-9_]*)$")


def _library() -> str:
    from . import __version__
    try:
        from mcap import __version__ as mv
    except ImportError:  # pragma: no cover
        mv = "?"
    return f"tether_sim.bagio/{__version__}; mcap-python/{mv}"


# --------------------------------------------------------------------------------------------------------------
# Message definitions (rosbag2_storage_mcap's MessageDefinitionCache, .msg flavour)

def _share_dirs() -> list[Path]:
    dirs = [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    dirs.append(Path(sys.prefix) / "share")
    return dirs


def _msg_file(package: str, kind: str, name: str) -> Path:
    for d in _share_dirs():
        p = d / package / kind / f"{name}.msg"
        if p.is_file():
            return p
    raise BagError(f"no .msg definition for {package}/{kind}/{name} (searched share/ of AMENT_PREFIX_PATH "
                   f"and {sys.prefix})")


def _dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for m in _FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in _PRIMITIVES:
            continue
        deps.add(t if "/" in t else f"{package}/{t}")
    return sorted(deps)


def message_definition(type_name: str) -> str:
    """The full text rosbag2 stores for ``type_name`` (``pkg/msg/Type``): the .msg and every dependency."""
    seen: set[str] = set()

    def load(name: str, depth: int) -> str:
        if depth <= 0:
            raise BagError(f"message definition of {type_name} nests too deep")
        m = _TYPE_NAME.match(name)
        if not m:
            raise BagError(f"message type name {name!r} is not pkg/msg/Type")
        pkg, kind, short = m.group(1), (m.group(2) or "msg/").rstrip("/"), m.group(3)
        text = _msg_file(pkg, kind, short).read_text(encoding="utf-8")
        out = text
        for dep in _dependencies(text, pkg):
            if dep not in seen:
                seen.add(dep)
                out += "\n" + SEPARATOR + "MSG: " + dep + "\n" + load(dep, depth - 1)
        return out

    return load(type_name, 50)


def type_hash(type_name: str) -> str:
    """RIHS01 type hash of ``pkg/msg/Type`` from the rosidl-generated ``share/pkg/msg/Type.json`` ("" if absent)."""
    m = _TYPE_NAME.match(type_name)
    if not m:
        return ""
    pkg, kind, short = m.group(1), (m.group(2) or "msg/").rstrip("/"), m.group(3)
    for d in _share_dirs():
        p = d / pkg / kind / f"{short}.json"
        if p.is_file():
            try:
                for h in json.loads(p.read_text(encoding="utf-8")).get("type_hashes", []):
                    if h.get("type_name") == f"{pkg}/{kind}/{short}":
                        return str(h.get("hash_string", ""))
            except (OSError, ValueError):
                return ""
    return ""


def get_message_class(type_name: str) -> Any:
    """The Python class of ``pkg/msg/Type`` (what rosidl_runtime_py.utilities.get_message returns)."""
    m = _TYPE_NAME.match(type_name)
    if not m:
        raise BagError(f"message type name {type_name!r} is not pkg/msg/Type")
    try:
        module = importlib.import_module(f"{m.group(1)}.{(m.group(2) or 'msg/').rstrip('/')}")
        return getattr(module, m.group(3))
    except (ImportError, AttributeError):
        raise BagError(f"message type {type_name} is not installed in this Python") from None


# --------------------------------------------------------------------------------------------------------------
# QoS as rosbag2 serializes it

_HISTORY = {1: "keep_last", 2: "keep_all", 0: "system_default", 3: "unknown"}
_RELIABILITY = {1: "reliable", 2: "best_effort", 0: "system_default", 3: "unknown", 4: "best_available"}
_DURABILITY = {1: "transient_local", 2: "volatile", 0: "system_default", 3: "unknown", 4: "best_available"}
_LIVELINESS = {1: "automatic", 3: "manual_by_topic", 0: "system_default", 4: "unknown", 5: "best_available"}


def _duration_dict(d: Any) -> dict[str, int]:
    ns = int(d.nanoseconds) if hasattr(d, "nanoseconds") else int(d)
    if ns >= 9223372036854775807 or ns < 0:
        return dict(_INFINITE)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def qos_to_dict(qos: Any) -> dict[str, Any]:
    """An rclpy QoSProfile as one entry of rosbag2's ``offered_qos_profiles`` (version 9)."""
    return {
        "history": _HISTORY.get(int(qos.history), "unknown"),
        "depth": int(qos.depth),
        "reliability": _RELIABILITY.get(int(qos.reliability), "unknown"),
        "durability": _DURABILITY.get(int(qos.durability), "unknown"),
        "deadline": _duration_dict(qos.deadline),
        "lifespan": _duration_dict(qos.lifespan),
        "liveliness": _LIVELINESS.get(int(qos.liveliness), "unknown"),
        "liveliness_lease_duration": _duration_dict(qos.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions),
    }


def _policy(value: Any, table: Mapping[int, str], default: int) -> int:
    if isinstance(value, int):  # metadata version <= 8 wrote the enum values
        return value if value in table else default
    inv = {v: k for k, v in table.items()}
    return inv.get(str(value).lower(), default)


def qos_from_dict(d: Mapping[str, Any], min_depth: int = 1) -> Any:
    """An rclpy QoSProfile for publishing what ``d`` (one offered_qos_profiles entry) describes.

    DDS does not tell a subscriber the publisher's history, so recorded
    profiles say ``history: unknown, depth: 0`` (rosbag2 records the same);
    those become KEEP_LAST with depth ``max(depth, min_depth)``.
    """
    from rclpy.duration import Duration
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy)

    def dur(x: Any) -> Duration:
        if not isinstance(x, Mapping) or (int(x.get("sec", 0)), int(x.get("nsec", 0))) == \
                (_INFINITE["sec"], _INFINITE["nsec"]) or (x.get("sec", 0) == 0 and x.get("nsec", 0) == 0):
            return Duration()  # 0 = unspecified (infinite) in rclpy
        return Duration(seconds=int(x["sec"]), nanoseconds=int(x["nsec"]))

    hist = _policy(d.get("history", "unknown"), _HISTORY, 3)
    depth = max(int(d.get("depth", 0) or 0), min_depth)
    rel = _policy(d.get("reliability", "reliable"), _RELIABILITY, 1)
    durab = _policy(d.get("durability", "volatile"), _DURABILITY, 2)
    live = _policy(d.get("liveliness", "automatic"), _LIVELINESS, 1)
    history = HistoryPolicy.KEEP_ALL if hist == 2 else HistoryPolicy.KEEP_LAST
    return QoSProfile(
        history=history, depth=depth,
        reliability=ReliabilityPolicy.BEST_EFFORT if rel == 2 else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if durab == 1 else DurabilityPolicy.VOLATILE,
        deadline=dur(d.get("deadline")), lifespan=dur(d.get("lifespan")),
        liveliness=LivelinessPolicy.MANUAL_BY_TOPIC if live == 3 else LivelinessPolicy.AUTOMATIC,
        liveliness_lease_duration=dur(d.get("liveliness_lease_duration")),
        avoid_ros_namespace_conventions=bool(d.get("avoid_ros_namespace_conventions", False)))


# --------------------------------------------------------------------------------------------------------------
# YAML in yaml-cpp's block style (what rosbag2's YAML::Dump / metadata.yaml look like)

def _scalar(v: Any) -> str:
    if v is None:
        return "~"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    s = str(v)
    if s == "":
        return '""'
    try:
        plain_ok = yaml.safe_load(s) == s and "\n" not in s and not s.startswith(("-", "?", ":", " ")) \
            and not s.endswith(" ") and ": " not in s and " #" not in s
    except yaml.YAMLError:
        plain_ok = False
    return s if plain_ok else json.dumps(s)


def _emit(node: Any, indent: int) -> list[str]:
    pad = " " * indent
    lines: list[str] = []
    if isinstance(node, Mapping):
        for k, v in node.items():
            if isinstance(v, Mapping) and v:
                lines.append(f"{pad}{k}:")
                lines += _emit(v, indent + 2)
            elif isinstance(v, (list, tuple)) and v:
                lines.append(f"{pad}{k}:")
                lines += _emit(v, indent + 2)
            elif isinstance(v, Mapping):
                lines.append(f"{pad}{k}: {{}}")
            elif isinstance(v, (list, tuple)):
                lines.append(f"{pad}{k}: []")
            else:
                lines.append(f"{pad}{k}: {_scalar(v)}")
    elif isinstance(node, (list, tuple)):
        for item in node:
            if isinstance(item, (Mapping, list, tuple)) and item:
                sub = _emit(item, indent + 2)
                sub[0] = f"{pad}- " + sub[0][indent + 2:]
                lines += sub
            else:
                lines.append(f"{pad}- {_scalar(item) if not isinstance(item, (Mapping, list, tuple)) else '[]'}")
    else:
        lines.append(pad + _scalar(node))
    return lines


def dump_yaml(node: Any) -> str:
    """Block YAML as yaml-cpp emits it (2-space indents, no trailing newline)."""
    return "\n".join(_emit(node, 0))


def dump_qos_yaml(profiles: Sequence[Mapping[str, Any]]) -> str:
    """The ``offered_qos_profiles`` channel metadata text (rosbag2's serialize_rclcpp_qos_vector)."""
    return dump_yaml(list(profiles)) if profiles else ""


def parse_qos_yaml(text: str | Sequence[Mapping[str, Any]] | None) -> list[dict[str, Any]]:
    """offered_qos_profiles from channel metadata or metadata.yaml (string or sequence, version 8 or 9)."""
    if not text:
        return []
    try:
        items = yaml.safe_load(text) if isinstance(text, str) else text
    except yaml.YAMLError as exc:
        raise BagError(f"offered_qos_profiles is not YAML: {str(exc).splitlines()[0]}") from None
    if not isinstance(items, list) or not all(isinstance(i, Mapping) for i in items):
        raise BagError("offered_qos_profiles is not a sequence of QoS profiles")
    return [dict(i) for i in items]


# --------------------------------------------------------------------------------------------------------------
# CDR helpers (fixed layouts, for the recorder's hot path)

def clock_ns(data: bytes) -> int:
    """Nanoseconds of a serialized rosgraph_msgs/Clock (or builtin_interfaces/Time) message."""
    sec, nsec = struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4)
    return sec * 1_000_000_000 + nsec


def stamp_ns(data: bytes) -> int:
    """Header stamp (ns) of a serialized message that starts with std_msgs/Header."""
    return clock_ns(data)


_STAMPED_TYPES = {"geometry_msgs/msg/Vector3Stamped", "geometry_msgs/msg/PointStamped",
                  "diagnostic_msgs/msg/DiagnosticArray", "rosgraph_msgs/msg/Clock"}


def has_leading_stamp(type_name: str) -> bool:
    """True when the serialized message starts with a Time (a Header, or Clock's time)."""
    if type_name in _STAMPED_TYPES:
        return True
    try:
        cls = get_message_class(type_name)
        fields = list(cls.get_fields_and_field_types().items())
    except (BagError, AttributeError):
        return False
    return bool(fields) and fields[0][1] in ("std_msgs/Header", "builtin_interfaces/Time")


# --------------------------------------------------------------------------------------------------------------
# Writer

@dataclass
class TopicInfo:
    """One topic of a bag, as rosbag2's ``topics_with_message_count`` entry describes it."""

    name: str
    type: str
    serialization_format: str = MESSAGE_ENCODING
    offered_qos_profiles: list[dict[str, Any]] = field(default_factory=list)
    type_description_hash: str = ""
    message_count: int = 0

    def as_metadata(self) -> dict[str, Any]:
        return {"topic_metadata": {"name": self.name, "type": self.type,
                                   "serialization_format": self.serialization_format,
                                   "offered_qos_profiles": list(self.offered_qos_profiles),
                                   "type_description_hash": self.type_description_hash},
                "message_count": self.message_count}


def _ros_distro() -> str:
    return os.environ.get("ROS_DISTRO") or "kilted"


class BagWriter:
    """Write one bag: a rosbag2 directory ``<dir>/<name>_0.mcap`` + ``metadata.yaml``, or a lone ``.mcap``.

    Parameters
    ----------
    path : str or Path
        A bag directory to create (must not exist, or be empty), or a file path ending in ``.mcap``.
    chunk_size : int
        Uncompressed bytes per chunk before it is compressed and written.
    flush_interval_s : float
        Wall-clock seconds after which a partly filled chunk is written anyway (and metadata.yaml
        rewritten), so that a killed recorder loses at most this much; 0 disables.
    compression : str
        ``"zstd"`` (default), ``"lz4"`` or ``"none"``.

    Raises :class:`BagError` when the path cannot be written (at once) or a write fails (disk full:
    at the failure; everything written before stays readable).
    """

    def __init__(self, path: str | Path, *, chunk_size: int = 512 * 1024, flush_interval_s: float = 1.0,
                 compression: str = "zstd"):
        from mcap.writer import CompressionType, IndexType, Writer

        path = Path(path)
        if path.suffix == ".mcap":
            self.dir = None
            self.mcap_path = path
        else:
            self.dir = path
            self.mcap_path = path / f"{path.name}_0.mcap"
        self.path = path
        try:
            if self.dir is not None:
                if self.dir.exists() and (not self.dir.is_dir() or any(self.dir.iterdir())):
                    raise BagError(f"cannot record to {self.dir}: it exists and is not an empty directory")
                self.dir.mkdir(parents=True, exist_ok=True)
            elif self.mcap_path.exists() and self.mcap_path.is_dir():
                raise BagError(f"cannot record to {self.mcap_path}: it is a directory")
            self._file = open(self.mcap_path, "wb")
        except OSError as exc:
            raise BagError(f"cannot record to {path}: {exc.strerror or exc}") from None
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in comp:
            raise BagError(f"unknown compression {compression!r} (zstd, lz4, none)")
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=comp[compression],
                              index_types=IndexType.ALL, repeat_channels=True, repeat_schemas=True,
                              use_chunking=True, use_statistics=True, use_summary_offsets=True, enable_crcs=True)
        self._lock = threading.RLock()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.topics: dict[str, TopicInfo] = {}
        self.message_count = 0
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.flush_interval_s = flush_interval_s
        self._last_flush = time.monotonic()
        self._failed: BagError | None = None
        self.closed = False
        self._guard(lambda: self._writer.start(profile=PROFILE, library=_library()))
        self._guard(self._flush_file)
        self._write_metadata_yaml()

    # -- error handling -------------------------------------------------------------------------------------
    def _guard(self, fn):
        if self._failed is not None:
            raise self._failed
        try:
            return fn()
        except OSError as exc:
            self._failed = BagError(f"writing {self.mcap_path} failed: {exc.strerror or exc} "
                                    f"(the {self.message_count_flushed} messages written before stay readable)")
            raise self._failed from None

    message_count_flushed = 0

    def _flush_file(self) -> None:
        self._file.flush()

    # -- API ------------------------------------------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, offered_qos_profiles: Sequence[Mapping[str, Any]] = (),
                  type_description_hash: str = "", message_definition_text: str | None = None) -> None:
        """Create the channel (and the schema of its type, once) for ``name``; a second call is a no-op."""
        with self._lock:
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
            if self.closed:
                raise BagError(f"bag {self.path} is closed")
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
            if self.closed:
                return
            self._guard(self._writer.flush)
            self.message_count_flushed = self.message_count
            self._last_flush = time.monotonic()
            self._write_metadata_yaml()

    def metadata(self) -> dict[str, Any]:
        """rosbag2_bagfile_information of what was written so far."""
        start = self.start_ns or 0
        duration = (self.end_ns - start) if self.end_ns is not None else 0
        rel = self.mcap_path.name
        return {
            "version": METADATA_VERSION,
            "storage_identifier": STORAGE_ID,
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self.message_count,
            "topics_with_message_count": [t.as_metadata() for t in self.topics.values()],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [rel],
            "files": [{"path": rel, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": self.message_count}],
            "custom_data": None,
            "ros_distro": _ros_distro(),
        }

    def _write_metadata_yaml(self) -> None:
        if self.dir is None:
            return
        text = dump_yaml({"rosbag2_bagfile_information": self.metadata()}) + "\n"
        tmp = self.dir / "metadata.yaml.tmp"
        try:
            tmp.write_text(text, encoding="utf-8")
            os.replace(tmp, self.dir / "metadata.yaml")
        except OSError as exc:
            if self._failed is None:
                self._failed = BagError(f"writing {self.dir / 'metadata.yaml'} failed: {exc.strerror or exc}")
            raise self._failed from None

    def close(self) -> None:
        """Write the last chunk, the rosbag2 metadata record, the summary and metadata.yaml; close the file."""
        with self._lock:
            if self.closed:
                return
            try:
                if self._failed is None:
                    self._guard(lambda: self._writer.add_metadata(
                        "rosbag2", {"serialized_metadata": dump_yaml(self.metadata())}))
                    self._guard(self._writer.finish)
                    self._guard(self._flush_file)
                    self.message_count_flushed = self.message_count
                    self._write_metadata_yaml()
            finally:
                self.closed = True
                try:
                    self._file.close()
                except OSError:
                    pass

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


# --------------------------------------------------------------------------------------------------------------
# Reader

class BagMessage(NamedTuple):
    """One stored message: its topic and type, the serialized bytes and the two MCAP times."""

    topic: str
    type: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:200]


class BagReader:
    """Open a rosbag2 directory (``metadata.yaml`` + ``.mcap``) or a lone ``.mcap`` file.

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

    Attributes: ``topics`` (name -> :class:`TopicInfo` with counts), ``message_count``,
    ``start_ns``, ``end_ns``, ``duration_ns``, ``complete`` (False when recovered), ``library``.
    """

    def __init__(self, path: str | Path, *, recover: bool = False, validate: bool = True):
        self.path = Path(path)
        self.recover = recover
        self.validate = validate
        self.metadata_yaml: dict[str, Any] | None = None
        self.mcap_path = self._locate()
        self.complete = True
        self.library = ""
        self.profile = ""
        self.topics: dict[str, TopicInfo] = {}
        self._channels: dict[int, tuple[str, str]] = {}
        self.message_count = 0
        self.start_ns = 0
        self.end_ns = 0
        self._scan()

    @property
    def duration_ns(self) -> int:
        return max(self.end_ns - self.start_ns, 0)

    def _locate(self) -> Path:
        p = self.path
        if not p.exists():
            raise BagError(f"bag {p} does not exist")
        if p.is_dir():
            meta = p / "metadata.yaml"
            if meta.is_file():
                try:
                    doc = yaml.safe_load(meta.read_text(encoding="utf-8"))
                    info = doc["rosbag2_bagfile_information"]
                except (yaml.YAMLError, TypeError, KeyError, UnicodeDecodeError, OSError) as exc:
                    raise BagError(f"{meta} is not rosbag2 metadata: {_first_line(exc)}") from None
                self.metadata_yaml = info
                storage = str(info.get("storage_identifier", ""))
                if storage != STORAGE_ID:
                    raise BagError(f"bag {p} uses storage {storage!r}; only mcap is supported")
                files = info.get("relative_file_paths") or []
                if not files:
                    raise BagError(f"bag {p}: metadata.yaml lists no files")
                if len(files) > 1:
                    raise BagError(f"bag {p} is split into {len(files)} files; only single-file bags are supported")
                f = p / files[0]
                if not f.is_file():
                    raise BagError(f"bag {p}: {files[0]} listed in metadata.yaml is missing")
                return f
            mcaps = sorted(p.glob("*.mcap"))
            if len(mcaps) == 1:
                return mcaps[0]
            if not mcaps:
                raise BagError(f"{p} is not a bag: no metadata.yaml and no .mcap file in it")
            raise BagError(f"{p} has no metadata.yaml and {len(mcaps)} .mcap files")
        return p

    # -- scanning -------------------------------------------------------------------------------------------
    def _open(self) -> io.BufferedReader:
        try:
            return open(self.mcap_path, "rb")
        except OSError as exc:
            raise BagError(f"cannot read {self.mcap_path}: {exc.strerror or exc}") from None

    def _scan(self) -> None:
        from mcap.reader import SeekingReader

        size = self.mcap_path.stat().st_size
        if size == 0:
            raise BagError(f"{self.mcap_path} is empty")
        with self._open() as f:
            magic = f.read(8)
            if magic != b"\x89MCAP0\r\n":
                raise BagError(f"{self.mcap_path} is not an MCAP file")
            f.seek(0)
            summary = None
            try:
                reader = SeekingReader(f, validate_crcs=True)
                header = reader.get_header()
                self.profile, self.library = header.profile, header.library
                summary = reader.get_summary()
            except Exception as exc:  # noqa: BLE001 -- any failure to find the summary
                summary = None
                why = _first_line(exc)
            else:
                why = "no summary"
            if summary is None or summary.statistics is None:
                if not self.recover:
                    raise BagError(f"{self.mcap_path} is truncated or unfinished ({why}); the recording did not "
                                   "close cleanly (open with recover=True / --recover to read its complete chunks)")
                self.complete = False
                self._scan_stream()
                return
        self._check_profile()
        if not summary.chunk_indexes and summary.statistics.message_count:
            raise BagError(f"{self.mcap_path} has no chunk index (not written by a rosbag2-style writer)")
        self._summary = summary
        for _cid, ch in summary.channels.items():
            sch = summary.schemas.get(ch.schema_id)
            self._add_channel(ch, sch)
        st = summary.statistics
        for cid, n in st.channel_message_counts.items():
            if cid in self._channels:
                self.topics[self._channels[cid][0]].message_count = n
        self.message_count = st.message_count
        self.start_ns, self.end_ns = (st.message_start_time, st.message_end_time) if st.message_count else (0, 0)
        if not self.validate:
            return
        # A full pass validates every chunk (CRC, decompression, record structure) before anyone relies on it.
        n = 0
        for _ in self._iter_raw():
            n += 1
        if n != self.message_count:
            raise BagError(f"{self.mcap_path} is corrupt: summary counts {self.message_count} messages, "
                           f"chunks hold {n}")

    def _check_profile(self) -> None:
        if self.profile != PROFILE:
            raise BagError(f"{self.mcap_path} is an MCAP file but not a ROS 2 bag (profile {self.profile!r}, "
                           f"expected 'ros2')")

    def _add_channel(self, ch: Any, sch: Any) -> None:
        if ch.message_encoding != MESSAGE_ENCODING:
            raise BagError(f"{self.mcap_path}: topic {ch.topic} has message encoding {ch.message_encoding!r}, "
                           f"not cdr")
        if sch is None or sch.encoding not in (SCHEMA_ENCODING, "ros2idl"):
            raise BagError(f"{self.mcap_path}: topic {ch.topic} has no ros2msg schema")
        self._channels[ch.id] = (ch.topic, sch.name)
        self.topics[ch.topic] = TopicInfo(ch.topic, sch.name, ch.message_encoding,
                                          parse_qos_yaml(ch.metadata.get("offered_qos_profiles", "")),
                                          ch.metadata.get("topic_type_hash", ""), 0)

    def _scan_stream(self) -> None:
        """Recovery: read records in file order up to the first incomplete one."""
        from mcap.records import Channel, Header, Message, Schema

        schemas: dict[int, Any] = {}
        self._recovered: list[BagMessage] = []
        counts: dict[str, int] = {}
        start = end = None
        for rec in self._stream_records():
            if isinstance(rec, Header):
                self.profile, self.library = rec.profile, rec.library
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
        if not self.profile:
            raise BagError(f"{self.mcap_path} is truncated before its header")
        for name, n in counts.items():
            self.topics[name].message_count = n
        self.message_count = len(self._recovered)
        self.start_ns, self.end_ns = (start or 0, end or 0)
        self._recovered.sort(key=lambda m: m.log_time_ns)

    def _stream_records(self) -> Iterator[Any]:
        from mcap.stream_reader import StreamReader

        with self._open() as f:
            reader = StreamReader(f, validate_crcs=True, record_size_limit=1 << 30)
            it = reader.records
            while True:
                try:
                    rec = next(it)
                except StopIteration:
                    return
                except Exception as exc:  # noqa: BLE001 -- the incomplete tail of a killed recording
                    self.recovery_note = f"stopped at the incomplete tail: {_first_line(exc)}"
                    return
                yield rec

    recovery_note = ""

    def _iter_raw(self, topics: Iterable[str] | None = None, start_ns: int | None = None) -> Iterator[BagMessage]:
        """Messages in log-time order through the mcap library's indexed reader (chunk CRCs checked)."""
        from mcap.reader import SeekingReader

        with self._open() as f:
            reader = SeekingReader(f, validate_crcs=True, record_size_limit=1 << 30)
            it = reader.iter_messages(topics=None if topics is None else list(topics), start_time=start_ns,
                                      log_time_order=True)
            while True:
                try:
                    _schema, channel, msg = next(it)
                except StopIteration:
                    return
                except Exception as exc:  # noqa: BLE001 -- any damage inside the data section
                    raise BagError(f"{self.mcap_path} is corrupt: {_first_line(exc)}") from None
                topic, type_name = self._channels[channel.id]
                yield BagMessage(topic, type_name, bytes(msg.data), msg.log_time, msg.publish_time)

    # -- API ------------------------------------------------------------------------------------------------
    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None) -> Iterator[BagMessage]:
        """Every message in log-time order (optionally only ``topics``, from log time ``start_ns`` on)."""
        want = set(topics) if topics is not None else None
        if not self.complete:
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
                yield m, deserialize_message(m.data, cls)
            except Exception as exc:  # noqa: BLE001
                raise BagError(f"{self.mcap_path}: a {m.type} message on {m.topic} does not deserialize: "
                               f"{_first_line(exc)}") from None

    def summary(self) -> dict[str, Any]:
        """JSON-able description: path, file, duration, counts per topic."""
        return {"path": str(self.path), "file": str(self.mcap_path), "complete": self.complete,
                "library": self.library, "message_count": self.message_count,
                "start_ns": self.start_ns, "end_ns": self.end_ns, "duration_s": self.duration_ns / 1e9,
                "topics": [{"name": t.name, "type": t.type, "count": t.message_count,
                            "qos": t.offered_qos_profiles, "type_hash": t.type_description_hash}
                           for t in sorted(self.topics.values(), key=lambda t: t.name)]}


# --------------------------------------------------------------------------------------------------------------
# Libration series of a recorded run (for plots, exports and tests)

@dataclass
class LibrationSeries:
    """The tether topics of one bag as arrays (one entry per published step)."""

    time_s: Any
    theta: Any
    theta_rate: Any
    psi: Any
    density: Any
    is_day: Any
    crossings: list[dict[str, float]]
    scenario: dict[str, Any] | None

    @property
    def orbit(self) -> Any:
        import numpy as np
        if self.psi.size == 0:
            return np.empty(0)
        return (self.psi - self.psi[0]) / (2 * math.pi)


def load_series(reader: BagReader) -> LibrationSeries:
    """Decode /tether/theta, theta_rate, psi, the atmosphere and the crossings of a bag."""
    import numpy as np

    want = ["/tether/theta", "/tether/theta_rate", "/tether/psi", "/atmosphere/density", "/atmosphere/is_day",
            "/tether/horizontal_crossing", "/tether/scenario"]
    vals: dict[str, list[float]] = {k: [] for k in want[:5]}
    times: list[float] = []
    crossings: list[dict[str, float]] = []
    scenario = None
    for m, msg in reader.decoded([t for t in want if t in reader.topics]):
        if m.topic == "/tether/horizontal_crossing":
            crossings.append({"time_s": msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9,
                              "orbit": msg.point.x, "direction": msg.point.y, "theta_rad": msg.point.z})
        elif m.topic == "/tether/scenario":
            try:
                scenario = json.loads(msg.data)
            except ValueError:
                scenario = None
        else:
            if m.topic == "/tether/theta":
                times.append(m.log_time_ns * 1e-9)
            vals[m.topic].append(float(msg.data))
    arr = {k: np.asarray(v, dtype=float) for k, v in vals.items()}
    return LibrationSeries(np.asarray(times), arr["/tether/theta"], arr["/tether/theta_rate"], arr["/tether/psi"],
                           arr["/atmosphere/density"], arr["/atmosphere/is_day"], crossings, scenario)
