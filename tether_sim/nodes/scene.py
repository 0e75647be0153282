"""``scene``: the 3D scene of the run as a visualization_msgs/MarkerArray on ``/tether/scene``.

::

    python -m tether_sim.nodes.scene                      # beside a running simulator (bringup runs it too)
    python -m tether_sim.nodes.scene --ros-args -p scene_period_s:=0.0   # one scene per sample

It listens to ``/tether/joint_states`` (theta, phi, l with the sim-time stamp) and
``/tether/scenario`` (Psi at the start, omega, the day/night arcs) and publishes, every
``scene_period_s`` of simulated time, one MarkerArray in the fixed frame ``orbit_frame``
(:mod:`tether_sim.protocol.scene`): main body, tether, subsatellite, local vertical and
horizontal, the steady-state direction theta_0 of the current arc, the Sun direction, an
orbit inset to scale (Earth, orbit, the Earth's shadow, the main body's place) and a text saying
day or night.  For a beads tether (``/tether/beads``, the shape of the sample with the same stamp)
the tether is drawn through its beads, with the chord main body -> subsatellite as a thin line,
the bead of the largest bow highlighted and the bow written beside it; a scene drawn before its
sample's shape came is drawn again when it comes.  Every marker's header.stamp is the sim time
of the sample it draws; the markers keep their namespace and id from scene to scene, so each scene
replaces the last.

Cost: the joint-state subscription carries a DDS content filter on the stamp
(``header.stamp.sec >= next due``, moved after every scene), so the samples between two scenes
never reach the executor; the samples that do are taken serialized (``raw=True``) and only the
stamp is read until a scene is due.  Without content filtering in the middleware every sample
costs one executor callback (measured: about a quarter more CPU for the bringup at full speed).
The last sample of a run is always drawn: at once when its stamp is the run's end
(from the scenario); without a content filter also after a pause or with an unknown end, by a
steady-clock timer once no newer sample has come for :data:`SETTLE_S` (with the filter a paused
run shows its last scene, at most ``scene_period_s`` old).

Bad input is ignored with a throttled warning: a scenario that is not the simulator's JSON,
a joint state without ``in_plane_libration`` or with non-finite values.
"""

from __future__ import annotations

import contextlib
import math
import struct
from collections.abc import Iterable, Sequence
from typing import Any

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PoseArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, String
from visualization_msgs.msg import Marker, MarkerArray

from tether_sim import topics
from tether_sim.bag import stamp_ns
from tether_sim.errors import TetherSimError
from tether_sim.nodes import qos, runner
from tether_sim.nodes.params import answer_set_parameters, check_update, declare_schema_parameters, schema_params
from tether_sim.nodes.stamps import guard_time_source, steady_clock
from tether_sim.protocol.scene import (
    FRAME,
    SceneScenario,
    SceneState,
    TetherShape,
    parse_scenario,
    scene_state,
    tether_shape,
)

__all__ = ["SceneNode", "build_markers", "joint_values", "main"]

DECLARED_NAMES = ("scene_period_s",)
"""The schema parameters this node declares."""

SETTLE_S = 0.5
"""Wall seconds without a new sample after which the latest (undrawn) sample is drawn."""
SHAPES_KEPT = 64
"""Bead shapes kept (the latest, by stamp) for the scenes still to be drawn."""
MAX_SHAPE_POINTS = 201
"""Most poses a /tether/beads message may have (the schema's 200 segments and the main body)."""

_IN, _OUT, _LEN = topics.JOINT_NAMES

FILTER = "header.stamp.sec >= %0"
"""DDS content filter of the joint-state subscription: only samples from the next scene's second on."""


def _time(t_ns: int) -> Time:
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def _color(r: float, g: float, b: float, a: float = 1.0) -> ColorRGBA:
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


def _p(v: Sequence[float], k: float = 1.0) -> Point:
    return Point(x=float(v[0]) * k, y=float(v[1]) * k, z=float(v[2]) * k)


def _z_to(v: Sequence[float], sign: float = 1.0) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) turning +z onto ``sign * v`` (a cylinder marker's axis is its z)."""
    n = math.sqrt(sum(c * c for c in v)) or 1.0
    a = [sign * c / n for c in v]
    w = 1.0 + a[2]  # 1 + z . a
    if w < 1e-12:  # a = -z: half a turn about x
        return (1.0, 0.0, 0.0, 0.0)
    q = (-a[1], a[0], 0.0, w)  # (z x a, 1 + z . a), normalised
    k = math.sqrt(sum(c * c for c in q))
    return (q[0] / k, q[1] / k, q[2] / k, q[3] / k)


def joint_values(msg: JointState, default_length_m: float) -> tuple[float, float, float]:
    """(theta rad, phi rad, l m) from a /tether/joint_states message; ValueError when theta is absent or not finite.

    ``out_of_plane_libration`` and ``tether_length`` may be absent (phi = 0, l = the scenario's length)."""
    names = list(msg.name)
    pos = list(msg.position)
    if len(pos) < len(names):
        raise ValueError(f"{len(names)} joint names but {len(pos)} positions")

    def get(name: str, default: float | None) -> float:
        if name in names:
            v = float(pos[names.index(name)])
        elif default is None:
            raise ValueError(f"no joint {name!r} (names: {names})")
        else:
            v = default
        if not math.isfinite(v):
            raise ValueError(f"{name} = {v!r} is not finite")
        return v

    return get(_IN, None), get(_OUT, 0.0), get(_LEN, default_length_m)


_STATIC: dict[tuple[object, ...], Marker] = {}
"""Markers that change only with the scenario (main body, inset Earth, orbit, label), built once."""


class _Markers:
    """One scene's markers in the order they are added; those that change only with the scenario are cached."""

    def __init__(self, stamp: Time) -> None:
        self.stamp = stamp
        self.markers: list[Marker] = []

    def add(self, ns: str, kind: int, color: ColorRGBA, scale: tuple[float, float, float], *,
            points: Iterable[Sequence[float]] = (), position: Sequence[float] | None = None,
            orientation: tuple[float, float, float, float] | None = None, text: str = "",
            static: tuple[object, ...] | None = None) -> Marker:
        """Append a marker in :data:`FRAME` (``static``: the cache key of one that only changes with the scenario)."""
        if static is not None:  # a marker that only changes with the scenario: built once, restamped
            key = (ns, *static)
            cached = _STATIC.get(key)
            if cached is not None:
                cached.header.stamp = self.stamp
                self.markers.append(cached)
                return cached
        m = Marker()
        m.header.frame_id = FRAME
        m.header.stamp = self.stamp
        m.ns, m.id, m.type, m.action = ns, 0, kind, Marker.ADD
        m.scale.x, m.scale.y, m.scale.z = scale
        m.color = color
        m.pose.orientation.w = 1.0
        if position is not None:
            m.pose.position = _p(position)
        if orientation is not None:
            q = m.pose.orientation
            q.x, q.y, q.z, q.w = orientation
        m.points = [_p(p) for p in points]
        m.text = text
        self.markers.append(m)
        if static is not None:
            if len(_STATIC) > 64:  # bounded: a long session of many scenarios
                _STATIC.clear()
            _STATIC[key] = m
        return m


def _add_tether(mk: _Markers, s: SceneState, l0: float) -> None:
    """Main body, tether, subsatellite, the local vertical and horizontal, the arc's steady state."""
    origin = (0.0, 0.0, 0.0)
    nadir = tuple(-c for c in s.zenith)
    mk.add("main_body", Marker.CUBE, _color(0.75, 0.75, 0.8), (0.06 * l0, 0.06 * l0, 0.06 * l0), static=(l0,))
    mk.add("tether", Marker.LINE_STRIP, _color(1.0, 0.55, 0.1), (0.006 * l0, 0.0, 0.0),
           points=(origin, s.subsatellite_m))
    mk.add("subsatellite", Marker.SPHERE, _color(0.9, 0.2, 0.2), (0.05 * l0,) * 3, position=s.subsatellite_m)
    mk.add("local_vertical", Marker.LINE_LIST, _color(1.0, 1.0, 1.0, 0.8), (0.003 * l0, 0.0, 0.0),
           points=([0.5 * l0 * c for c in s.zenith], [1.3 * l0 * c for c in nadir]))
    mk.add("local_horizontal", Marker.LINE_LIST, _color(0.2, 0.8, 1.0, 0.8), (0.003 * l0, 0.0, 0.0),
           points=([1.3 * l0 * c for c in s.along_track], [-1.3 * l0 * c for c in s.along_track]))
    # the steady state theta_0 of the arc (Eq. 4): where the drag and the gravity gradient balance
    if math.isfinite(s.equilibrium_rad):  # none where C_i >= 3
        eq = (-math.sin(s.equilibrium_rad), -math.cos(s.equilibrium_rad))
        eq_dir = [eq[0] * a + eq[1] * b for a, b in zip(s.along_track, s.zenith)]
        mk.add("steady_state", Marker.LINE_LIST, _color(0.6, 1.0, 0.6, 0.6), (0.002 * l0, 0.0, 0.0),
               points=(origin, [1.1 * l0 * c for c in eq_dir]))


def _add_inset(mk: _Markers, s: SceneState, l0: float, sun: ColorRGBA) -> None:
    """The orbit inset, to scale (scene_geometry): Earth, its cylindrical shadow (axis -x), orbit, main body."""
    c, re_, ro = s.inset_center_m, s.inset_earth_radius_m, s.inset_orbit_radius_m
    mk.add("inset_earth", Marker.SPHERE, _color(0.15, 0.35, 0.9), (2 * re_, 2 * re_, 2 * re_), position=c,
           static=(c, re_))
    shadow_len = 1.5 * ro
    mk.add("inset_shadow", Marker.CYLINDER, _color(0.05, 0.05, 0.15, 0.35), (2 * re_, 2 * re_, shadow_len),
           position=[c[i] - 0.5 * shadow_len * s.sun[i] for i in range(3)], orientation=_z_to(s.sun, -1.0))
    ring = [(c[0] + ro * math.cos(a), c[1] + ro * math.sin(a), c[2])
            for a in (2 * math.pi * i / 48 for i in range(49))]
    mk.add("inset_orbit", Marker.LINE_STRIP, _color(0.8, 0.8, 0.8, 0.7), (0.004 * l0, 0.0, 0.0), points=ring,
           static=(c, ro, l0))
    mk.add("inset_main_body", Marker.SPHERE, sun, (0.3 * l0,) * 3, position=s.inset_main_body_m)
    mk.add("inset_label", Marker.TEXT_VIEW_FACING, _color(0.8, 0.8, 0.8), (0.0, 0.0, 0.15 * l0),
           position=(c[0], c[1] - ro - 0.3 * l0, c[2]), text="orbit, Earth and shadow to scale; Sun along +x",
           static=(c, ro, l0))


def _add_beads(mk: _Markers, s: SceneState, l0: float, shape: TetherShape) -> None:
    """A beads tether: the strip through its beads (in place of the straight tether), the chord, the bow."""
    mk.markers[[m.ns for m in mk.markers].index("tether")].points = [_p(p) for p in shape.points_m]
    mk.add("tether_chord", Marker.LINE_LIST, _color(1.0, 1.0, 1.0, 0.5), (0.002 * l0, 0.0, 0.0),
           points=((0.0, 0.0, 0.0), s.subsatellite_m))
    mk.add("tether_beads", Marker.SPHERE_LIST, _color(1.0, 0.55, 0.1), (0.015 * l0,) * 3,
           points=shape.points_m[1:-1])
    bow = shape.points_m[shape.bow_index]
    mk.add("max_bow", Marker.SPHERE, _color(1.0, 0.2, 1.0), (0.03 * l0,) * 3, position=bow)
    mk.add("max_bow_label", Marker.TEXT_VIEW_FACING, _color(1.0, 0.2, 1.0), (0.0, 0.0, 0.1 * l0),
           position=(bow[0], bow[1], bow[2] + 0.1 * l0), text=f"bow {shape.bow_m:.2f} m")


def build_markers(s: SceneState, stamp: Time, scenario: SceneScenario, shape: TetherShape | None = None
                  ) -> MarkerArray:
    """The MarkerArray of one scene (ROS messages only; every marker in :data:`FRAME`, stamped ``stamp``);
    ``shape``: a beads tether's (drawn through its beads, with its chord and bow, markers after the rigid ones).

    The markers that change only with the scenario are the same objects from call to call (restamped and
    renumbered here), so a returned array is valid until the next call: publish it, do not keep it."""
    l0 = scenario.tether_length_m
    day = s.is_day
    mk = _Markers(stamp)
    _add_tether(mk, s, l0)
    sun = _color(1.0, 0.9, 0.1) if day else _color(0.35, 0.35, 0.35)
    mk.add("sun_direction", Marker.ARROW, sun, (0.01 * l0, 0.025 * l0, 0.05 * l0),
           points=([0.2 * l0 * c for c in s.sun], [1.8 * l0 * c for c in s.sun]))
    mk.add("sun_label", Marker.TEXT_VIEW_FACING, sun, (0.0, 0.0, 0.15 * l0),
           position=[1.95 * l0 * c for c in s.sun], text="Sun" if day else "Sun (eclipsed)")
    _add_inset(mk, s, l0, sun)
    where = "DAY" if day else "NIGHT (Earth shadow)"
    mk.add("status", Marker.TEXT_VIEW_FACING, _color(1.0, 1.0, 1.0), (0.0, 0.0, 0.15 * l0),
           position=(0.0, 1.6 * l0, 0.0),
           text=(f"{where}  orbit {s.orbit:.3f}  theta {math.degrees(s.theta_rad):+.1f} deg"
                 + (f"  phi {math.degrees(s.phi_rad):+.1f} deg" if s.phi_rad else "")
                 + (f"  l {s.length_m:.0f} m" if abs(s.length_m - l0) > 1e-9 * l0 else "")))
    if shape is not None:
        _add_beads(mk, s, l0, shape)
    for i, m in enumerate(mk.markers):
        m.id = i
    return MarkerArray(markers=mk.markers)


class SceneNode(Node):
    """Publishes the MarkerArray scene of the run every ``scene_period_s`` of sim time."""

    def __init__(self, **node_kwargs: Any):
        # no parameter services: six fewer entities in every wait of bringup's shared executor (each executor
        # turn scans them all); scene_period_s is set at start (-p)
        node_kwargs.setdefault("start_parameter_services", False)
        super().__init__("scene", **node_kwargs)
        guard_time_source(self)  # /clock with use_sim_time:=true (tether_sim.nodes.stamps)
        # no use_sim_time: the scene needs no clock (its times are the samples' stamps), and a time source would
        # add a /clock subscription, i.e. one more executor callback per sample
        self._values = declare_schema_parameters(self, (), names=DECLARED_NAMES)
        self._pub = self.create_publisher(MarkerArray, qos.SCENE, qos.TOPICS[qos.SCENE][1])
        self.create_subscription(String, qos.SCENARIO, self._on_scenario, qos.STATIC_READER_QOS)
        self._js_sub = self._subscribe_joint_states()
        self.create_subscription(PoseArray, qos.BEADS, self._on_beads, qos.TOPICS[qos.BEADS][1])
        self._shapes: dict[int, TetherShape] = {}  # stamp ns -> the beads tether's shape (the latest SHAPES_KEPT)
        self._drawn: tuple[bytes, int, bool] | None = None  # the last scene: sample, stamp, drawn with its shape
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_timer(SETTLE_S / 2, self._settle, clock=steady_clock())
        self._steady = steady_clock()
        self._scenario: SceneScenario | None = None
        self._next_ns: int | None = None  # stamp from which the next scene is due
        self._last_ns = -1  # stamp of the last sample seen
        self._pending: bytes | None = None  # the latest sample not drawn
        self._pending_since = 0
        self.published = 0
        """Scenes published so far."""
        self.samples_seen = 0
        """Joint-state messages that reached the callback (the content filter drops the others)."""

    def _subscribe_joint_states(self) -> Any:
        """The /tether/joint_states subscription, with a DDS content filter on the stamp where the middleware has
        one: samples before the next scene is due are then dropped by DDS and cost the executor nothing."""
        topic, profile = qos.JOINT_STATES, qos.TOPICS[qos.JOINT_STATES][1]
        self._filter_sec: int | None = 0
        try:
            from rclpy.subscription_content_filter_options import ContentFilterOptions

            sub = self.create_subscription(
                JointState, topic, self._on_joint_state, profile, raw=True,
                content_filter_options=ContentFilterOptions(filter_expression=FILTER, expression_parameters=["0"]))
            if sub.is_cft_enabled:
                return sub
            self.destroy_subscription(sub)
        except Exception as exc:  # an rmw without content filtering: every sample, the stamp checked here
            self.get_logger().info(f"no content filter on {topic} ({exc}): every sample is looked at")
        self._filter_sec = None
        return self.create_subscription(JointState, topic, self._on_joint_state, profile, raw=True)

    def _filter_from(self, sec: int) -> None:
        """Let DDS deliver only samples stamped at or after ``sec`` (whole seconds of sim time)."""
        if self._filter_sec is None or sec == self._filter_sec:
            return
        try:
            self._js_sub.set_content_filter(FILTER, [str(max(int(sec), 0))])
            self._filter_sec = sec
        except Exception as exc:  # keep every sample coming (the stamp is checked in the callback anyway)
            self.get_logger().warning(f"content filter on {qos.JOINT_STATES} failed ({exc}): unfiltered")
            with contextlib.suppress(Exception):
                self._js_sub.set_content_filter(FILTER, ["0"])
            self._filter_sec = None

    @property
    def period_ns(self) -> int:
        """Sim time between two scenes, ns."""
        return int(round(self._values["scene_period_s"] * 1e9))

    def _on_set_parameters(self, params: list[Parameter[Any]]) -> SetParametersResult:
        result = answer_set_parameters(self._values, params)
        if result.successful:
            self._values = check_update(self._values, params)
        return result

    def _on_scenario(self, msg: String) -> None:
        try:
            scenario = parse_scenario(msg.data)
        except TetherSimError as exc:
            self.get_logger().warning(f"ignoring {qos.SCENARIO}: {exc}", throttle_duration_sec=5.0)
            return
        self._scenario = scenario
        self._shapes.clear()
        self._drawn = None
        self._next_ns = None  # a new run (or reset): draw its first sample
        self._last_ns = -1
        self._filter_from(0)

    def _on_joint_state(self, data: bytes) -> None:
        self.samples_seen += 1
        try:
            t_ns = stamp_ns(data)
        except (ValueError, IndexError, struct.error) as exc:
            self.get_logger().warning(f"ignoring a {qos.JOINT_STATES} message: {exc}", throttle_duration_sec=5.0)
            return
        if t_ns < self._last_ns:  # time went back without a scenario (a new simulator): start over
            self._next_ns = None
        self._last_ns = t_ns
        if self._scenario is None:
            self.get_logger().warning(f"no {qos.SCENARIO} yet: not drawing", throttle_duration_sec=5.0)
            return
        last = t_ns >= int(self._scenario.end_s * 1e9) - 1000 if math.isfinite(self._scenario.end_s) else False
        if self._next_ns is not None and t_ns < self._next_ns and not last:  # the run's last sample: at once
            self._pending, self._pending_since = data, self._steady.now().nanoseconds
            return
        self._draw(data, t_ns, self._scenario)

    def _draw(self, data: bytes, t_ns: int, scenario: SceneScenario) -> None:
        self._pending = None
        try:
            msg = deserialize_message(data, JointState)
            theta, phi, length = joint_values(msg, scenario.tether_length_m)
            state = scene_state(scenario, t_ns * 1e-9, theta, phi, length)
        except (ValueError, TetherSimError, TypeError) as exc:
            self.get_logger().warning(f"ignoring a {qos.JOINT_STATES} message: {exc}", throttle_duration_sec=5.0)
            return
        shape = self._shapes.get(t_ns)
        self._pub.publish(build_markers(state, _time(t_ns), scenario, shape))
        self._drawn = (data, t_ns, shape is not None)
        self.published += 1
        p = self.period_ns  # on a grid of the period in sim time: on average one scene per period
        self._next_ns = (t_ns // p + 1) * p if p > 0 else t_ns
        sec = self._next_ns // 1_000_000_000
        if math.isfinite(scenario.end_s):
            sec = min(sec, int(scenario.end_s))  # the run's last sample gets through
        self._filter_from(sec)

    def _on_beads(self, msg: PoseArray) -> None:
        """A beads tether's shape: kept for the scene of its stamp (drawn again if that scene went out without)."""
        t_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if len(msg.poses) > MAX_SHAPE_POINTS:
            self.get_logger().warning(f"ignoring a {qos.BEADS} message: {len(msg.poses)} poses, at most "
                                      f"{MAX_SHAPE_POINTS}", throttle_duration_sec=5.0)
            return
        try:
            shape = tether_shape([(p.position.x, p.position.y, p.position.z) for p in msg.poses])
        except TetherSimError as exc:
            self.get_logger().warning(f"ignoring a {qos.BEADS} message: {exc}", throttle_duration_sec=5.0)
            return
        self._shapes[t_ns] = shape
        while len(self._shapes) > SHAPES_KEPT:
            del self._shapes[next(iter(self._shapes))]
        if self._drawn is not None and self._drawn[1] == t_ns and not self._drawn[2] and self._scenario is not None:
            self._draw(self._drawn[0], t_ns, self._scenario)

    def _settle(self) -> None:
        """Draw the latest sample once the stream has paused (the end of a run, a pause)."""
        if self._pending is not None and self._scenario is not None and \
                self._steady.now().nanoseconds - self._pending_since >= SETTLE_S * 1e9:
            data = self._pending
            try:
                t_ns = stamp_ns(data)
            except (ValueError, IndexError, struct.error):
                self._pending = None
                return
            self._draw(data, t_ns, self._scenario)


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``scene`` (``argv`` without the program name)."""
    return runner.main("scene", lambda _args: SceneNode(), argv, runner.first_line(__doc__),
                       schema_params((), DECLARED_NAMES))


if __name__ == "__main__":
    raise SystemExit(main())
