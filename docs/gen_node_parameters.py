"""Write ``docs/data/node_parameters.json``: the schema parameters each node declares, asked of the nodes.

Each node that declares schema parameters is made in-process (no spin, nothing published) and
asked for its parameter names; the file maps node name -> those names in schema order.  The
docs' "which node declares which parameter" table is rendered from it (``docs/hooks.py``), and
``test/test_docs.py`` makes the nodes again and compares, so the table follows the code.

Usage (loopback, a domain of your own)::

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=57 .venv/bin/python docs/gen_node_parameters.py
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path[:1]:
    sys.path.insert(0, str(ROOT))

OUT = ROOT / "docs" / "data" / "node_parameters.json"

# node module -> (class name, parameter overrides it needs to start at all)
NODES: dict[str, tuple[str, dict[str, Any]]] = {
    "simulator": ("SimulatorNode", {}),
    "density_model": ("DensityModelNode", {}),
    "monitor": ("MonitorNode", {}),
    "scene": ("SceneNode", {}),
    "controller": ("ControllerNode", {"controller": "rupp"}),  # without a law the controller refuses to start
}


def declared(domain_id: int) -> dict[str, list[str]]:
    """node name -> the schema parameters it declares, in schema order, from the nodes themselves."""
    import importlib

    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from tether_sim.config.schema import PARAMS

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    out: dict[str, list[str]] = {}
    try:
        for module, (cls, overrides) in NODES.items():
            node_cls = getattr(importlib.import_module(f"tether_sim.nodes.{module}"), cls)
            node = node_cls(context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
            try:
                names = set(node.get_parameters_by_prefix("").keys()) | set(node._parameters)  # noqa: SLF001
                out[module] = [p.name for p in PARAMS if p.name in names]
            finally:
                node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    return out


def text(data: dict[str, list[str]]) -> str:
    """The file's content (stable: one node per line)."""
    lines = [f"  {json.dumps(k)}: {json.dumps(v)}" for k, v in data.items()]
    return "{\n" + ",\n".join(lines) + "\n}\n"


def main() -> int:
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    domain = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(text(declared(domain)), encoding="utf-8")
    print(f"wrote {OUT.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
