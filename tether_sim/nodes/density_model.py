"""``density_model``: the atmosphere authority; answers the simulator's density requests from the core's models.

Run alone::

    python -m tether_sim.nodes.density_model --ros-args --params-file msg_configs/paper_fig4.yaml

Density-source contract (what any replacement must do):

* subscribe to ``/atmosphere/density_request`` (geometry_msgs/PointStamped, reliable,
  volatile; ``point.x`` / ``point.y`` = Psi at the start / end of the step, rad,
  ``point.z`` = request number);
* for every request number of a given publisher answer exactly once, with one
  std_msgs/Float64 on ``/atmosphere/density`` (kg/m^3 at the step's midpoint
  ``(point.x + point.y) / 2``, as :meth:`DensityModel.step_density`; reliable):
  the simulator re-sends a request that stays open, and a second answer would be
  taken for the next step;
* run alone: the first reply to an open request is the step's density.

A source that only publishes ``/atmosphere/density`` at its own rate (e.g.
``ros2 topic pub``) also works: each message then drives one step with that
density.  This node also publishes ``/atmosphere/is_day`` (std_msgs/Bool) for every
answered request.  Use the same parameter file as the simulator so both agree on
the orbit (the day/night switch angles).
"""

from __future__ import annotations

from typing import Any

from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Bool, Float64

from ..density import DensityModel, make_model
from ..schema import validate
from . import qos
from .params import answer_set_parameters, check_update, declare_schema_parameters, run_node, use_sim_time_by_default

__all__ = ["DensityModelNode", "build_model", "main"]


def build_model(values: dict[str, Any]) -> DensityModel:
    """The core density model for (partial) schema values."""
    return make_model(validate(values))


class DensityModelNode(Node):
    """Answers each density request with the model density at the requested Psi."""

    def __init__(self, **node_kwargs: Any):
        super().__init__("density_model", **node_kwargs)
        use_sim_time_by_default(self)
        self._values = declare_schema_parameters(self, ("physics", "atmosphere"), build=build_model)
        self._model = build_model(self._values)
        self._pub_density = self.create_publisher(Float64, qos.DENSITY, qos.DENSITY_QOS)
        self._pub_day = self.create_publisher(Bool, qos.IS_DAY, qos.STATE_QOS)
        self.create_subscription(PointStamped, qos.DENSITY_REQUEST, self._on_request, qos.REQUEST_QOS)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        self._answered: dict[bytes, float] = {}  # requester gid -> last request number answered
        d = self._model.describe()
        self.get_logger().info(f"density model {d['model']}: day {d['rho_day_kg_m3']:.4e}, "
                               f"night {d['rho_night_kg_m3']:.4e} kg/m^3")

    def _on_request(self, req: PointStamped, info: dict) -> None:
        gid = info.get("publisher_gid") if isinstance(info, dict) else None
        key = bytes(gid["data"]) if gid else b""
        if self._answered.get(key) == req.point.z:
            return  # a re-send of a request already answered: one answer per request
        self._answered[key] = req.point.z
        a, b = req.point.x, req.point.y
        self._pub_density.publish(Float64(data=self._model.step_density(a, b)))
        self._pub_day.publish(Bool(data=self._model.is_day(0.5 * (a + b))))

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        return answer_set_parameters(self._values, params, build=build_model)

    def _after_set_parameters(self, params: list[Parameter]) -> None:
        if {p.name for p in params} & set(self._values):
            self._values = check_update(self._values, params)
            self._model = build_model(self._values)
            self.get_logger().info(f"density model now {self._model.describe()}")


def main(argv: list[str] | None = None) -> int:
    """Console script ``density_model``."""
    return run_node(DensityModelNode, "density_model", argv)


if __name__ == "__main__":
    raise SystemExit(main())
