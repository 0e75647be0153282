"""MkDocs hook: the tables and numbers of the docs, generated from the code at build time.

A page asks for a table with a marker on a line of its own, ``<!-- table: NAME -->``, and for one
number inline with ``<!-- value: NAME -->``.  NAME is a key of :data:`TABLES` or :func:`values`;
an unknown NAME fails the build, so a page can never show a table that is not generated.

* ``topics``, ``qos``: :data:`tether_sim.topics.TOPICS` and :data:`tether_sim.topics.DEPTH`;
* ``parameters``: :data:`tether_sim.config.schema.PARAMS`;
* ``node-parameters``, ``node-parameter-counts``: ``docs/data/node_parameters.json``, which
  ``docs/gen_node_parameters.py`` writes from the nodes themselves (each node started in-process and
  asked for its parameters; ``test/test_docs.py`` checks that the file equals a fresh run);
* ``img.FILE.KEY...`` values: the number at that key path of ``docs/img/FILE.json``, the JSON summary the
  command under each figure writes beside it, optionally with a format spec after the name
  (``<!-- value: img.sweep_nrlmsis.floquet_comparison.crossing_agreement .1% -->`` -> ``93.7%``);
* ``paper-example``: the paper's numerical example, computed by the core (``Simulation.summary()`` of the
  ``paper_fig4`` scenario) beside the paper's own values;
* ``simulator.runtime``: the parameters the simulator applies at once (``RUNTIME`` in
  ``tether_sim/nodes/simulator.py``, read from the source: the docs build imports no ROS);
* ``reference-bag`` and the ``bag.*`` values: ``tether-sim bag info --json`` of
  ``bags/reference/paper_fig4`` (the same function, :func:`tether_sim.bag.report.bag_info`).

The repository root goes first on ``sys.path``, so a build documents the checkout it runs in.
"""

from __future__ import annotations

import ast
import json
import math
import re
import sys
import warnings
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path[:1]:
    sys.path.insert(0, str(ROOT))

# lark (under mcap_ros2's message parser) imports sre_parse; the warning is noise in every build log
warnings.filterwarnings("ignore", message="module 'sre_(parse|constants)' is deprecated", category=DeprecationWarning)

NODE_PARAMETERS = ROOT / "docs" / "data" / "node_parameters.json"
REFERENCE_BAG = ROOT / "bags" / "reference" / "paper_fig4"

_TABLE = re.compile(r"^<!-- table: ([a-z0-9-]+) -->$", re.MULTILINE)
_VALUE = re.compile(r"<!-- value: ([a-z0-9_.-]+)(?: ([^ ]+))? -->")


def _cell(text: Any) -> str:
    """A Markdown table cell: pipes escaped, no line breaks."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def _table(header: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _type_short(ros_type: str) -> str:
    pkg, _, name = ros_type.split("/")
    return f"{pkg}/{name}"


def topics_table() -> str:
    """Every topic of :data:`tether_sim.topics.TOPICS`: name, type, QoS class, latched, publisher, meaning."""
    from tether_sim.topics import TOPICS

    rows = [[f"`{t.name}`", _type_short(t.type), f"{t.qos} (depth {t.depth})", "yes" if t.latched else "no",
             t.publisher, t.description] for t in TOPICS]
    return _table(["topic", "type", "QoS class", "latched", "publisher", "meaning"], rows)


def qos_table() -> str:
    """Each QoS class of :data:`tether_sim.topics.DEPTH` with its profile and its topics."""
    from tether_sim.topics import DEPTH, TOPICS

    rows = []
    for cls, depth in DEPTH.items():
        names = [t.name for t in TOPICS if t.qos == cls]
        latched = cls in ("event", "static")
        rows.append([cls, "reliable", "transient local" if latched else "volatile", f"keep last {depth}",
                     ", ".join(f"`{n}`" for n in names)])
    return _table(["class", "reliability", "durability", "history", "topics"], rows)


def _default_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and math.isnan(value):
        return "NaN"
    if isinstance(value, float) and len(repr(value)) > 12:
        return f"{value:.10g}"  # 3.986004418e+14, not 398600441800000.0
    return f"`{value}`" if isinstance(value, str) and value else str(value)


def parameters_table() -> str:
    """Every schema parameter: group, name, type, default, unit, allowed values, description."""
    from tether_sim.config.schema import PARAMS

    rows = [[p.group, f"`{p.name}`", p.type.__name__, _default_text(p.default), p.unit or "-", p.range_text(),
             p.description] for p in PARAMS]
    return _table(["group", "name", "type", "default", "unit", "allowed", "description"], rows)


def node_parameters() -> dict[str, list[str]]:
    """node name -> the schema parameters it declares (``docs/data/node_parameters.json``)."""
    data: dict[str, list[str]] = json.loads(NODE_PARAMETERS.read_text(encoding="utf-8"))
    return data


def node_parameters_table() -> str:
    """Parameter x node: which node declares which schema parameter."""
    from tether_sim.config.schema import PARAMS

    nodes = node_parameters()
    rows = [[f"`{p.name}`", p.group] + ["x" if p.name in nodes[n] else "" for n in nodes] for p in PARAMS]
    return _table(["parameter", "group"] + [f"`{n}`" for n in nodes], rows)


def node_parameter_counts_table() -> str:
    """How many schema parameters each node declares, and which groups they cover in full."""
    from tether_sim.config.schema import PARAMS

    nodes = node_parameters()
    groups: dict[str, list[str]] = {}
    for p in PARAMS:
        groups.setdefault(p.group, []).append(p.name)
    rows = []
    for node, names in nodes.items():
        full = [g for g, members in groups.items() if set(members) <= set(names)]
        rest = [n for n in names if not any(n in groups[g] for g in full)]
        rows.append([f"`{node}`", len(names), ", ".join(full) or "-", ", ".join(f"`{n}`" for n in rest) or "-"])
    rows.append(["(schema)", len(PARAMS), ", ".join(groups), "-"])
    return _table(["node", "schema parameters", "whole groups", "single parameters"], rows)


@lru_cache(maxsize=1)
def _bag_info() -> dict[str, Any]:
    """The reference bag's summary (read once per build)."""
    from tether_sim.bag.reader import BagReader
    from tether_sim.bag.report import bag_info

    with BagReader(REFERENCE_BAG) as reader:
        info: dict[str, Any] = bag_info(reader)
    return info


def reference_bag_table() -> str:
    """Topics, types and message counts of the reference bag (``tether-sim bag info --json``)."""
    info = _bag_info()
    rows = [[f"`{t['name']}`", _type_short(t["type"]), t["count"]] for t in info["topics"]]
    return _table(["topic", "type", "messages"], rows)


def paper_example_table() -> str:
    """The paper's numerical example (Eqs. 2, 4, 6, 10) beside the values the core computes for paper_fig4."""
    from tether_sim.core.simulation import Simulation

    d = Simulation.from_scenario("paper_fig4").summary()
    ratio = d["ballistic"] / d["required_ballistic_night"]
    rows = [
        ["`2 sqrt(6) / [rho_2 (R_E + h)^2]` (Eq. 10), h = 160 km, rho_2 = 1.04e-9 kg/m^3", "1.10e-4",
         f"{d['required_ballistic_night']:.4e}"],
        ["`C_D A / (m l)` for 2.2, 1.0 m^2, 20 kg, 1000 m", "1.10e-4",
         f"{d['ballistic']:.4e} (ratio to Eq. 10: {ratio:.4f})"],
        ["`C_2` (Eq. 2), `theta_02` (Eq. 4), `p_2` (Eq. 6)", "(p_2 = 1)",
         f"{d['C_night']:.5f}, {d['theta0_night_deg']:.3f} deg, {d['p_night']:.5f}"],
        [f"`C_1`, `theta_01`, `p_1` with the paper_fig4 `rho_1 = {d['rho_day_kg_m3']:g}`", "-",
         f"{d['C_day']:.5f}, {d['theta0_day_deg']:.3f} deg, {d['p_day']:.5f}"],
        ["orbit period, day arc `2 Psi1`, night arc `Psi2`", "-",
         f"{d['period_s']:.1f} s, {2 * d['psi1_deg']:.2f} deg, {d['psi2_deg']:.2f} deg"],
    ]
    return _table(["quantity", "paper", "tether_sim"], rows)


def values() -> dict[str, Callable[[], str]]:
    """Inline values: name -> function giving the text."""
    def bag(key: Callable[[dict[str, Any]], str]) -> Callable[[], str]:
        return lambda: key(_bag_info())

    def count(name: str) -> Callable[[], str]:
        return bag(lambda i: str(next(t["count"] for t in i["topics"] if t["name"] == name)))

    return {
        "bag.size_mb": bag(lambda i: f"{i['size_bytes'] / 1e6:.2f} MB"),
        "bag.messages": bag(lambda i: str(i["message_count"])),
        "bag.topics": bag(lambda i: str(len(i["topics"]))),
        "bag.duration_s": bag(lambda i: f"{i['duration_s']:.0f} s"),
        "bag.first_crossing_orbit": bag(lambda i: f"{i['first_crossing']['orbit']:.4f}"),
        "bag.crossings": bag(lambda i: str(i["crossings"])),
        "bag.library": bag(lambda i: f"`{i['library']}`"),
        "bag.theta": count("/tether/theta"),
        "bag.joint_states": count("/tether/joint_states"),
        "bag.density_requests": count("/atmosphere/density_request"),
        "bag.scenes": count("/tether/scene"),
        "params.count": lambda: str(len(_params())),
        "simulator.runtime": lambda: ", ".join(f"`{n}`" for n in simulator_runtime()),
        "params.simulator": lambda: str(len(node_parameters()["simulator"])),
        "params.simulator_missing": lambda: ", ".join(
            f"`{p.name}`" for p in _params() if p.name not in node_parameters()["simulator"]),
    }


def simulator_runtime() -> list[str]:
    """The names in ``RUNTIME = {...}`` of ``tether_sim/nodes/simulator.py`` (a literal set), in schema order."""
    from tether_sim.config.schema import PARAMS

    source = (ROOT / "tether_sim" / "nodes" / "simulator.py").read_text(encoding="utf-8")
    for node in ast.parse(source).body:
        value: ast.expr | None
        if isinstance(node, ast.Assign):
            targets, value = node.targets, node.value
        elif isinstance(node, ast.AnnAssign):
            targets, value = [node.target], node.value
        else:
            continue
        if value is not None and any(isinstance(t, ast.Name) and t.id == "RUNTIME" for t in targets):
            names = set(ast.literal_eval(value))
            return [p.name for p in PARAMS if p.name in names] + sorted(names - {p.name for p in PARAMS})
    raise ValueError("tether_sim/nodes/simulator.py has no literal RUNTIME set")


def _params() -> tuple[Any, ...]:
    from tether_sim.config.schema import PARAMS

    return PARAMS


def image_json_value(name: str, where: str = "page", spec: str = "") -> str:
    """``img.FILE.KEY.KEY``: the value at that key path of ``docs/img/FILE.json``, formatted by ``spec``
    (default: ints as they are, floats to 4 significant digits)."""
    _, stem, *keys = name.split(".")
    path = ROOT / "docs" / "img" / f"{stem}.json"
    try:
        node: Any = json.loads(path.read_text(encoding="utf-8"))
        for key in keys:
            node = node[key]
    except (OSError, KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{where}: value marker {name!r}: {type(exc).__name__}: {exc}") from None
    if isinstance(node, bool) or not isinstance(node, (int, float)):
        raise ValueError(f"{where}: value marker {name!r} is not a number: {node!r}")
    if spec:
        try:
            return format(node, spec)
        except ValueError as exc:
            raise ValueError(f"{where}: value marker {name!r}: format {spec!r}: {exc}") from None
    return str(node) if isinstance(node, int) else f"{node:.4g}"


TABLES: dict[str, Callable[[], str]] = {
    "topics": topics_table,
    "qos": qos_table,
    "parameters": parameters_table,
    "node-parameters": node_parameters_table,
    "node-parameter-counts": node_parameter_counts_table,
    "reference-bag": reference_bag_table,
    "paper-example": paper_example_table,
}


def render(markdown: str, where: str = "page") -> str:
    """``markdown`` with every marker replaced; an unknown marker raises ``ValueError`` naming it."""
    def table(m: re.Match[str]) -> str:
        name = m.group(1)
        if name not in TABLES:
            raise ValueError(f"{where}: unknown table marker {name!r} (known: {', '.join(TABLES)})")
        return TABLES[name]()

    known = values()

    def value(m: re.Match[str]) -> str:
        name = m.group(1)
        if name.startswith("img."):
            return image_json_value(name, where, m.group(2) or "")
        if name not in known:
            raise ValueError(f"{where}: unknown value marker {name!r} (known: {', '.join(known)})")
        if m.group(2):
            raise ValueError(f"{where}: value marker {name!r} takes no format")
        return known[name]()

    return _VALUE.sub(value, _TABLE.sub(table, markdown))


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """MkDocs event: replace the markers of one page."""
    return render(markdown, page.file.src_path)
