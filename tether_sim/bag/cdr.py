"""CDR helpers with fixed layouts, for the recorder's hot path (no full deserialization).

A serialized ROS 2 message is a 4-byte encapsulation header (byte 1: 1 = little
endian) and the CDR body; a message that starts with a ``std_msgs/Header`` or a
``builtin_interfaces/Time`` has ``int32 sec, uint32 nanosec`` right after it.
"""

from __future__ import annotations

import struct

from tether_sim.bag.msgdefs import get_message_class
from tether_sim.errors import BagError

__all__ = ["clock_ns", "stamp_ns", "has_leading_stamp"]

_STAMPED_TYPES = {"geometry_msgs/msg/Vector3Stamped", "geometry_msgs/msg/PointStamped",
                  "diagnostic_msgs/msg/DiagnosticArray", "rosgraph_msgs/msg/Clock",
                  "sensor_msgs/msg/JointState"}


def clock_ns(data: bytes) -> int:
    """Nanoseconds of a serialized rosgraph_msgs/Clock (or builtin_interfaces/Time) message.

    Raises :class:`ValueError` when ``data`` is not a CDR payload with a time: shorter than the
    header and the time (12 bytes), an unknown encapsulation, or ``nanosec`` >= 1e9.  A negative
    ``sec`` is well formed and returned as it is (the caller decides what it means).
    """
    if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):
        raise ValueError(f"not a serialized time ({len(data)} bytes, encapsulation {bytes(data[:2]).hex() or '-'})")
    sec, nsec = struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4)
    if nsec >= 1_000_000_000:
        raise ValueError(f"nanosec {nsec} is not below 1e9")
    return int(sec) * 1_000_000_000 + int(nsec)


def stamp_ns(data: bytes) -> int:
    """Header stamp (ns) of a serialized message that starts with std_msgs/Header (:func:`clock_ns`'s errors)."""
    return clock_ns(data)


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
