"""QoS profiles as rosbag2 serializes them (``offered_qos_profiles``, metadata version 9 spelling).

:func:`qos_to_dict` turns an rclpy profile into one entry, :func:`check_qos_profile`
validates an entry read from a bag (every present field of the right type and
range, so a damaged bag is a :class:`~tether_sim.errors.BagError` naming the
field, never a crash in a player), :func:`qos_from_dict` makes the rclpy
profile a player publishes with.  rclpy is imported only by the two functions
that need it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import yaml

from tether_sim.bag.metadata import short
from tether_sim.bag.yaml_emit import dump_yaml
from tether_sim.errors import BagError

__all__ = ["INFINITE", "MAX_DEPTH", "qos_to_dict", "qos_from_dict", "check_qos_profile", "dump_qos_yaml",
           "parse_qos_yaml"]

INFINITE = {"sec": 9223372036, "nsec": 854775807}
"""RMW_DURATION_INFINITE as rosbag2 writes it."""
MAX_DEPTH = 100_000
"""The deepest history a bag's QoS may ask for (a player keeps at most this many messages per topic)."""
_MAX_PROFILES = 1000

_HISTORY = {1: "keep_last", 2: "keep_all", 0: "system_default", 3: "unknown"}
_RELIABILITY = {1: "reliable", 2: "best_effort", 0: "system_default", 3: "unknown", 4: "best_available"}
_DURABILITY = {1: "transient_local", 2: "volatile", 0: "system_default", 3: "unknown", 4: "best_available"}
_LIVELINESS = {1: "automatic", 3: "manual_by_topic", 0: "system_default", 4: "unknown", 5: "best_available"}
_POLICIES = {"history": _HISTORY, "reliability": _RELIABILITY, "durability": _DURABILITY,
             "liveliness": _LIVELINESS}
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")


def _duration_dict(d: Any) -> dict[str, int]:
    ns = int(d.nanoseconds) if hasattr(d, "nanoseconds") else int(d)
    if ns >= 9223372036854775807 or ns < 0:
        return dict(INFINITE)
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


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def check_qos_profile(d: Any, where: str = "offered_qos_profiles") -> dict[str, Any]:
    """``d`` as a dict when every field it has is usable; else BagError naming ``where`` and the field.

    Version 8 (policies as enum integers) and version 9 (strings) are both accepted; a
    field that is absent takes rosbag2's default when a profile is built.
    """
    if not isinstance(d, Mapping):
        raise BagError(f"{where}: a QoS profile is {type(d).__name__}, not a mapping")
    for name, table in _POLICIES.items():
        v = d.get(name)
        if v is None:
            continue
        if _is_int(v):
            if v not in table:
                raise BagError(f"{where}: {name} {v} is not one of {sorted(table)}")
        elif not isinstance(v, str) or v.lower() not in table.values():
            raise BagError(f"{where}: {name} {short(v)} is not one of {', '.join(sorted(table.values()))}")
    depth = d.get("depth", 0)
    if depth is not None and (not _is_int(depth) or not 0 <= depth <= MAX_DEPTH):
        raise BagError(f"{where}: depth {short(depth)} is not an integer in 0..{MAX_DEPTH}")
    for name in _DURATIONS:
        v = d.get(name)
        if v is None:
            continue
        if not isinstance(v, Mapping) or set(v) != {"sec", "nsec"}:
            raise BagError(f"{where}: {name} is not a mapping with sec and nsec")
        if not (_is_int(v["sec"]) and 0 <= v["sec"] <= INFINITE["sec"]):
            raise BagError(f"{where}: {name}.sec {short(v['sec'])} is not an integer in 0..{INFINITE['sec']}")
        if not (_is_int(v["nsec"]) and 0 <= v["nsec"] < 1_000_000_000):
            raise BagError(f"{where}: {name}.nsec {short(v['nsec'])} is not an integer in 0..999999999")
    avoid = d.get("avoid_ros_namespace_conventions")
    if avoid is not None and not isinstance(avoid, bool):
        raise BagError(f"{where}: avoid_ros_namespace_conventions {short(avoid)} is not true or false")
    return dict(d)


def _policy(value: Any, table: Mapping[int, str], default: int) -> int:
    if _is_int(value):  # metadata version <= 8 wrote the enum values
        return value if value in table else default
    inv = {v: k for k, v in table.items()}
    return inv.get(str(value).lower(), default)


def qos_from_dict(d: Mapping[str, Any], min_depth: int = 1, where: str = "offered_qos_profiles") -> Any:
    """An rclpy QoSProfile for publishing what ``d`` (one offered_qos_profiles entry) describes.

    DDS does not tell a subscriber the publisher's history, so recorded
    profiles say ``history: unknown, depth: 0`` (rosbag2 records the same);
    those become KEEP_LAST with depth ``max(depth, min_depth)``.  A field that is
    not usable is a BagError (see :func:`check_qos_profile`).
    """
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

    d = check_qos_profile(d, where)

    def dur(x: Any) -> Duration:
        if not isinstance(x, Mapping) or (x["sec"], x["nsec"]) == (INFINITE["sec"], INFINITE["nsec"]) \
                or (x["sec"], x["nsec"]) == (0, 0):
            return Duration()  # 0 = unspecified (infinite) in rclpy
        return Duration(seconds=x["sec"], nanoseconds=x["nsec"])

    hist = _policy(d.get("history") or "unknown", _HISTORY, 3)
    depth = max(d.get("depth") or 0, min_depth)
    rel = _policy(d.get("reliability") or "reliable", _RELIABILITY, 1)
    durab = _policy(d.get("durability") or "volatile", _DURABILITY, 2)
    live = _policy(d.get("liveliness") or "automatic", _LIVELINESS, 1)
    history = HistoryPolicy.KEEP_ALL if hist == 2 else HistoryPolicy.KEEP_LAST
    return QoSProfile(
        history=history, depth=depth,
        reliability=ReliabilityPolicy.BEST_EFFORT if rel == 2 else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if durab == 1 else DurabilityPolicy.VOLATILE,
        deadline=dur(d.get("deadline")), lifespan=dur(d.get("lifespan")),
        liveliness=LivelinessPolicy.MANUAL_BY_TOPIC if live == 3 else LivelinessPolicy.AUTOMATIC,
        liveliness_lease_duration=dur(d.get("liveliness_lease_duration")),
        avoid_ros_namespace_conventions=bool(d.get("avoid_ros_namespace_conventions", False)))


def dump_qos_yaml(profiles: Sequence[Mapping[str, Any]]) -> str:
    """The ``offered_qos_profiles`` channel metadata text (rosbag2's serialize_rclcpp_qos_vector)."""
    return dump_yaml(list(profiles)) if profiles else ""


def parse_qos_yaml(text: Any, where: str = "offered_qos_profiles") -> list[dict[str, Any]]:
    """offered_qos_profiles from channel metadata or metadata.yaml (string or sequence, version 8 or 9), checked."""
    if text is None or text == "" or text == []:
        return []
    if isinstance(text, str):
        try:
            items = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise BagError(f"{where} is not YAML: {str(exc).splitlines()[0]}") from None
        except RecursionError:
            raise BagError(f"{where} nests too deep") from None
    else:
        items = text
    if items is None:
        return []
    if not isinstance(items, list):
        raise BagError(f"{where} is not a sequence of QoS profiles")
    if len(items) > _MAX_PROFILES:
        raise BagError(f"{where} lists {len(items)} QoS profiles (at most {_MAX_PROFILES})")
    return [check_qos_profile(i, where) for i in items]
