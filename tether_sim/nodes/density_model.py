"""``density_model``: the atmosphere authority; answers the simulator's density requests from the core's models.

Run alone::

    python -m tether_sim.nodes.density_model --ros-args --params-file msg_configs/paper_fig4.yaml

Density-source contract (what any replacement must do):

* subscribe to ``/atmosphere/density_request`` (geometry_msgs/PointStamped, reliable,
  volatile; ``point.x`` / ``point.y`` = Psi at the start / end of the step, rad,
  ``point.z`` = request number, ``header.frame_id`` = the requester's run id);
* answer every request, re-sends included, with one geometry_msgs/PointStamped on
  ``/atmosphere/density_stamped``: the request's header (stamp and frame_id) and
  ``point.z`` copied, ``point.x`` = the density at the step's midpoint
  ``(point.x + point.y) / 2`` (kg/m^3, as :meth:`DensityModel.step_density`),
  ``point.y`` = that midpoint; the simulator re-sends a request that stays open (an
  answer written before the source's writer matched its reader is lost), takes only the
  reply that carries its run id and the open number, and drops a late duplicate silently.

This node also publishes ``/atmosphere/density`` (std_msgs/Float64) and
``/atmosphere/is_day`` (std_msgs/Bool) once per (run id, request number).  Requests it cannot
use (a Psi that is not finite, end before start, beyond 1e9 rad) are ignored with a
throttled warning.  Parameters are checked as the simulator checks them (C_i < 3 for
both densities).  Use the same parameter file as the simulator so both agree on the
orbit (the day/night switch angles).  No numba here: the model's day weight is pure Python.
Clock: none needed (every time it uses is a message stamp; its timers are steady): no /clock
subscription unless ``use_sim_time:=true`` is given, and then a /clock that is not a time is ignored
with a warning (:func:`tether_sim.nodes.stamps.guard_time_source`).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Bool, Float64

from tether_sim.config.run_config import RunConfig
from tether_sim.core.density import DensityModel, make_model
from tether_sim.core.physics import TetherConfig
from tether_sim.nodes import qos, runner
from tether_sim.nodes.params import (
    add_parameter_callbacks,
    answer_set_parameters,
    check_update,
    declare_schema_parameters,
    schema_params,
)
from tether_sim.nodes.stamps import guard_time_source

__all__ = ["DensityModelNode", "build_model", "main"]

DECLARED_GROUPS = ("physics", "atmosphere")
"""The schema groups this node declares."""

MAX_REQUESTERS = 64
"""Requesters remembered for the display topics' one sample per request (least recently seen dropped first)."""
MAX_PSI_RAD = 1e9


def build_model(values: dict[str, Any]) -> DensityModel:
    """The core density model for (partial) schema values, with the simulator's physics check (C_i < 3)."""
    p = RunConfig.from_mapping(values)
    model = make_model(p)
    cfg = TetherConfig.from_params(p)
    for rho, name in ((model.rho_day, "rho_day_kg_m3"), (model.rho_night, "rho_night_kg_m3")):
        if not math.isfinite(cfg.drag_parameter(rho)):
            from tether_sim.errors import ParameterError
            raise ParameterError(name, f"gives a drag parameter that is not finite ({rho!r} kg/m^3)")
        cfg.check_density(rho, name)
    return model


class DensityModelNode(Node):
    """Answers each density request with the model density at the requested Psi."""

    def __init__(self, **node_kwargs: Any):
        super().__init__("density_model", **node_kwargs)
        guard_time_source(self)  # no foreign clock needed (tether_sim.nodes.stamps)
        self._values = declare_schema_parameters(self, DECLARED_GROUPS, build=build_model)
        self._model = build_model(self._values)
        self._pub = self.create_publisher(PointStamped, qos.DENSITY_STAMPED, qos.DENSITY_QOS)
        self._pub_density = self.create_publisher(Float64, qos.DENSITY, qos.DENSITY_QOS)
        self._pub_day = self.create_publisher(Bool, qos.IS_DAY, qos.STATE_QOS)
        self.create_subscription(PointStamped, qos.DENSITY_REQUEST, self._on_request, qos.REQUEST_QOS)
        add_parameter_callbacks(self, lambda params: answer_set_parameters(self._values, params, build=build_model),
                                self._after_set_parameters)
        self._answered: OrderedDict[str, float] = OrderedDict()  # requester run id -> last number answered
        d = self._model.describe()
        self.get_logger().info(f"density model {d['model']}: day {d['rho_day_kg_m3']:.4e}, "
                               f"night {d['rho_night_kg_m3']:.4e} kg/m^3")

    def _on_request(self, req: PointStamped) -> None:
        a, b, key = req.point.x, req.point.y, req.header.frame_id
        if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(req.point.z) and a <= b
                and abs(a) <= MAX_PSI_RAD and abs(b) <= MAX_PSI_RAD):
            self.get_logger().warning(f"ignoring a request on {qos.DENSITY_REQUEST}: need finite Psi start <= end "
                                      f"within +-{MAX_PSI_RAD:g} rad, got ({a!r}, {b!r}, number {req.point.z!r})",
                                      throttle_duration_sec=2.0)
            return
        rho = self._model.step_density(a, b)
        out = PointStamped(header=req.header)
        out.point.x, out.point.y, out.point.z = rho, 0.5 * (a + b), req.point.z
        # A re-send is answered again: the first answer may have gone out before this writer matched the
        # simulator's (volatile) reader, and the simulator drops a late duplicate silently.
        self._pub.publish(out)
        if self._answered.get(key) == req.point.z:
            return  # the display topics carry one sample per request
        self._answered[key] = req.point.z
        self._answered.move_to_end(key)
        while len(self._answered) > MAX_REQUESTERS:
            self._answered.popitem(last=False)
        self._pub_density.publish(Float64(data=rho))
        self._pub_day.publish(Bool(data=self._model.is_day(0.5 * (a + b))))

    def _after_set_parameters(self, params: list[Parameter[Any]]) -> None:
        if {p.name for p in params} & set(self._values):
            self._values = check_update(self._values, params)
            self._model = build_model(self._values)
            self.get_logger().info(f"density model now {self._model.describe()}")


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``density_model`` (``argv`` without the program name)."""
    return runner.main("density_model", lambda _args: DensityModelNode(), argv, runner.first_line(__doc__),
                       schema_params(DECLARED_GROUPS))


if __name__ == "__main__":
    raise SystemExit(main())
