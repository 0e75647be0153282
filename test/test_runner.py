"""The one runner of every node entry point (tether_sim.nodes.runner): ``--help``, bad ROS arguments, exit codes.

``--help`` runs each entry point as a user does (one child process per script, all at once, in an environment
without any ROS variable, as a fresh shell); the bad-argument cases call ``main()`` in this process, where
``rclpy.ok()`` shows that nothing was initialized.
"""

from __future__ import annotations

import contextlib
import importlib
import io
import os
import subprocess
import sys
from collections.abc import Callable
from typing import Any

import pytest
import rclpy

from tether_sim.config.schema import PARAMS
from tether_sim.nodes import runner
from tether_sim.nodes.params import GROUPS, schema_params

NODE_SCRIPTS = ("simulator", "density_model", "monitor", "scene", "controller", "bringup", "recorder", "replay",
                "foxglove_bridge")


def _declared(script: str) -> list[str]:
    """The schema parameters each entry point declares (what its --help must list), from the node modules."""
    from tether_sim.nodes import density_model, monitor, scene, simulator

    if script == "simulator":
        return [p.name for p in schema_params(GROUPS, simulator.DECLARED_NAMES)]
    if script == "density_model":
        return [p.name for p in schema_params(density_model.DECLARED_GROUPS)]
    if script == "monitor":
        return list(monitor.DECLARED_NAMES)
    if script == "scene":
        return list(scene.DECLARED_NAMES)
    if script == "controller":
        from tether_sim.nodes.controller import _EXTRA, CONTROLLER_GROUPS
        return [p.name for p in schema_params(CONTROLLER_GROUPS, _EXTRA)]
    if script == "bringup":
        return [p.name for p in PARAMS]
    return []


@pytest.mark.subprocess
def test_help_of_every_console_script_prints_usage_and_parameters_and_starts_nothing() -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("ROS_", "RMW_"))}
    env["PYTHONPATH"] = os.pathsep.join(sys.path)
    cmds = {s: [sys.executable, "-m", f"tether_sim.nodes.{s}", "--help"] for s in NODE_SCRIPTS}
    cmds["tether-sim"] = [sys.executable, "-m", "tether_sim.cli.main", "--help"]
    started = {s: subprocess.Popen(c, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
               for s, c in cmds.items()}
    for script, proc in started.items():
        try:
            out, err = proc.communicate(timeout=60)  # a node that started would spin until killed
        except subprocess.TimeoutExpired:
            proc.kill()
            pytest.fail(f"{script} --help did not exit (it started a node)")
        assert proc.returncode == 0, (script, err)
        assert out.startswith(f"usage: {script}"), (script, out[:200])
        assert "[INFO]" not in out + err and err == "", (script, err)  # no node logged anything
        listed = [line.split()[0] for line in out.splitlines() if line.startswith("  ") and not
                  line.startswith(("  -", "   "))]
        if script in NODE_SCRIPTS:
            assert "--ros-args" in out, script
            want = _declared(script)
            assert [n for n in listed if n in {p.name for p in PARAMS}] == want, script


def _main_of(script: str) -> Callable[[list[str]], int]:
    main: Callable[[list[str]], int] = importlib.import_module(f"tether_sim.nodes.{script}").main
    return main


def _exit_status(call: Callable[[], Any]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            status = call()
        except SystemExit as exc:
            status = exc.code
    return int(status), err.getvalue()


@pytest.mark.parametrize("script", NODE_SCRIPTS)
def test_an_option_after_ros_args_is_one_line_with_the_hint_and_exit_2(script: str) -> None:
    args = ["bags/reference/paper_fig4"] if script == "replay" else []
    status, err = _exit_status(lambda: _main_of(script)([*args, "--ros-args", "-p", "orbits:=0.1",
                                                        "--exit-when-done"]))
    assert status == runner.EXIT_USAGE
    assert err.count("\n") == 1, err
    assert err.startswith(f"{script}: error: unknown ROS arguments ['--exit-when-done']"), err
    assert "tool options go before --ros-args" in err
    assert not rclpy.ok()  # refused before rclpy was initialized


@pytest.mark.parametrize("script", ["simulator", "replay"])
def test_a_trailing_parameter_flag_is_one_line_and_exit_2(script: str) -> None:
    args = ["bags/reference/paper_fig4"] if script == "replay" else []
    status, err = _exit_status(lambda: _main_of(script)([*args, "--ros-args", "-p"]))
    assert status == runner.EXIT_USAGE
    assert err.count("\n") == 1 and err.startswith(f"{script}: error: invalid ROS arguments"), err
    assert not rclpy.ok()


def test_an_unknown_tool_option_is_a_usage_error() -> None:
    status, err = _exit_status(lambda: _main_of("monitor")(["--rate", "0"]))
    assert status == 2 and "unrecognized arguments: --rate 0" in err
    assert not rclpy.ok()


def test_parameters_help_lists_type_default_unit_and_range() -> None:
    text = runner.parameters_help(schema_params((), ("orbits", "warn_angle_deg")))
    line = next(x for x in text.splitlines() if x.strip().startswith("warn_angle_deg"))
    assert "float" in line and "default 75.0 deg" in line and "[0, 90]" in line
    assert "none of tether_sim's own" in runner.parameters_help([])


@pytest.mark.subprocess
def test_a_node_ends_when_its_parent_is_killed(ros_env, tmp_path):
    """TETHER_SIM_EXIT_WITH_PARENT=1 (set by the launch file): a SIGKILLed launch leaves no node running."""
    import signal

    from conftest import wait_for

    pid_file = tmp_path / "child.pid"
    parent_code = ("import subprocess, sys, time, pathlib\n"
                   "p = subprocess.Popen([sys.executable, '-m', 'tether_sim.nodes.monitor'])\n"
                   f"pathlib.Path({str(pid_file)!r}).write_text(str(p.pid))\n"
                   "time.sleep(600)\n")
    env = dict(ros_env, TETHER_SIM_EXIT_WITH_PARENT="1", PYTHONPATH=os.pathsep.join(sys.path))
    parent = subprocess.Popen([sys.executable, "-c", parent_code], env=env)
    try:
        wait_for(lambda: pid_file.exists() and pid_file.read_text() != "", 30, "the child's pid")
        child = int(pid_file.read_text())
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=10)

        def gone() -> bool:
            try:
                os.kill(child, 0)
            except ProcessLookupError:
                return True
            with open(f"/proc/{child}/stat") as f:  # a zombie reparented to init counts as gone
                return f.read().split(")")[-1].split()[0] == "Z"

        wait_for(gone, 60, "the node to end after its parent was killed")
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait(timeout=10)
        if pid_file.exists() and pid_file.read_text():
            with contextlib.suppress(ProcessLookupError):
                os.kill(int(pid_file.read_text()), signal.SIGKILL)  # never leave it running if the test fails


@pytest.mark.subprocess
def test_bringup_refuses_a_used_recording_path_before_any_node_starts(procs, tmp_path):
    used = tmp_path / "run1"
    used.mkdir()
    (used / "metadata.yaml").write_text("x")
    p = procs.module("tether_sim.nodes.bringup", "--record", str(used), "--exit-when-done", "--no-scene",
                     stderr=subprocess.PIPE)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 2, out + err
    assert err.strip().splitlines() == [f"bringup: error: cannot record to {used}: it exists and is not an empty "
                                        "directory"], err
    assert "starting" not in out + err and "invalid parameter" not in err
