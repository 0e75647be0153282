"""The hostile tester, made permanent: property-based tests with hypothesis.

For the schema (any value of any type for every key), the parameter-file reader (hostile YAML, binary,
huge files), every option of every offline command (NaN, inf, 0, negatives, 1e308, 1e-320, text) and
damaged sweep maps: never a traceback, never a hang, one clear line with exit status 2 (or success).
Everything runs in this process through ``main([...])`` with stdout/stderr captured, so a case costs
milliseconds. Tiers (test/conftest.py): ``HYPOTHESIS_PROFILE=fast`` (make test-fast), ``ci`` (make test,
the default), ``release`` (make test-fuzz, 30x the examples).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import warnings

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from tether_sim.cli.main import build_parser, main
from tether_sim.config.scenario import load_yaml, rcl_scalar
from tether_sim.config.schema import PARAMS, validate
from tether_sim.core.simulation import Simulation
from tether_sim.errors import ParameterError, TetherSimError
from tether_sim.studies.sweep import SweepSpec, check_workers
from tether_sim.studies.sweep_map import SweepResult

pytestmark = pytest.mark.fuzz

MESSAGE_MAX = 600  # characters of one error line, whatever the input

HOSTILE = ["nan", "NaN", "inf", "-inf", "0", "-0", "-1", "-1e-9", "1e308", "-1e308", "1e-320", "-1e-320",
           "1e400", "abc", "", " ", "1e", "0x10", "1:30", "1_0", "true", "\u00e9", "-", "--", "1,5", "9" * 40]
values = st.one_of(st.sampled_from(HOSTILE), st.integers(-3, 12).map(str),
                   st.floats(allow_nan=True, allow_infinity=True).map(repr), st.text(max_size=12))

ANY = st.recursive(st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=30),
                             st.binary(max_size=10)),
                   lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=5), kids, max_size=4),
                   max_leaves=12)


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    """main(argv) in-process: (exit code, stdout, stderr); a RuntimeWarning (numpy overflow, ...) counts as
    stderr text, as it would in a real run (two more lines before the message, or a 'success' with noise)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always", RuntimeWarning)
        rc = main(argv)  # an exception here is the bug this file looks for
    noise = "".join(f"{x.filename}:{x.lineno}: RuntimeWarning: {x.message}\n" for x in w
                    if issubclass(x.category, RuntimeWarning))
    return rc, out.getvalue(), noise + err.getvalue()


def assert_clean(rc: int, err: str, argv: list[str]) -> None:
    assert rc in (0, 2), (rc, argv, err)
    assert "Traceback" not in err, (argv, err)
    assert "RuntimeWarning" not in err, (argv, err)
    if rc == 2:
        lines = err.strip().splitlines()
        assert lines, argv
        # argparse's own usage errors print the usage first; the error itself is one bounded line
        assert "error:" in lines[-1] and len(lines[-1]) <= MESSAGE_MAX, (argv, err)
        if not lines[-1].startswith(("usage:", "tether-sim: error:")) and "usage:" not in err:
            assert len(lines) == 1, (argv, err)


def assert_one_line(exc: TetherSimError) -> None:
    text = str(exc)
    assert "\n" not in text and 0 < len(text) <= MESSAGE_MAX, text


# --- the schema and the reader -----------------------------------------------------------------------------------

@given(name=st.sampled_from([p.name for p in PARAMS]), value=ANY, strict=st.booleans())
def test_schema_any_value_for_every_key(name, value, strict):
    try:
        out = validate({name: value}, partial=True, strict=strict)
    except ParameterError as exc:
        assert_one_line(exc)
        assert str(exc).startswith(name + ":")
    else:
        v = out[name]
        assert isinstance(v, next(p.type for p in PARAMS if p.name == name))
        assert not (isinstance(v, float) and math.isinf(v))


@given(st.text(max_size=40))
@example("1e-308")
@example("0x1p-1074")
@example("-0x")
def test_rcl_scalar_is_total(text):
    v = rcl_scalar(text)
    assert isinstance(v, (bool, int, float, str))
    if isinstance(v, int) and not isinstance(v, bool):
        assert -(2**63) <= v < 2**63


YAML_BITS = ["/**:", "  ros__parameters:", "    mass_kg: 20.0", "    mass_kg: &a [1, 2]", "    x: *a", "---",
             "...", "%YAML 1.1", "? [a]", ": b", "    altitude_km: 160", "    msis_epoch: 2000-03-20T12:00:00",
             "    orbits: .inf", "    publish_every: 1e400", "- 1", "{", "}", "[", "\t", "'", '"',
             "!!python/object:os.system",
             "!!binary aGVsbG8=", "    <<: {a: 1}", "    step_deg: !!str 5", "    density_model: |", "      smooth"]


@given(lines=st.lists(st.one_of(st.sampled_from(YAML_BITS), st.text(max_size=20)), max_size=12))
def test_reader_any_yaml(tmp_path_factory, lines):
    p = tmp_path_factory.mktemp("y") / "f.yaml"
    p.write_bytes("\n".join(lines).encode("utf-8", "surrogatepass"))  # lone surrogates: invalid UTF-8
    try:
        values_ = load_yaml(p)
    except ParameterError as exc:
        assert_one_line(exc)
    else:
        validate(values_, partial=True, strict=True)


@given(st.binary(max_size=300))
def test_reader_any_bytes(tmp_path_factory, blob):
    p = tmp_path_factory.mktemp("b") / "f.yaml"
    p.write_bytes(blob)
    try:
        load_yaml(p)
    except ParameterError as exc:
        assert_one_line(exc)


@given(params=st.dictionaries(st.sampled_from([p.name for p in PARAMS]), ANY, max_size=4),
       h=st.tuples(values, values, values), b=st.tuples(values, values, values), scale=values,
       workers=ANY, chunk=ANY)
@settings(max_examples=50)
def test_sweep_spec_any_input(params, h, b, scale, workers, chunk):
    def num(text: str) -> object:
        try:
            return float(text)
        except ValueError:
            return text

    try:
        check_workers(workers, chunk)
    except ParameterError as exc:
        assert_one_line(exc)
    try:
        SweepSpec.from_ranges(params, tuple(map(num, h)), tuple(map(num, b)), num(scale))  # type: ignore[arg-type]
    except ParameterError as exc:
        assert_one_line(exc)


# --- every option of every command ------------------------------------------------------------------------------

# Options left out: output paths (writing to random paths), the dask address (network), worker processes
# (process start-up per case); each has its own test in test_inputs.py / test_sweep.py.
SKIP = {"--help", "--out", "-o", "--csv", "--npz", "--floquet-out", "--dask-scheduler", "--workers", "--progress",
        "--png"}

BASE = {
    "simulate": ["--orbits", "0.3", "--step-deg", "10"],
    "resonance": [],
    "sweep": ["--altitude-km-min", "150", "--altitude-km-max", "170", "--altitude-points", "2", "--ballistic-min",
              "5e-5", "--ballistic-max", "2e-4", "--ballistic-points", "2", "--orbits", "0.5", "--step-deg", "15",
              "--progress", "off", "--no-floquet-summary", "--no-floquet-overlay"],
    "plot fig4": ["--orbits", "0.3", "--step-deg", "15"],
    "plot sensitivity": ["--orbits", "0.5", "--step-deg", "15", "--points", "3"],
    "plot cut": ["--orbits", "0.5", "--step-deg", "15", "--points", "3"],
    "plot density": [],
    "reelmap": ["--altitudes", "160,170", "--rates", "1,5", "--short-m", "500", "--long-m", "1000",
                "--settle-orbits", "0.5", "--mode", "deploy"],
}
NO_OUT = ("simulate", "resonance", "reelmap")  # commands without --out


def _options(command: str) -> list[str]:
    parser = build_parser()
    for word in command.split():
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))  # noqa: SLF001
        parser = sub.choices[word]
    return sorted({a.option_strings[-1] if a.option_strings[-1].startswith("--") else a.option_strings[0]
                   for a in parser._actions if a.option_strings and a.nargs != 0  # noqa: SLF001
                   and not set(a.option_strings) & SKIP})


@pytest.mark.parametrize("command", list(BASE))
def test_every_option_with_hostile_values(command, tmp_path_factory):
    options = _options(command)
    assert len(options) >= (2 if command in ("plot density",) else 3), options
    expensive = command.startswith("plot") or command in ("sweep", "reelmap")  # a success costs ~0.3-1 s

    @given(st.lists(st.tuples(st.sampled_from(options), values), min_size=1, max_size=3))
    @settings(max_examples=max(5, settings().max_examples // (5 if expensive else 2)),
              suppress_health_check=[HealthCheck.too_slow])
    def case(pairs):
        out = tmp_path_factory.mktemp("o") / "x.png"
        argv = [*command.split(), *BASE[command]]
        for opt, val in pairs:
            argv += [f"{opt}={val}"]  # '=' so that a value such as "-1" or "--" stays a value
        if command not in NO_OUT:
            argv += ["--out", str(out)]
        rc, _out, err = run_cli(argv)
        assert_clean(rc, err, argv)

    case()


# --- damaged sweep maps ----------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def map_bytes(tmp_path_factory) -> bytes:
    d = tmp_path_factory.mktemp("map")
    rc, _, err = run_cli(["sweep", *BASE["sweep"], "--out", str(d / "m.png"), "--npz", str(d / "m.npz")])
    assert rc == 0, err
    return (d / "m.npz").read_bytes()


@given(data=st.data())
@settings(max_examples=60)
def test_damaged_map_any_flip_or_cut(map_bytes, tmp_path_factory, data):
    blob = bytearray(map_bytes)
    for _ in range(data.draw(st.integers(0, 4), label="flips")):
        i = data.draw(st.integers(0, len(blob) - 1))
        blob[i] = data.draw(st.integers(0, 255))
    cut = data.draw(st.integers(0, len(blob)), label="cut")
    d = tmp_path_factory.mktemp("d")
    p = d / "m.npz"
    p.write_bytes(bytes(blob[:cut]))
    try:
        res = SweepResult.read_npz(p)
    except ParameterError as exc:
        assert_one_line(exc)
        assert str(exc).startswith("npz_path: cannot read a sweep map")
    else:
        assert res.status.shape == res.first_crossing_orbit.shape
        rc, _, err = run_cli(["plot", "sweep", str(p), "--out", str(d / "p.png"), "--no-floquet-overlay"])
        assert_clean(rc, err, ["plot", "sweep"])


# --- and, without chance: every option of every command with each hostile value --------------------------------

GRID = ["nan", "inf", "-inf", "0", "-1", "1e308", "-1e308", "1e-320", "abc", ""]
# Commands that draw a PNG on success (~0.3 s) try their own options only, the schema options they share
# with simulate being tried there.
SCHEMA_OPTIONS = {"--" + p.name.replace("_", "-") for p in PARAMS} | {"--rho-day", "--rho-night", "--scenario"}
FREE_TEXT = {"--title"}  # any text is a valid title (and costs a drawing): left to the random tests
# Known slow, not a traceback (core): retrieval at 1 m/s to the 1 m minimum spins theta up to ~1e5 rad (the
# RK8 steps refuse it, the Taylor steps follow it). Tried by test_retrieval_to_the_minimum_length_is_prompt.
KNOWN_SLOW = {("simulate", "--length-rate-m-s", "-1")}


@pytest.mark.slow
@pytest.mark.parametrize("command", list(BASE))
def test_every_option_with_every_hostile_value(command, tmp_path):
    """Each option alone with each of GRID: success or one line with exit 2 (all failures listed at once)."""
    options = _options(command)
    draws = command not in NO_OUT
    if command not in ("simulate", "resonance"):
        options = [o for o in options if (o not in SCHEMA_OPTIONS or command == "plot density")
                   and o not in FREE_TEXT]
    failures = []
    for opt in options:
        for val in GRID:
            if (command, opt, val) in KNOWN_SLOW:
                continue
            argv = [*command.split(), *BASE[command], f"{opt}={val}"] + (["--out", str(tmp_path / "x.png")]
                                                                          if draws else [])
            try:
                rc, _out, err = run_cli(argv)
                assert_clean(rc, err, argv)
            except Exception as exc:  # noqa: BLE001 - collect them all, report once
                failures.append(f"{' '.join(argv)}: {type(exc).__name__}: {str(exc)[:200]}")
    assert not failures, "\n".join(failures)


def test_retrieval_to_the_minimum_length_is_prompt():
    """A 1 m/s retrieval to length_min_m = 1 m spins theta up to ~6e5 rad: the Taylor steps follow it to the
    minimum length within the test's time limit (the RK8 steps refuse it in one line, bounded substeps)."""
    rc, out, err = run_cli(["simulate", "--orbits", "0.3", "--step-deg", "10", "--length-rate-m-s=-1"])
    assert rc == 0 and err == "" and "Final: l = 1.00 m" in out, (rc, err)
    sim = Simulation.from_scenario("paper_fig4", orbits=0.3, step_deg=10.0, length_law="rate",
                                   length_rate_m_s=-1.0)
    sim.extended_taylor = False
    with pytest.raises(TetherSimError, match="spins faster than 300 turns per step"):
        sim.run()
