"""Hostile input to the offline CLI and the parameter-file reader.

Every case runs ``main([...])`` in this process and expects either success or exit status 2 with exactly
one line on stderr that names the field; each test here failed (traceback, hang, silent acceptance or a
wrong path) before its fix.
"""

from __future__ import annotations

import io
import json
import math
import os
import resource
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tether_sim.cli.main import main
from tether_sim.config.scenario import MAX_FILE_BYTES, load_yaml, parse_parameter_file, rcl_scalar
from tether_sim.errors import ParameterError
from tether_sim.studies.sweep_map import SweepResult

HEADER = "/**:\n  ros__parameters:\n"


def run(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def one_error(capsys, *argv: str) -> str:
    """Exit 2, one stderr line, no traceback, nothing on stdout: the line."""
    rc, out, err = run(capsys, *argv)
    assert rc == 2, (rc, out, err)
    assert "Traceback" not in err and out == "", (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def scenario(tmp_path: Path, body: str, name: str = "s.yaml") -> str:
    p = tmp_path / name
    p.write_text(HEADER + body)
    return str(p)


# --- 8. resonance -----------------------------------------------------------------------------------------------

def test_resonance_without_steady_state_says_so(capsys):
    """--mass-kg 5: C_night = 9.8 >= 3, no libration frequency: the report says so, no traceback."""
    rc, out, err = run(capsys, "resonance", "--mass-kg", "5")
    assert rc == 0 and err == ""
    assert "p2 = none (C2 >= 3: no steady state)" in out
    rc, out, _ = run(capsys, "resonance", "--mass-kg", "5", "--json")
    assert rc == 0 and json.loads(out)["p_night"] is None and json.loads(out)["C_night"] > 3


def test_resonance_huge_density_is_one_line(capsys):
    """--rho-night 1e308 (Eq. (10) would underflow to 0 and divide by it): beyond the schema's 10 kg/m^3."""
    line = one_error(capsys, "resonance", "--rho-night", "1e308")
    assert "rho_night_kg_m3" in line and "[0, 10]" in line


@pytest.mark.parametrize("argv", [("--drag-coefficient", "1e-320"), ("--mass-kg", "1e308")])
def test_resonance_vanishing_ballistic_has_no_altitude(capsys, argv):
    """A ballistic parameter that underflows: no resonance altitude, reported as none."""
    rc, out, err = run(capsys, "resonance", *argv, "--json")
    assert rc == 0 and err == ""
    rep = json.loads(out)
    assert rep["resonance_altitude_km"] is None and rep["resonance_search_km"] == [0.0, 1000.0]
    rc, out, _ = run(capsys, "resonance", *argv)
    assert "none in 0-1000 km" in out  # the searched range, from the schema's altitude bounds


# --- 9. scenario and parameter files -----------------------------------------------------------------------------

def test_integer_parameter_infinite_in_a_file(tmp_path):
    """publish_every: .inf is refused as a non-integer, and validate() refuses it as not finite."""
    with pytest.raises(ParameterError, match="publish_every: must be an integer"):
        load_yaml(scenario(tmp_path, "    publish_every: .inf\n"))
    with pytest.raises(ParameterError, match="publish_every: must be a whole number|must be finite"):
        from tether_sim.config.schema import validate
        validate({"publish_every": math.inf})


@pytest.mark.parametrize("blob, needle", [
    (b"/**:\n  ros__parameters:\n    mass_kg: \xff\xfe\n", "not UTF-8 text (byte 0xff at offset 37)"),
    (bytes(range(256)) * 4, "not UTF-8"),
    (b"\x00" * 100, "malformed YAML"),
])
def test_binary_or_non_utf8_file(capsys, tmp_path, blob, needle):
    """A binary or non-UTF-8 file: one line naming the file and the first bad byte, not a traceback."""
    p = tmp_path / "bin.yaml"
    p.write_bytes(blob)
    line = one_error(capsys, "simulate", "--scenario", str(p))
    assert needle in line and "bin.yaml" in line


def test_alias_bomb_is_refused_at_once(capsys, tmp_path):
    """A billion-laughs file: refused at once, without expanding the aliases (time and memory bounded)."""
    lines = ['a0: &a0 ["x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 10)]
    p = scenario(tmp_path, "".join(f"    {ln}\n" for ln in lines) + "    mass_kg: *a9\n")
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    line = one_error(capsys, "simulate", "--scenario", p)
    assert time.perf_counter() - t0 < 2.0
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 50_000  # kB: nothing was expanded
    assert "YAML aliases are not supported" in line and len(line) < 300


def test_huge_value_repr_is_bounded(capsys, tmp_path):
    """A long but legal value in a message is cut, not echoed whole."""
    line = one_error(capsys, "simulate", "--scenario", scenario(tmp_path, f"    mass_kg: '{'9' * 100000}'\n"))
    assert "mass_kg: must be a number" in line and len(line) < 400


def test_dev_zero_and_big_files_are_not_read_whole(capsys, tmp_path):
    """--scenario /dev/zero: not a regular file; a big file: refused beyond 1 MiB, never read whole."""
    assert "not a regular file" in one_error(capsys, "simulate", "--scenario", "/dev/zero")
    big = tmp_path / "big.yaml"
    big.write_text(HEADER + "    # " + "x" * (MAX_FILE_BYTES + 10) + "\n")
    assert "larger than 1 MiB" in one_error(capsys, "simulate", "--scenario", str(big))


def test_long_and_empty_scenario_names(capsys, tmp_path):
    """A 300-character --scenario is an unknown scenario, not an OSError; an empty path is refused, not the defaults."""
    line = one_error(capsys, "simulate", "--scenario", "s" * 300)
    assert "unknown scenario" in line and len(line) < 400
    assert "cannot read" in one_error(capsys, "simulate", "--scenario", str(tmp_path / ("d" * 300 + ".yaml")))
    assert "empty input path" in one_error(capsys, "simulate", "--scenario", "")
    assert "empty output path" in one_error(capsys, "simulate", "--csv", "")


@pytest.mark.parametrize("body, needle", [
    ("    altitude_km: 160\n", "altitude_km: must be a floating-point number, got the integer 160"),
    ("    altitude_km: 1:30\n", "altitude_km: must be a number"),
    ("    altitude_km: 1_60.0\n", "altitude_km: must be a number"),
    ("    mass_kg: 20.0\n    mass_kg: 30.0\n", "duplicate key 'mass_kg' at line 4"),
    ("    bogus_key: 1.0\n", "bogus_key: unknown parameter"),
    ("    mass_kg:\n", "a key without a value"),
    ("    publish_every: 1.0\n", "publish_every: must be an integer"),
])
def test_one_rule_for_cli_and_nodes(capsys, tmp_path, body, needle):
    """What rcl and a plain YAML reader would read differently is refused (the nodes use this reader too)."""
    assert needle in one_error(capsys, "simulate", "--scenario", scenario(tmp_path, body))


def test_unquoted_iso_date_is_a_string(tmp_path):
    """msis_epoch: 2000-03-20T12:00:00 unquoted is a string to rcl and to the CLI alike."""
    assert load_yaml(scenario(tmp_path, "    msis_epoch: 2000-03-20T12:00:00\n")) == {
        "msis_epoch": "2000-03-20T12:00:00"}


@pytest.mark.parametrize("text", ["", "# only a comment\n", "just a string\n", "---\n...\n"])
def test_empty_files_are_refused(capsys, tmp_path, text):
    p = tmp_path / "e.yaml"
    p.write_text(text)
    assert "not a ROS 2 parameter file" in one_error(capsys, "simulate", "--scenario", str(p))


def test_two_documents_and_conflicting_blocks(tmp_path):
    two = tmp_path / "two.yaml"
    two.write_text(HEADER + "    mass_kg: 20.0\n---\n" + HEADER + "    mass_kg: 30.0\n")
    with pytest.raises(ParameterError, match="several YAML documents"):
        load_yaml(two)
    blocks = tmp_path / "blocks.yaml"
    blocks.write_text(HEADER + "    mass_kg: 20.0\n/simulator:\n  ros__parameters:\n    mass_kg: 30.0\n")
    with pytest.raises(ParameterError, match="set twice"):
        load_yaml(blocks)
    same = tmp_path / "same.yaml"
    same.write_text(HEADER + "    mass_kg: 20.0\n    use_sim_time: true\n/simulator:\n  ros__parameters:\n"
                    "    mass_kg: 20.0\n")
    assert load_yaml(same) == {"mass_kg": 20.0}  # rclpy's own use_sim_time: allowed, not a schema value


def test_deep_nesting_is_refused(tmp_path):
    with pytest.raises(ParameterError, match="nested deeper than 16 levels"):
        parse_parameter_file(scenario(tmp_path, "    mass_kg: " + "[" * 5000 + "]" * 5000 + "\n"))


# rcl_yaml_param_parser's typing of plain scalars, as measured with rclpy 9.1.2 (a node with
# automatically_declare_parameters_from_overrides; test_ros_param_files.py checks it live).
RCL_TYPING = [
    ("160", 160), ("160.0", 160.0), ("1e-9", 1e-9), ("1E3", 1000.0), (".inf", math.inf), ("-.inf", -math.inf),
    ("1:30", "1:30"), ("1_60.0", "1_60.0"), ("0x10", 16), ("0o17", "0o17"), ("017", 15), ("-017", -15),
    ("+5", 5), ("08", 8.0), ("true", True), ("TRUE", True), ("yes", True), ("on", True), ("y", True),
    ("N", False), ("off", False), ("tRuE", "tRuE"), ("~", "~"), ("null", "null"), ("1.", 1.0), (".5", 0.5),
    ("1e400", "1e400"), ("1e-308", "1e-308"), ("1e-400", "1e-400"), ("99999999999999999999", 1e20),
    ("9223372036854775807", 2**63 - 1), ("9223372036854775808", 9.223372036854776e18), ("infinity", math.inf),
    ("0x1p3", 8.0), ("2000-03-20T12:00:00", "2000-03-20T12:00:00"), ("1_000", "1_000"), (".e5", ".e5"),
    ("1e+", "1e+"), ("0x", "0x"), ("00", 0), ("-0.0", -0.0),
]


@pytest.mark.parametrize("text, value", RCL_TYPING)
def test_rcl_scalar_typing(text, value):
    got = rcl_scalar(text)
    assert type(got) is type(value) and got == value, (text, got)
    assert rcl_scalar(text, quoted=True) == text


def test_rcl_scalar_nan():
    for text in (".nan", ".NaN", "nan", "-nan"):
        assert math.isnan(rcl_scalar(text))


# --- 11. sweep and plot sweep ----------------------------------------------------------------------------------

SMALL = ["--altitude-km-min", "150", "--altitude-km-max", "170", "--altitude-points", "2", "--ballistic-min",
         "5e-5", "--ballistic-max", "2e-4", "--ballistic-points", "3", "--orbits", "3", "--step-deg", "10",
         "--progress", "off", "--no-floquet-summary"]


@pytest.fixture(scope="module")
def saved_map(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("map")
    assert main(["sweep", *SMALL, "--out", str(d / "m.png"), "--npz", str(d / "map")]) == 0
    return d / "map"


def test_npz_written_where_asked_and_reported(saved_map, capsys):
    """--npz out writes the file at exactly the path given (no .npz appended) and reports that path."""
    assert saved_map.exists() and not saved_map.with_suffix(".npz").exists()
    assert zipfile.is_zipfile(saved_map)
    res = SweepResult.read_npz(saved_map)
    assert res.shape == (2, 3)


def test_npz_to_a_full_device_fails(capsys, tmp_path):
    """--npz /dev/full writes to the device itself (no /dev/full.npz: we run as root in CI): ENOSPC, exit 2."""
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full here")
    stray = Path("/dev/full.npz")
    existed = stray.exists()
    line = one_error(capsys, "sweep", *SMALL, "--out", str(tmp_path / "m.png"), "--npz", "/dev/full")
    assert "--npz: cannot write /dev/full" in line
    assert stray.exists() == existed


def test_workers_capped_at_the_cpu_count(capsys, tmp_path):
    rc, out, err = run(capsys, "sweep", *SMALL, "--out", str(tmp_path / "m.png"), "--workers", "1000", "--json")
    assert rc == 0
    assert json.loads(out)["workers"] == (os.cpu_count() or 1)
    assert f"--workers 1000 capped at {os.cpu_count() or 1}" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("value", ["1e308", "inf", "nan", "1e-320"])
def test_ballistic_range_is_bounded(capsys, tmp_path, value):
    """--ballistic-max 1e308 is refused before any work, so matplotlib never sees it."""
    out = tmp_path / "never.png"
    line = one_error(capsys, "sweep", "--ballistic-max", value, "--out", str(out))
    assert "--ballistic-max" in line and not out.exists()


def _damaged(saved: Path, tmp: Path) -> dict[str, bytes]:
    """28 damaged copies of a real map: truncations, byte flips, missing/wrong members, wrong shapes."""
    good = saved.read_bytes()
    out = {f"trunc{n}": good[:n] for n in (0, 1, 4, 30, 100, len(good) // 3, len(good) // 2, len(good) - 22,
                                            len(good) - 1)}
    for i, frac in enumerate((0.05, 0.2, 0.4, 0.6, 0.8, 0.95)):
        b = bytearray(good)
        b[int(frac * len(b))] ^= 0xFF
        out[f"flip{i}"] = bytes(b)
    with np.load(saved, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}

    def npz(**change: object) -> bytes:
        a = {k: v for k, v in arrays.items() if k not in change or change[k] is not None}
        a.update({k: v for k, v in change.items() if v is not None})
        buf = io.BytesIO()
        np.savez(buf, **a)
        return buf.getvalue()

    out["no_status"] = npz(status=None)
    out["no_params"] = npz(params_json=None)
    out["status_shape"] = npz(status=np.zeros((3, 2), np.int8))
    out["status_value"] = npz(status=np.full((2, 3), 7, np.int8))
    out["altitude_2d"] = npz(altitude_km=np.zeros((2, 2)))
    out["altitude_text"] = npz(altitude_km=np.array(["a", "b"]))
    out["ballistic_inf"] = npz(ballistic=np.array([1e-5, 1e-4, np.inf]))
    out["fc_shape"] = npz(first_crossing_orbit=np.zeros(6))
    out["orbits_vector"] = npz(orbits=np.array([1.0, 2.0]))
    out["params_not_json"] = npz(params_json=np.array("{not json"))
    out["params_list"] = npz(params_json=np.array("[1, 2]"))
    out["params_bad_value"] = npz(params_json=np.array('{"mass_kg": -1}'))
    out["object_array"] = b"\x93NUMPY" + good[6:200]
    return out


@pytest.mark.slow  # heavy for `make test-fast`'s inner loop; `make test` runs it
def test_plot_sweep_on_damaged_maps_is_one_line(saved_map, tmp_path, capsys):
    """27 of 28 damaged NPZ files crashed `tether-sim plot sweep` (BadZipFile, zlib.error, KeyError, ...)."""
    cases = _damaged(saved_map, tmp_path)
    assert len(cases) >= 28
    for name, blob in cases.items():
        p = tmp_path / f"{name}.npz"
        p.write_bytes(blob)
        out = tmp_path / f"{name}.png"
        rc = main(["plot", "sweep", str(p), "--out", str(out)])
        cap = capsys.readouterr()
        if rc == 0:  # a flip that zip's CRC and the checks cannot see (e.g. inside a name): still a map
            assert out.exists(), name
            continue
        assert rc == 2, (name, cap.err)
        lines = cap.err.strip().splitlines()
        assert len(lines) == 1 and "cannot read a sweep map" in lines[0], (name, cap.err)
        assert not out.exists()


# --- found by test_fuzz.py ---------------------------------------------------------------------------------------

def test_vanishing_gravity_is_one_line(capsys):
    """--gravitational-parameter-m3-s2 1e-320: omega = 0, refused in one line before Simulation divides by it."""
    line = one_error(capsys, "simulate", "--gravitational-parameter-m3-s2", "1e-320")
    assert "gravitational_parameter_m3_s2" in line and "too small" in line


@pytest.mark.parametrize("option", ["--rho-day", "--rho-night"])
def test_sweep_map_with_a_vanishing_density_draws(capsys, tmp_path, option):
    """A density of 1e-320 puts Eq. (10) at ~1e307: the line is left off the map, so
    matplotlib's axis limits stay finite."""
    out = tmp_path / "m.png"
    rc, _, err = run(capsys, "sweep", *SMALL, option, "1e-320", "--out", str(out))
    assert rc == 0, err
    from matplotlib.image import imread
    assert imread(out)[..., :3].std() > 0.05


def test_floquet_map_with_a_vanishing_density_draws(capsys, tmp_path):
    out, fl = tmp_path / "m.png", tmp_path / "f.png"
    rc, _, err = run(capsys, "sweep", *SMALL, "--rho-night", "1e-320", "--out", str(out), "--floquet-out", str(fl))
    assert rc == 0, err
    from matplotlib.image import imread
    assert imread(fl)[..., :3].std() > 0.05


@pytest.mark.parametrize("argv", [["plot", "cut", "--points=--"], ["plot", "cut", "--ratio-max=--"],
                                  ["simulate", "--orbits=--"]])
def test_an_option_value_of_double_dash_is_one_line(argv, capsys):
    """Python 3.11's argparse turns ``--opt=--`` into [] (found by test_fuzz): one line, exit 2."""
    from tether_sim.cli.main import main

    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "expected one value, got '--'" in err, err
