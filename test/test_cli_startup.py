"""What ``tether-sim`` loads before a command runs: building the parser, ``--help`` and a refused value
load none of the compiled kernels (numba), matplotlib, scipy or ROS; each command imports them in ``run``."""

from __future__ import annotations

import importlib
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("numba", "matplotlib", "scipy", "rclpy")
COMMANDS = ("simulate", "resonance", "sweep", "plot", "bag", "reelmap", "watch")


def _child(code: str) -> str:
    """Run ``code`` in a fresh interpreter in the repository (this tree's tether_sim); its stdout."""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    return p.stdout


def test_importing_the_cli_loads_no_kernels_plotting_scipy_or_ros():
    out = _child("import tether_sim.cli.main, sys; "
                 f"print(sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r}))")
    assert out.strip() == "[]"


def test_help_and_a_refused_value_load_none_of_them():
    """The whole parser is built (every command's options), then a schema value is refused with exit 2."""
    code = ("import contextlib, io, sys\n"
            "from tether_sim.cli.main import main\n"
            "with contextlib.redirect_stdout(io.StringIO()) as out:\n"
            "    assert main(['--help']) == 0 and 'simulate' in out.getvalue()\n"
            "    assert main(['simulate', '--help']) == 0 and '--orbits' in out.getvalue()\n"
            "    assert main(['bag', 'info', '--help']) == 0\n"
            "with contextlib.redirect_stderr(io.StringIO()) as err:\n"
            "    assert main(['simulate', '--orbits', '-1']) == 2\n"
            "    assert main(['sweep', '--altitude-points', '0']) == 2\n"
            "    assert main(['reelmap', '--rates', 'x']) == 2\n"
            "print(err.getvalue().splitlines()[0])\n"
            f"print(sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r}))\n")
    first, loaded = _child(code).strip().splitlines()
    assert first.startswith("tether-sim simulate: error: orbits: ")
    assert loaded == "[]"


@pytest.mark.parametrize("name", COMMANDS)
def test_every_public_name_of_a_command_resolves(name: str):
    """``from tether_sim.cli.bag import bag_info`` and the like: each name of ``__all__`` is there, a
    re-export being the object of its own module."""
    module = importlib.import_module(f"tether_sim.cli.{name}")
    for attr in module.__all__:
        assert getattr(module, attr) is not None, attr
    if name == "bag":
        from tether_sim.bag import report

        for attr in ("bag_info", "write_csv", "plot_bag", "libration_arrays"):
            assert getattr(module, attr) is getattr(report, attr)
        with pytest.raises(AttributeError):
            _ = module.not_a_name
