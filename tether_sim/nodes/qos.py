"""Topic names and QoS profiles of every tether_sim topic (one place, imported by all nodes and the recorder).

Depths are chosen so nothing is lost at full speed: the simulator is paced by
the density round trip (about 4000 steps/s at most on one core here), so a
state depth of 5000 covers a subscriber that stalls for more than a second.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = [
    "STATE_DEPTH", "STATE_QOS", "CLOCK_QOS", "DENSITY_QOS", "REQUEST_QOS", "EVENT_QOS", "EVENT_DEPTH",
    "STATIC_QOS", "DIAGNOSTICS_QOS", "TOPICS", "topic_qos",
    "THETA", "THETA_RATE", "PSI", "DRAG", "CLOCK", "SCENARIO", "DENSITY", "DENSITY_REQUEST", "IS_DAY",
    "CROSSING", "DIAGNOSTICS",
]

STATE_DEPTH = 5000
EVENT_DEPTH = 100

STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STATE_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
"""State streams (theta, theta_rate, psi, drag, is_day): reliable, volatile, depth STATE_DEPTH."""

CLOCK_QOS = STATE_QOS
"""/clock: published reliable (rclpy's time source subscribes best effort, depth 1, which matches)."""

DENSITY_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STATE_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
"""/atmosphere/density replies: reliable, volatile (a reply to a past request must never reach a new run)."""

REQUEST_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STATE_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
"""/atmosphere/density_request: reliable, volatile; the simulator re-sends the outstanding request while it
waits, so a density source started late (or restarted) sees only the request that is still open."""

EVENT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=EVENT_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Events (/tether/horizontal_crossing): reliable, transient local, depth 100: late subscribers get past events."""

STATIC_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Static information (/tether/scenario): reliable, transient local, depth 1 (the latest)."""

DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
"""/diagnostics: the ROS default profile (reliable, volatile, depth 10), as diagnostic_aggregator expects."""

THETA = "/tether/theta"
THETA_RATE = "/tether/theta_rate"
PSI = "/tether/psi"
DRAG = "/tether/drag"
CLOCK = "/clock"
SCENARIO = "/tether/scenario"
DENSITY = "/atmosphere/density"
DENSITY_REQUEST = "/atmosphere/density_request"
IS_DAY = "/atmosphere/is_day"
CROSSING = "/tether/horizontal_crossing"
DIAGNOSTICS = "/diagnostics"

# name -> (type as "pkg/msg/Type", QoS): what a recorder needs to subscribe to everything.
TOPICS: dict[str, tuple[str, QoSProfile]] = {
    THETA: ("std_msgs/msg/Float64", STATE_QOS),
    THETA_RATE: ("std_msgs/msg/Float64", STATE_QOS),
    PSI: ("std_msgs/msg/Float64", STATE_QOS),
    DRAG: ("geometry_msgs/msg/Vector3Stamped", STATE_QOS),
    CLOCK: ("rosgraph_msgs/msg/Clock", CLOCK_QOS),
    SCENARIO: ("std_msgs/msg/String", STATIC_QOS),
    DENSITY: ("std_msgs/msg/Float64", DENSITY_QOS),
    DENSITY_REQUEST: ("geometry_msgs/msg/PointStamped", REQUEST_QOS),
    IS_DAY: ("std_msgs/msg/Bool", STATE_QOS),
    CROSSING: ("geometry_msgs/msg/PointStamped", EVENT_QOS),
    DIAGNOSTICS: ("diagnostic_msgs/msg/DiagnosticArray", DIAGNOSTICS_QOS),
}


def topic_qos(name: str) -> QoSProfile:
    """The QoS profile of topic ``name`` (one of :data:`TOPICS`)."""
    return TOPICS[name][1]
