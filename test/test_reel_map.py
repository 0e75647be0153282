"""The deployment/retrieval map (tether_sim.studies.reelmap) and its CLI (``tether-sim reelmap``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tether_sim.cli.main import main
from tether_sim.config.scenario import load_scenario
from tether_sim.core.simulation import Simulation
from tether_sim.errors import ParameterError
from tether_sim.studies.reelmap import cell_params, reel_map


@pytest.fixture(scope="module")
def fig4() -> dict:
    return load_scenario("paper_fig4")


def test_cell_is_a_constant_rate_maneuver_plus_settling(fig4):
    """A deploy cell starts at short_m, reels at +rate to long_m, then holds for settle_orbits."""
    p = cell_params(fig4, 240.0, 0.3, "deploy", 100.0, 1000.0, 1.0)
    r = Simulation(p).run()
    assert r.length_m[0] == 100.0 and r.length_m[-1] == pytest.approx(1000.0, abs=1e-9)
    held = r.length_rate_m_s == 0.0
    assert held.any() and r.orbit[-1] - r.orbit[np.argmax(held)] == pytest.approx(1.0, abs=0.02)


def test_map_finds_the_paper_case_unbounded_and_high_altitude_bounded(fig4):
    """At 160 km a slow deployment from 100 m is blown past the horizontal (C_1 = 26 there); at 260 km not."""
    m = reel_map(fig4, [160.0, 260.0], [0.03], "deploy")
    assert m.bounded.tolist() == [[False], [True]]
    assert m.c_day_short[0] > 3.0 > m.c_day_short[1]
    assert 0.0 < m.first_crossing_orbit[0, 0] < 0.2 and np.isnan(m.first_crossing_orbit[1, 0])


def test_day_night_density_decides_slow_maneuvers_near_one_km(fig4):
    """At 160 km, 950 m -> 1 km at 1 mm/s: bounded with the mean density, diverges with day/night densities."""
    dn = reel_map(fig4, [160.0], [0.001], "deploy", short_m=950.0)
    uni = reel_map(fig4, [160.0], [0.001], "deploy", short_m=950.0, day_night=False)
    assert not dn.bounded[0, 0] and uni.bounded[0, 0]


def test_bad_inputs_are_one_line_errors(fig4):
    with pytest.raises(ParameterError, match="short_m"):
        reel_map(fig4, [160.0], [0.1], "deploy", short_m=2000.0)
    with pytest.raises(ParameterError, match="rate_m_s"):
        reel_map(fig4, [160.0], [-0.1], "deploy")
    with pytest.raises(ParameterError, match="mode"):
        reel_map(fig4, [160.0], [0.1], "sideways")


def test_cli_reelmap_json_and_png(tmp_path, capsys):
    png = tmp_path / "map.png"
    rc = main(["reelmap", "--altitudes", "240,260", "--rates", "0.1:1:2", "--mode", "deploy", "--json",
               "--png", str(png)])
    assert rc == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["maps"][0]["bounded"] == [[True, True], [True, True]]
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_reelmap_bad_span_exits_2(capsys):
    assert main(["reelmap", "--rates", "0:1:5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "rates" in err[0]
