"""The one table of every tether_sim topic (ROS-free): name, ROS type, QoS class, latched or not, meaning.

The nodes' QoS profiles (:mod:`tether_sim.nodes.qos`), the recorder's topic list,
the bag readers and the CLI all derive from :data:`TOPICS`.  Helpers that add a
topic add one :class:`Topic` line here.

QoS classes (depths in :data:`DEPTH`; all reliable):

* ``state``: volatile, keep-last ``STATE_DEPTH`` (a subscriber may stall > 1 s at full speed);
* ``event``: transient local, keep-last 100 (late subscribers get past events);
* ``static``: transient local, keep-last 1 (the latest);
* ``diagnostics``: volatile, keep-last 10 (the ROS default profile, as diagnostic_aggregator expects).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Topic", "TOPICS", "BY_NAME", "DEPTH", "STATE_DEPTH", "EVENT_DEPTH", "LATCHED", "types",
           "THETA", "THETA_RATE", "PSI", "DRAG", "CLOCK", "SCENARIO", "DENSITY", "DENSITY_STAMPED",
           "DENSITY_REQUEST", "IS_DAY", "CROSSING", "DIAGNOSTICS", "JOINT_STATES", "REEL_RATE_CMD", "SCENE", "SLACK",
           "OUT_OF_PLANE", "BEADS", "SEGMENTS", "BEADS_PUBLISHER", "SEGMENT_NAME", "segment_names",
           "JOINT_NAMES"]

STATE_DEPTH = 5000
EVENT_DEPTH = 100
DEPTH = {"state": STATE_DEPTH, "event": EVENT_DEPTH, "static": 1, "diagnostics": 10}
"""Keep-last depth of each QoS class."""

JOINT_NAMES = ("in_plane_libration", "out_of_plane_libration", "tether_length")
"""Joint names of /tether/joint_states (and of the URDF): theta, phi, l."""
SEGMENT_NAME = "segment_{}"
"""Name of segment j (1 = the main body's, N = the subsatellite's) on /tether/segments and /tether/slack."""
BEADS_PUBLISHER = "simulator (tether_model beads)"
"""Publisher of the topics a beads run adds (a rigid run has no such writer)."""


def segment_names(n: int) -> list[str]:
    """Names of the N segments of a beads tether, main body's first."""
    return [SEGMENT_NAME.format(j) for j in range(1, n + 1)]


@dataclass(frozen=True)
class Topic:
    """One topic of the contract."""

    name: str
    type: str
    """ROS type name, ``pkg/msg/Type``."""
    qos: str
    """QoS class: state, event, static or diagnostics (see the module docstring)."""
    publisher: str
    """Who publishes it."""
    description: str

    @property
    def latched(self) -> bool:
        """Transient local: a late subscriber gets the past messages (up to the depth)."""
        return self.qos in ("event", "static")

    @property
    def depth(self) -> int:
        """History depth of the topic's QoS profile."""
        return DEPTH[self.qos]


THETA = "/tether/theta"
THETA_RATE = "/tether/theta_rate"
PSI = "/tether/psi"
DRAG = "/tether/drag"
CLOCK = "/clock"
SCENARIO = "/tether/scenario"
DENSITY = "/atmosphere/density"
DENSITY_STAMPED = "/atmosphere/density_stamped"
DENSITY_REQUEST = "/atmosphere/density_request"
IS_DAY = "/atmosphere/is_day"
CROSSING = "/tether/horizontal_crossing"
DIAGNOSTICS = "/diagnostics"
JOINT_STATES = "/tether/joint_states"
REEL_RATE_CMD = "/tether/reel_rate_cmd"
SCENE = "/tether/scene"
SLACK = "/tether/slack"
OUT_OF_PLANE = "/tether/out_of_plane"
BEADS = "/tether/beads"
SEGMENTS = "/tether/segments"

TOPICS: tuple[Topic, ...] = (
    Topic(JOINT_STATES, "sensor_msgs/msg/JointState", "state", "simulator",
          "the whole state per sample, header.stamp = sim time, header.frame_id = the run identity "
          "'<run_id>:<run number>'; names JOINT_NAMES; position [theta rad, phi rad, "
          "l m], velocity [dtheta/dt, dphi/dt rad/s, dl/dt m/s], effort [in-plane, out-of-plane drag torque N m, "
          "tension N]"),
    Topic(THETA, "std_msgs/msg/Float64", "state", "simulator",
          "theta, rad (one per step, unstamped; the initial state is on /tether/joint_states only)"),
    Topic(THETA_RATE, "std_msgs/msg/Float64", "state", "simulator", "dtheta/dt, rad/s (one per step)"),
    Topic(PSI, "std_msgs/msg/Float64", "state", "simulator", "true anomaly Psi, rad, unwrapped (one per step)"),
    Topic(DRAG, "geometry_msgs/msg/Vector3Stamped", "state", "simulator",
          "drag force on the subsatellite in frame lvlh, N (x along the orbital velocity); stamp = sim time"),
    Topic(CLOCK, "rosgraph_msgs/msg/Clock", "state", "simulator",
          "sim time of every step (the time authority; the initial state at t = 0 has none)"),
    Topic(SCENARIO, "std_msgs/msg/String", "static", "simulator",
          "JSON: the run's parameters, derived quantities, Psi/theta at the start, step count"),
    Topic(DENSITY_REQUEST, "geometry_msgs/msg/PointStamped", "state", "simulator",
          "lockstep density request: point.x/y = Psi at step start/end rad, point.z = request number, "
          "header.stamp = sim time of the step start, header.frame_id = the simulator's run id"),
    Topic(DENSITY_STAMPED, "geometry_msgs/msg/PointStamped", "state", "density source (density_model, or the "
          "simulator's internal model)",
          "the density of each step: point.x = rho kg/m^3 (at the step midpoint), point.y = midpoint Psi rad, "
          "point.z = request number; header = the request's (stamp = sim time of the step start, frame_id = "
          "the requester's run id): the reply the simulator matches to its request"),
    Topic(DENSITY, "std_msgs/msg/Float64", "state", "density source",
          "the density of each step, kg/m^3 (unstamped, kept for compatibility; never drives a step)"),
    Topic(IS_DAY, "std_msgs/msg/Bool", "state", "density source", "day (true) or night at the step midpoint"),
    Topic(CROSSING, "geometry_msgs/msg/PointStamped", "event", "monitor",
          "a crossing of the local horizontal: point.x = orbit, point.y = direction +-1, point.z = horizontal rad; "
          "stamp = sim time"),
    Topic(SLACK, "geometry_msgs/msg/PointStamped", "event", "monitor",
          "the tether went slack (tension <= 0): point.x = orbit, point.y = tension N, point.z = length m; "
          "stamp = sim time; header.frame_id 'orbit' for the whole tether, 'segment_<j>' for segment j of a beads "
          "tether going slack (point.y, point.z: that segment's tension and length)"),
    Topic(OUT_OF_PLANE, "geometry_msgs/msg/PointStamped", "event", "monitor",
          "|phi| rose above out_of_plane_warn_deg: point.x = orbit, point.y = phi rad, point.z = threshold rad; "
          "stamp = sim time"),
    Topic(DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray", "diagnostics", "monitor",
          "libration status (OK / WARN / ERROR) once a second and on every change"),
    Topic(REEL_RATE_CMD, "sensor_msgs/msg/JointState", "state", "controller",
          "commanded reel rate: name [tether_length], velocity [dl/dt m/s]; header.stamp = the stamp of the "
          "/tether/joint_states sample it answers"),
    Topic(SCENE, "visualization_msgs/msg/MarkerArray", "state", "scene (viz)",
          "3D scene in frame orbit_frame: main body, tether (through its beads, with the chord and the largest "
          "bow, for a beads run), subsatellite, local vertical/horizontal, sun"),
    Topic(BEADS, "geometry_msgs/msg/PoseArray", "state", BEADS_PUBLISHER,
          "the bead tether's shape with every /tether/joint_states sample: poses = main body, inner beads, "
          "subsatellite (positions m from the main body in frame orbit_frame, orientation identity); header.stamp "
          "= sim time of the sample"),
    Topic(SEGMENTS, "sensor_msgs/msg/JointState", "state", BEADS_PUBLISHER,
          "the bead tether's segments with every /tether/joint_states sample: names segment_1 (main body's) .. "
          "segment_N, position = length m, effort = elastic tension N (0: slack); header as /tether/joint_states"),
)

BY_NAME: dict[str, Topic] = {t.name: t for t in TOPICS}
LATCHED: frozenset[str] = frozenset(t.name for t in TOPICS if t.latched)
"""Topics published transient local."""


def types() -> dict[str, str]:
    """name -> ROS type of every topic (e.g. a recorder's default topic list)."""
    return {t.name: t.type for t in TOPICS}
