"""The offline CLI: ``main([...])`` in this process (fast), and as a user runs it (a subprocess, a few cases).

Bad input must give exit status 2 and exactly one line on stderr that names the field (no traceback).
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from tether_sim.cli.main import main

REPO = Path(__file__).resolve().parent.parent


@dataclass
class Run:
    """What a run of the CLI returned: exit status and the text it wrote (like subprocess.CompletedProcess)."""

    returncode: int
    stdout: str
    stderr: str


def cli(*args: str) -> Run:
    """``tether-sim ARGS`` in this process: ``main`` returns the exit status; a traceback fails the test."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(list(args))
        except SystemExit as exc:  # main decides every exit code itself: it must not exit
            raise AssertionError(f"main({list(args)}) raised SystemExit({exc.code}); "
                                 f"stderr: {err.getvalue()}") from None
    return Run(rc, out.getvalue(), err.getvalue())


def cli_subprocess(*args: str) -> subprocess.CompletedProcess[str]:
    """Run ``python -m tether_sim.cli.main ARGS`` as a user does; 60 s is far above the ~1 s a run takes."""
    return subprocess.run([sys.executable, "-m", "tether_sim.cli.main", *args], capture_output=True, text=True,
                          timeout=60, cwd=REPO)


def assert_usage_error(proc: Run | subprocess.CompletedProcess[str], *needles: str) -> str:
    """Exit 2, nothing on stdout, one stderr line containing every needle, no traceback."""
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stdout == ""
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


@pytest.mark.parametrize("option,value,field,allowed", [
    ("--mass-kg", "0", "mass_kg", "> 0"),
    ("--mass-kg", "-20", "mass_kg", "> 0"),
    ("--tether-length-m", "0", "tether_length_m", "> 0"),
    ("--area-m2", "-1", "area_m2", "> 0"),
    ("--drag-coefficient", "0", "drag_coefficient", "> 0"),
    ("--rho-day", "-1e-9", "rho_day_kg_m3", "[0, 10]"),
    ("--rho-night", "-1.5E-9", "rho_night_kg_m3", "[0, 10]"),
    ("--altitude-km", "-5", "altitude_km", "[0, 100000]"),
    ("--orbits", "0", "orbits", "(0, 100000]"),
])
def test_non_physical_values(option, value, field, allowed):
    assert_usage_error(cli("simulate", option, value), field, allowed, value.lstrip("-").lower()[:3])


@pytest.mark.parametrize("option,field", [("--rho-day", "rho_day_kg_m3"), ("--rho-night", "rho_night_kg_m3")])
def test_drag_parameter_of_three_or_more_is_refused(option, field):
    """C_i >= 3: no steady state; the message says so physically and gives the largest allowed density."""
    line = assert_usage_error(cli("simulate", option, "1.3e-9"), field, "C_i = 3.056 >= 3")
    assert "no steady libration angle" in line and "gravity-gradient" in line
    assert "need " + field + " < 1.276e-09" in line


def test_unknown_scenario():
    assert_usage_error(cli("simulate", "--scenario", "no_such_scenario"), "scenario", "no_such_scenario",
                       "known: ", "paper_fig4", "deploy_160km")


@pytest.mark.parametrize("text,needles", [
    ("/**:\n  ros__parameters:\n    mass_kg: [1, 2\n", ("malformed YAML", "line")),  # malformed
    ("/**:\n  ros__parameters:\n    bogus_key: 1.0\n", ("bogus_key", "unknown parameter")),  # unknown key
    ("- 1\n- 2\n", ("not a ROS 2 parameter file",)),  # a list, not a mapping
    ("just a string\n", ("not a ROS 2 parameter file",)),  # a scalar
    ("", ("not a ROS 2 parameter file",)),  # empty file
    ("/**:\n  mass_kg: 3.0\n", ("ros__parameters",)),  # mapping without ros__parameters
    ("/**:\n  ros__parameters:\n    mass_kg: -3.0\n", ("mass_kg", "> 0")),  # bad value in the file
    ("/**:\n  ros__parameters:\n    mass_kg: heavy\n", ("mass_kg", "must be a number")),
])
def test_bad_scenario_files(tmp_path, text, needles):
    path = tmp_path / "scenario.yaml"
    path.write_text(text)
    assert_usage_error(cli("simulate", "--scenario", str(path)), *needles)


def test_unreadable_scenario_file(tmp_path):
    assert_usage_error(cli("simulate", "--scenario", str(tmp_path / "missing.yaml")), "missing.yaml",
                       "cannot read")


def test_resonance_order_two_is_refused():
    assert_usage_error(cli("resonance", "--order", "2"), "order", "no real solution", "only n = 1")


# --- JSON and CSV output ------------------------------------------------------------------------------------


def test_simulate_json_with_crossing(tmp_path):
    """paper_fig4: first_crossing has orbit (in [8, 9)), psi_rad and time_s, consistent with each other."""
    out = tmp_path / "run.csv"
    proc = cli("simulate", "--scenario", "paper_fig4", "--json", "--csv", str(out))
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(proc.stdout)
    first = rep["first_crossing"]
    assert set(first) >= {"orbit", "psi_rad", "time_s"}
    assert 8.0 <= first["orbit"] < 9.0
    psi1 = math.radians(rep["derived"]["psi1_deg"])
    assert first["psi_rad"] == pytest.approx(-psi1 + 2 * math.pi * first["orbit"], abs=1e-9)
    assert first["time_s"] == pytest.approx(first["orbit"] * rep["derived"]["period_s"], rel=1e-12)
    assert first == rep["crossings"][0]
    # CSV: a header with units and one row per sample
    with out.open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["psi_rad", "orbit", "time_s", "theta_rad", "theta_rate_rad_s", "phi_rad", "phi_rate_rad_s",
                       "length_m", "length_rate_m_s", "tension_n"]
    assert set(rep["final"]) >= {"theta_rad", "phi_rad", "length_m", "length_rate_m_s"}
    assert rep["final"]["length_m"] == 1000.0 and rep["final"]["phi_rad"] == 0.0
    assert len(rows) - 1 == rep["samples"]
    assert float(rows[-1][1]) == pytest.approx(rep["parameters"]["orbits"], abs=1e-12)


def test_simulate_json_without_crossing():
    """--rho-day equal to --rho-night: C_1 = C_2, the tether stays at theta_0, first_crossing is null."""
    proc = cli("simulate", "--rho-day", "1.04e-9", "--rho-night", "1.04e-9", "--orbits", "30", "--json")
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(proc.stdout)
    assert rep["first_crossing"] is None and rep["crossings"] == []
    # it really never got near the horizontal: the maximum angle is theta_0 = asin(C_2 / 3)
    assert rep["max_abs_theta_deg"] == pytest.approx(rep["derived"]["theta0_night_deg"], abs=1e-8)
    assert rep["final"]["orbit"] == pytest.approx(30.0, abs=1e-9)


def test_simulate_text_report():
    proc = cli("simulate", "--scenario", "paper_fig4")
    assert proc.returncode == 0, proc.stderr
    assert "during orbit 9" in proc.stdout and "C1 = 2.62771" in proc.stdout and "p2 = 1.00362" in proc.stdout


def test_resonance_json():
    """ballistic is C_D A/(m l) = 1.1e-4; required_ballistic is Eq. (10)'s 2 sqrt(6)/[rho_2 (R_E+h)^2]."""
    proc = cli("resonance", "--json")
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(proc.stdout)
    assert rep["ballistic"] == pytest.approx(1.1e-4, rel=1e-12)
    assert rep["required_ballistic"] == pytest.approx(2 * math.sqrt(6) / (1.04e-9 * 6538e3 ** 2), rel=1e-12)
    assert rep["p_night"] == pytest.approx(1.00362, abs=1e-5)


def test_resonance_json_follows_options():
    """The options reach the physics: at 200 km the required ballistic follows (R_E + h)^-2 and rho_2."""
    proc = cli("resonance", "--altitude-km", "200", "--rho-night", "2e-10", "--mass-kg", "10", "--json")
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(proc.stdout)
    assert rep["ballistic"] == pytest.approx(2.2e-4, rel=1e-12)
    assert rep["required_ballistic"] == pytest.approx(2 * math.sqrt(6) / (2e-10 * 6578e3 ** 2), rel=1e-12)


def test_simulate_text_report_with_zero_density():
    """rho = 0 is a valid density (no drag); the text report says Eq. (10) has no value instead of crashing."""
    proc = cli("simulate", "--rho-day", "0", "--rho-night", "0", "--initial-theta-deg", "30")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert "none (rho = 0) (night), none (rho = 0) (day)" in proc.stdout
    assert "No crossing of the local horizontal in 12 orbits (max |theta| = 30.00 deg)" in proc.stdout


def test_scenario_file_scientific_notation_without_dot(tmp_path):
    """``1e-9`` is a float in a ROS 2 parameter file; it must be one for the CLI too (PyYAML alone reads a
    string)."""
    path = tmp_path / "sci.yaml"
    path.write_text("/**:\n  ros__parameters:\n    rho_day_kg_m3: 1.04e-9\n    rho_night_kg_m3: 104e-11\n"
                    "    orbits: 2e0\n")
    proc = cli("simulate", "--scenario", str(path), "--json")
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(proc.stdout)
    assert rep["parameters"]["rho_night_kg_m3"] == pytest.approx(1.04e-9, rel=1e-15)
    assert rep["parameters"]["orbits"] == 2.0
    assert rep["first_crossing"] is None  # C_1 = C_2


# --- as a user runs it ----------------------------------------------------------------------------------------

@pytest.mark.subprocess
def test_console_run_as_a_user_does():
    """``python -m tether_sim.cli.main``: the paper run and a usage error, exit codes as the shell sees them."""
    ok = cli_subprocess("simulate", "--scenario", "paper_fig4", "--json")
    assert ok.returncode == 0, ok.stderr
    assert 8.0 <= json.loads(ok.stdout)["first_crossing"]["orbit"] < 9.0
    assert_usage_error(cli_subprocess("simulate", "--mass-kg", "0"), "mass_kg", "> 0")
    bad = cli_subprocess("simulate", "--no-such-option")
    assert bad.returncode == 2 and "unrecognized arguments" in bad.stderr and "Traceback" not in bad.stderr


def test_simulate_csv_creates_the_parent_directories(tmp_path):
    out = tmp_path / "out" / "deeper" / "run.csv"
    run = cli("simulate", "--orbits", "0.05", "--csv", str(out))
    assert run.returncode == 0, run.stderr
    assert out.read_text().splitlines()[0].startswith("psi_rad,orbit,time_s")
