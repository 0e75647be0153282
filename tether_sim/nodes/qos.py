"""QoS profiles of every tether_sim topic, derived from the ROS-free table :mod:`tether_sim.topics`.

Depths are chosen so nothing is lost at full speed: the lockstep pipeline moves a
few hundred to about a thousand steps/s here (``benchmarks/bench_ros.py``), so a
state depth of 5000 covers a subscriber that stalls for several seconds.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from tether_sim import topics as _t
from tether_sim.topics import (
    BEADS,
    CLOCK,
    CROSSING,
    DENSITY,
    DENSITY_REQUEST,
    DENSITY_STAMPED,
    DIAGNOSTICS,
    DRAG,
    EVENT_DEPTH,
    IS_DAY,
    JOINT_STATES,
    OUT_OF_PLANE,
    PSI,
    REEL_RATE_CMD,
    SCENARIO,
    SCENE,
    SEGMENTS,
    SLACK,
    STATE_DEPTH,
    THETA,
    THETA_RATE,
)

__all__ = [
    "STATE_DEPTH", "STATE_QOS", "CLOCK_QOS", "DENSITY_QOS", "REQUEST_QOS", "EVENT_QOS", "EVENT_DEPTH",
    "STATIC_QOS", "STATIC_READER_QOS", "DIAGNOSTICS_QOS", "PROFILES", "TOPICS",
    "REQUEST_DEPTH", "request_qos", "adapt_request",
    "THETA", "THETA_RATE", "PSI", "DRAG", "CLOCK", "SCENARIO", "DENSITY", "DENSITY_STAMPED", "DENSITY_REQUEST",
    "IS_DAY", "CROSSING", "DIAGNOSTICS", "JOINT_STATES", "REEL_RATE_CMD", "SCENE", "SLACK", "OUT_OF_PLANE",
    "BEADS", "SEGMENTS",
]


def _profile(cls: str) -> QoSProfile:
    latched = cls in ("event", "static")
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=_t.DEPTH[cls], reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


PROFILES: dict[str, QoSProfile] = {cls: _profile(cls) for cls in _t.DEPTH}
"""QoS class (see :mod:`tether_sim.topics`) -> profile."""

STATE_QOS = PROFILES["state"]
"""State streams (joint_states, theta, theta_rate, psi, drag, is_day, density): reliable, volatile, deep."""
CLOCK_QOS = STATE_QOS
"""/clock: published reliable (rclpy's time source subscribes best effort, depth 1, which matches)."""
DENSITY_QOS = STATE_QOS
"""Density replies: reliable, volatile (a reply to a past request must never reach a new run)."""
REQUEST_QOS = STATE_QOS
"""/atmosphere/density_request: reliable, volatile; the simulator re-sends the outstanding request while it
waits, so a density source started late (or restarted) sees only the request that is still open."""
EVENT_QOS = PROFILES["event"]
"""Events (/tether/horizontal_crossing): reliable, transient local, depth 100: late subscribers get past events."""
STATIC_QOS = PROFILES["static"]
"""Static information (/tether/scenario): reliable, transient local, depth 1 (the latest)."""
STATIC_READER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=16, reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""A consumer's /tether/scenario subscription: STATIC_QOS with room for 16 samples, so another writer's
latched or fresh sample taken in the same spin does not replace the run's own before it is read."""
DIAGNOSTICS_QOS = PROFILES["diagnostics"]
"""/diagnostics: the ROS default profile (reliable, volatile, depth 10), as diagnostic_aggregator expects."""

TOPICS: dict[str, tuple[str, QoSProfile]] = {t.name: (t.type, PROFILES[t.qos]) for t in _t.TOPICS}
"""name -> (type as "pkg/msg/Type", QoS): what a recorder needs to subscribe to everything."""


# --- the recorder's subscriptions ------------------------------------------------------------------------------
REQUEST_DEPTH = 20000
"""Subscription queue depth: DDS keeps this many unread messages per topic for the recorder.  (KEEP_ALL
would be capped by Fast DDS's default resource limits, 400 samples per instance; a reader whose queue is
full stops acknowledging and a publisher with a short KEEP_LAST history then overwrites what it has not
delivered.)"""


def request_qos(durability: DurabilityPolicy, reliability: ReliabilityPolicy) -> QoSProfile:
    """The recorder's subscription QoS: ``durability`` and ``reliability`` at depth REQUEST_DEPTH."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=REQUEST_DEPTH, reliability=reliability,
                      durability=durability)


def adapt_request(offers: Sequence[Any], topic: str) -> tuple[DurabilityPolicy, ReliabilityPolicy]:
    """rosbag2's Rosbag2QoS::adapt_request_to_offers: the request that connects to every publisher."""
    if not offers:
        return (DurabilityPolicy.TRANSIENT_LOCAL if topic in _t.LATCHED else DurabilityPolicy.VOLATILE,
                ReliabilityPolicy.RELIABLE)
    rel = ReliabilityPolicy.RELIABLE if all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers) \
        else ReliabilityPolicy.BEST_EFFORT
    dur = DurabilityPolicy.TRANSIENT_LOCAL if all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                                  for o in offers) else DurabilityPolicy.VOLATILE
    return dur, rel
