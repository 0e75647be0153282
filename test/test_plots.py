"""Plots: what is drawn is the data (read back from the figure's artists), the PNGs hold it, the Fig. 4 shading
covers the night arcs, the plot subcommands work and fail cleanly."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import mesh_data

from tether_sim.cli.main import main
from tether_sim.config.scenario import load_scenario
from tether_sim.core.simulation import Simulation
from tether_sim.errors import ParameterError
from tether_sim.plots.figures import night_intervals, plot_floquet, plot_libration, plot_sweep
from tether_sim.studies.sweep import SweepSpec, run_sweep

REPO = Path(__file__).resolve().parent.parent
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def read_png(path: Path) -> np.ndarray:
    from matplotlib.image import imread

    assert path.read_bytes()[:8] == PNG_MAGIC
    return imread(path)


def theta_line(fig):
    return next(ln for ln in fig.axes[0].lines if ln.get_label() == r"$\theta$")


def test_night_intervals_follow_the_shadow_geometry():
    sim = Simulation.from_scenario("paper_fig4")
    iv = night_intervals(sim.psi_start, sim.psi1, 0.0, 3.0)
    assert len(iv) == 3
    first = (sim.psi1 - sim.psi_start) / (2 * math.pi)  # dusk of the first orbit
    assert iv[0][0] == pytest.approx(first)
    for a, b in iv:
        assert b - a == pytest.approx(sim.psi2 / (2 * math.pi))
    # clipped at the ends of the window
    assert night_intervals(sim.psi_start, sim.psi1, 0.7, 0.8) == [(0.7, 0.8)]
    assert night_intervals(sim.psi_start, sim.psi1, 0.0, 0.5) == []


def test_plot_libration_shades_the_night_fraction(tmp_path):
    sim = Simulation.from_scenario("paper_fig4")
    res = sim.run()
    out = plot_libration(res.orbit, res.theta, psi_start=sim.psi_start, psi1=sim.psi1,
                         crossings_orbit=[c.orbit for c in res.crossings], out=tmp_path / "fig4.png", title="t")
    img = read_png(out)[..., :3]
    shade = np.all(np.abs(img - 0.82) < 0.01, axis=-1)  # NIGHT_COLOR "0.82"
    cols = shade.mean(axis=0)
    plot_cols = cols > 0.5  # a night column is shaded over most of the axes' height
    # plot area spans the columns where any shading or data is; night is Psi2 / 2 pi of every orbit
    x_any = np.flatnonzero(cols > 0.05)
    frac = plot_cols.sum() / (x_any.max() - x_any.min() + 1)
    expected = sim.psi2 / (2 * math.pi) * 12 / (12 - (2 * sim.psi1) / (2 * math.pi))  # first shade starts at dusk
    assert frac == pytest.approx(expected, abs=0.02)
    # 12 separate night arcs
    edges = np.flatnonzero(np.diff(plot_cols.astype(int)) == 1)
    assert len(edges) == 12


def test_plot_libration_rejects_bad_arrays(tmp_path):
    with pytest.raises(ParameterError, match="theta"):
        plot_libration(np.arange(3.0), np.arange(4.0), psi_start=0.0, psi1=2.0, out=tmp_path / "x.png")
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(ParameterError, match="cannot write"):
        plot_libration(np.arange(3.0), np.arange(3.0), psi_start=0.0, psi1=2.0, out=blocker / "x.png")


def test_sweep_and_floquet_maps(tmp_path, figures):
    """The map's cells are the orbits to the first crossing, its lines Eq. (10); the Floquet panels max |theta|."""
    p = load_scenario("paper_fig4", {"orbits": 6.0, "step_deg": 5.0})
    res = run_sweep(SweepSpec.from_ranges(p, (130.0, 200.0, 8), (2e-5, 5e-4, 9)), progress=False)
    a = read_png(plot_sweep(res, out=tmp_path / "map.png"))
    b = read_png(plot_floquet(res, out=tmp_path / "floquet.png"))
    sweep_fig, floquet_fig = figures
    cells = mesh_data(sweep_fig.axes[0])
    assert cells.shape == (9, 8)  # (ballistic, altitude)
    np.testing.assert_array_equal(np.isnan(cells), np.isnan(res.orbits_to_crossing.T))
    np.testing.assert_allclose(cells[~np.isnan(cells)], res.orbits_to_crossing.T[~np.isnan(cells)], rtol=0)
    eq10 = next(ln for ln in sweep_fig.axes[0].lines if "night" in ln.get_label())
    np.testing.assert_allclose(eq10.get_xdata(), res.altitude_km)
    np.testing.assert_allclose(eq10.get_ydata(), res.resonance_ballistic(day=False), rtol=1e-12)
    sim_panel = mesh_data(floquet_fig.axes[1])
    expect = np.minimum(np.degrees(res.max_abs_theta), 180.0).T
    np.testing.assert_allclose(sim_panel[np.isfinite(expect)], expect[np.isfinite(expect)], rtol=1e-12)
    for img in (a, b):
        assert img.shape[0] > 300 and img.shape[1] > 500
        assert img[..., :3].std() > 0.1  # not a blank canvas


@pytest.mark.parametrize("kind, extra, key", [
    ("fig4", [], "first_crossing_orbit"),
    ("sensitivity", ["--points", "41", "--span", "0.05"], "ninth_orbit_points"),
    ("density", [], "density_kg_m3"),
    ("cut", ["--points", "121", "--orbits", "8"], "simulated_crossing_intervals"),
])
def test_plot_subcommands_write_png(kind, extra, key, tmp_path, capsys, figures):
    out = tmp_path / f"{kind}.png"
    assert main(["plot", kind, "--out", str(out), "--json", *extra]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["out"] == str(out) and key in rep
    img = read_png(out)
    assert img[..., :3].std() > 0.05
    assert len(figures) == 1
    if kind == "fig4":
        assert 8.0 <= rep["first_crossing_orbit"] < 9.0  # the paper: crosses in the ninth orbit
        res = Simulation.from_scenario("paper_fig4").run()  # the drawn line is the library run, in degrees
        line = theta_line(figures[0])
        np.testing.assert_allclose(line.get_xdata(), res.orbit, rtol=0, atol=0)
        np.testing.assert_allclose(line.get_ydata(), np.degrees(res.theta), rtol=0, atol=0)
    if kind == "cut":  # the whole-orbit resonance sits between the day and night lines of Eq. (10)
        ln = rep["lines_ratio"]
        assert ln["eq10_day"] < ln["floquet_phase_1"] < ln["eq10_night"] == 1.0
        assert rep["crossing_verdict_agreement"] > 0.5
    if kind == "density":
        d = rep["density_kg_m3"]
        assert d["high_day_at_160km"] > d["high_night_at_160km"] and d["low_day_at_160km"] > d["low_night_at_160km"]
        assert d["high_night_at_160km"] > d["low_night_at_160km"]


@pytest.mark.parametrize("argv, needle", [
    (["plot", "sensitivity", "--span", "2"], "--span"),
    (["plot", "sensitivity", "--density-model", "nrlmsis"], "density_model"),
    (["plot", "density", "--altitude-km-min", "500", "--altitude-km-max", "100"], "--altitude-km-min"),
    (["plot", "fig4", "--rho-day", "1e-6"], "rho_day_kg_m3"),
    (["plot", "cut", "--ratio-min", "2"], "--ratio-min"),
    (["plot", "nonsense"], "invalid choice"),
])
def test_plot_bad_input_is_one_line_exit_2(argv, needle, tmp_path, capsys):
    out = tmp_path / "never.png"
    extra = ["--out", str(out)] if argv[1] != "nonsense" else []
    assert main([*argv, *extra]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert needle in lines[-1], err
    if argv[1] != "nonsense":  # argparse's own usage errors print the usage line first
        assert len(lines) == 1, err
    assert not out.exists()


@pytest.mark.slow  # heavy for `make test-fast`'s inner loop; `make test` runs it
def test_plot_sweep_replots_a_saved_map(tmp_path, capsys, figures):
    npz = tmp_path / "m.npz"
    assert main(["sweep", "--altitude-km-min", "140", "--altitude-km-max", "190", "--altitude-points", "4",
                 "--ballistic-min", "3e-5", "--ballistic-max", "4e-4", "--ballistic-points", "5", "--orbits", "6",
                 "--step-deg", "5", "--out", str(tmp_path / "a.png"), "--npz", str(npz), "--json",
                 "--progress", "off", "--no-floquet-summary"]) == 0
    first = json.loads(capsys.readouterr().out)
    out = tmp_path / "again.png"
    assert main(["plot", "sweep", str(npz), "--out", str(out), "--floquet-out", str(tmp_path / "f.png"),
                 "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["summary"]["crossed"] == first["crossed"] and rep["summary"]["points"] == 20
    run_fig, replot_fig, floquet_fig = figures  # the run's map, the re-plot, the re-plot's Floquet map
    np.testing.assert_array_equal(mesh_data(replot_fig.axes[0]), mesh_data(run_fig.axes[0]))
    assert np.isfinite(mesh_data(replot_fig.axes[0])).sum() == 20 - first["no_steady_state"]
    assert len(floquet_fig.axes) >= 2 and read_png(tmp_path / "f.png")[..., :3].std() > 0.05
    assert read_png(out).shape[0] > 300
    assert main(["plot", "sweep", str(tmp_path / "missing.npz")]) == 2


def test_plot_bag_shorthand(tmp_path, figures):
    """`tether-sim plot BAG -o fig.png` (the shorthand) plots a recorded bag like `plot bag BAG`: the drawn
    theta is the bag's, which is the library's Fig. 4 run (the reference bag was recorded from it)."""
    out = tmp_path / "bag.png"
    assert main(["plot", str(REPO / "bags" / "reference" / "paper_fig4"), "-o", str(out)]) == 0
    line = theta_line(figures[0])
    res = Simulation.from_scenario("paper_fig4").run()
    x, y = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
    assert x.size > 1000 and np.all(np.diff(x) > 0)
    np.testing.assert_allclose(y, np.interp(x, res.orbit, np.degrees(res.theta)), atol=1e-6)  # deg
    assert read_png(out)[..., :3].std() > 0.05
