"""Boundaries of the package: the ROS-free core loads no ROS, the CLI has no import cycle or side effects."""

from __future__ import annotations

import ast
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import tether_sim

# Everything outside tether_sim.nodes is a plain library (or the offline CLI on top of it).
CORE = sorted(m.name for m in pkgutil.walk_packages(tether_sim.__path__, "tether_sim.")
              if not m.name.startswith("tether_sim.nodes"))


def test_the_core_modules_are_found():
    assert {"tether_sim.core.simulation", "tether_sim.config.schema", "tether_sim.core.physics",
            "tether_sim.cli.main"} <= set(CORE)


def _child(code: str) -> str:
    """Run ``code`` in a fresh interpreter (nothing imported yet); its stdout, after checking it succeeded."""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    return p.stdout


@pytest.mark.slow  # heavy for `make test-fast`'s inner loop; `make test` runs it
def test_importing_the_core_loads_no_rclpy():
    """One child interpreter imports every core module (and runs the CLI's parser) and checks sys.modules."""
    code = ("import sys, importlib\n"
            f"for m in {CORE!r}: importlib.import_module(m)\n"
            "from tether_sim.cli.main import build_parser\n"
            "build_parser()\n"
            "ros = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rcl_interfaces', 'rosidl_runtime_py',"
            " 'std_msgs', 'geometry_msgs', 'sensor_msgs'))\n"
            "assert not ros, ros\n"
            "print('ok', len(sys.modules))\n")
    assert _child(code).startswith("ok")


def test_the_commands_do_not_import_the_cli():
    """No cycle: tether_sim.cli.main imports the command modules, never the other way round (static check)."""
    import ast
    from pathlib import Path

    import tether_sim.cli as commands

    for path in Path(commands.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                target = ("." * node.level) + (node.module or "")
                assert target not in ("..cli", "tether_sim.cli.main"), (path.name, target)
                assert not (target == ".." and any(a.name == "cli" for a in node.names)), path.name


def test_build_parser_alone_has_every_subcommand():
    """A static command list: a fresh interpreter's build_parser() knows every command and plot kind."""
    code = ("from tether_sim.cli.main import build_parser\n"
            "import argparse\n"
            "p = build_parser()\n"
            "sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))\n"
            "plot = next(a for a in sub.choices['plot']._actions if isinstance(a, argparse._SubParsersAction))\n"
            "print(' '.join(sub.choices), '|', ' '.join(plot.choices))\n")
    commands, kinds = _child(code).strip().split(" | ")
    assert {"simulate", "resonance", "sweep", "plot", "bag"} <= set(commands.split())
    assert {"density", "fig4", "sensitivity", "cut", "sweep", "bag"} <= set(kinds.split())


def test_the_public_api_is_importable_from_the_top():
    """``from tether_sim import ...``: every name of ``__all__``, each the object of its own module."""
    import importlib

    public = tether_sim._PUBLIC
    assert set(tether_sim.__all__) == set(public) | {"__version__"}
    for name, module in public.items():
        assert getattr(tether_sim, name) is getattr(importlib.import_module(module), name)


def test_the_public_api_docstring_example_runs():
    import doctest

    assert doctest.testmod(tether_sim, verbose=False).attempted >= 5
    assert doctest.testmod(tether_sim).failed == 0


def test_importing_tether_sim_loads_neither_ros_nor_the_kernels():
    """The public names load on first use: a node needing only the density model never compiles the kernels."""
    code = ("import sys, tether_sim\n"
            "assert not [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'numba')], 'loaded at import'\n"
            "from tether_sim import Simulation, simulate_batch, load_scenario, TetherSimError, RunConfig, Schedule\n"
            "assert 'rclpy' not in sys.modules\n"
            "print('ok')\n")
    assert _child(code).startswith("ok")


def test_the_layer_contracts_hold():
    """setup.cfg's import-linter contracts (the layers, no static ROS import outside tether_sim.nodes), as
    ``make lint`` checks them."""
    import os
    import shutil
    from pathlib import Path

    exe = Path(sys.executable).with_name("lint-imports")
    cmd = [str(exe)] if exe.exists() else [shutil.which("lint-imports") or "lint-imports"]
    repo = Path(tether_sim.__file__).resolve().parent.parent
    p = subprocess.run([*cmd, "setup.cfg"], capture_output=True, text=True, timeout=300, cwd=repo,
                       env={**os.environ, "PYTHONPATH": str(repo)})
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    assert "2 kept, 0 broken" in p.stdout


MAX_FUNCTION_LINES = 80
MAX_MODULE_LINES = 500


def oversized(root: Path) -> list[str]:
    """Modules of ``root`` over MAX_MODULE_LINES lines and functions over MAX_FUNCTION_LINES (empty: none)."""
    found = []
    for path in sorted(root.glob("**/*.py")):
        src = path.read_text(encoding="utf-8")
        n = len(src.splitlines())
        if n > MAX_MODULE_LINES:
            found.append(f"{path.relative_to(root.parent)}: {n} lines")
        for node in ast.walk(ast.parse(src)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                k = (node.end_lineno or node.lineno) - node.lineno + 1
                if k > MAX_FUNCTION_LINES:
                    found.append(f"{path.relative_to(root.parent)}:{node.lineno} {node.name}: {k} lines")
    return found


def test_oversized_is_found(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "long.py").write_text("def f():\n" + "    x = 1\n" * MAX_FUNCTION_LINES + "\n" * MAX_MODULE_LINES)
    (pkg / "short.py").write_text("def g():\n    return 1\n")
    assert [s.split(":")[0] for s in oversized(pkg)] == ["pkg/long.py", "pkg/long.py"]


def test_no_long_modules_or_functions():
    """Every module of tether_sim/ is at most ~500 lines and every function at most ~80: split by concern."""
    assert not oversized(Path(tether_sim.__file__).parent)
