"""rosbag2's bag metadata: the constants of the format, :class:`TopicInfo`, and ``metadata.yaml``.

``metadata.yaml`` holds ``rosbag2_bagfile_information`` (version 9, as Jazzy and
Kilted write it).  :func:`bagfile_information` builds it for a writer;
:func:`read_metadata_yaml` reads one back and checks every field a reader
relies on, so a hostile file is one :class:`~tether_sim.errors.BagError`
line naming the field.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from tether_sim.errors import BagError

__all__ = ["METADATA_VERSION", "PROFILE", "SCHEMA_ENCODING", "MESSAGE_ENCODING", "STORAGE_ID", "TopicInfo",
           "bagfile_information", "read_metadata_yaml", "first_line", "short", "MAX_METADATA_BYTES"]

METADATA_VERSION = 9
"""rosbag2 metadata version written (Jazzy and later: QoS policies as strings)."""
PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
STORAGE_ID = "mcap"
MAX_METADATA_BYTES = 16 * 1024 * 1024
"""A metadata.yaml larger than this is refused unread (rosbag2's own files are a few kB)."""


def first_line(exc: BaseException) -> str:
    """The first line of an exception's message (at most 200 characters), or its type name."""
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:200]


def short(value: Any) -> str:
    """A value of a hostile file for a message: at most ~40 characters, never the repr of a container."""
    if isinstance(value, str):
        return repr(value[:40]) + ("..." if len(value) > 40 else "")
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**30:
        return "a huge integer"
    if value is None or isinstance(value, (bool, int, float)):
        return repr(value)[:40]
    return f"a {type(value).__name__}"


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
        """This topic's entry of rosbag2_bagfile_information's topics_with_message_count."""
        return {"topic_metadata": {"name": self.name, "type": self.type,
                                   "serialization_format": self.serialization_format,
                                   "offered_qos_profiles": list(self.offered_qos_profiles),
                                   "type_description_hash": self.type_description_hash},
                "message_count": self.message_count}


def _ros_distro() -> str:
    return os.environ.get("ROS_DISTRO") or "kilted"


def bagfile_information(file_name: str, topics: list[TopicInfo], message_count: int, start_ns: int | None,
                        end_ns: int | None) -> dict[str, Any]:
    """``rosbag2_bagfile_information`` of a single-file bag."""
    start = start_ns or 0
    duration = (end_ns - start) if end_ns is not None else 0
    return {
        "version": METADATA_VERSION,
        "storage_identifier": STORAGE_ID,
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": message_count,
        "topics_with_message_count": [t.as_metadata() for t in topics],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [{"path": file_name, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": message_count}],
        "custom_data": None,
        "ros_distro": _ros_distro(),
    }


def read_metadata_yaml(bag_dir: Path) -> Path:
    """The one storage file a bag directory's ``metadata.yaml`` names (checked: mcap, one file, present).

    Only the fields a reader needs are relied on (storage_identifier, relative_file_paths);
    the counts and topics come from the MCAP file's own summary.
    """
    meta = bag_dir / "metadata.yaml"
    try:
        size = meta.stat().st_size
    except OSError as exc:
        raise BagError(f"cannot read {meta}: {exc.strerror or exc}") from None
    if size > MAX_METADATA_BYTES:
        raise BagError(f"{meta} is larger than {MAX_METADATA_BYTES // (1024 * 1024)} MiB: not rosbag2 metadata")
    try:
        doc = yaml.safe_load(meta.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError, OSError, RecursionError, ValueError) as exc:
        raise BagError(f"{meta} is not rosbag2 metadata: {first_line(exc)}") from None
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"{meta} is not rosbag2 metadata: rosbag2_bagfile_information is "
                       f"{'missing' if not isinstance(doc, dict) or info is None else type(info).__name__}, "
                       "not a mapping")
    storage = info.get("storage_identifier", "")
    if storage != STORAGE_ID:
        raise BagError(f"bag {bag_dir} uses storage {short(storage)}; only mcap is supported")
    files = info.get("relative_file_paths")
    if files is None or files == []:
        raise BagError(f"bag {bag_dir}: metadata.yaml lists no files")
    if not isinstance(files, list):
        raise BagError(f"bag {bag_dir}: relative_file_paths in metadata.yaml is not a list of file names")
    if len(files) > 1:
        raise BagError(f"bag {bag_dir} is split into {len(files)} files; only single-file bags are supported")
    name = files[0]
    if not isinstance(name, str) or not name or "\0" in name or len(name) > 4096:
        raise BagError(f"bag {bag_dir}: relative_file_paths in metadata.yaml holds {short(name)}, "
                       "not a file name")
    f = bag_dir / name
    try:
        present = f.is_file()
    except (OSError, ValueError):
        present = False
    if not present:
        raise BagError(f"bag {bag_dir}: {name[:200]} listed in metadata.yaml is missing")
    return f
