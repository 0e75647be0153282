"""tether-sim sweep: grid points equal single runs; local, process and dask execution agree; bad input exits 2."""

from __future__ import annotations

import json
import math
import sys

import numpy as np
import pytest
from conftest import mesh_data

from tether_sim.cli.main import main
from tether_sim.config.scenario import load_scenario
from tether_sim.core.simulation import Simulation
from tether_sim.errors import ParameterError
from tether_sim.studies.sweep import SweepSpec, check_memory, run_sweep
from tether_sim.studies.sweep_map import STATUS_CROSSED, STATUS_NO_CROSSING, STATUS_NO_STEADY_STATE

# A small grid around the paper's point that holds all three statuses (checked below).
ALT = (140.0, 190.0, 6)
BAL = (3e-5, 4e-4, 7)


@pytest.fixture(scope="module")
def params() -> dict:
    return load_scenario("paper_fig4", {"orbits": 10.0, "step_deg": 5.0})


@pytest.fixture(scope="module")
def local(params):
    return run_sweep(SweepSpec.from_ranges(params, ALT, BAL), workers=1, progress=False)


def test_grid_holds_every_status(local):
    st = set(np.unique(local.status).tolist())
    assert st == {STATUS_NO_CROSSING, STATUS_CROSSED, STATUS_NO_STEADY_STATE}
    bad = local.status == STATUS_NO_STEADY_STATE
    assert np.all((local.c_day >= 3) | (local.c_night >= 3) == bad)
    assert np.all(np.isnan(local.first_crossing_orbit[bad])) and np.all(np.isnan(local.max_abs_theta[bad]))
    # capped value: the run length where there is no crossing
    assert np.all(local.orbits_to_crossing[local.status == STATUS_NO_CROSSING] == local.orbits)


def test_points_equal_single_simulation_runs(params, local):
    """Every steady-state point (crossed or not) is exactly a Simulation at those parameters."""
    crossed = np.argwhere(local.status == STATUS_CROSSED)
    quiet = np.argwhere(local.status == STATUS_NO_CROSSING)
    assert len(crossed) >= 3 and len(quiet) >= 3
    h0, scale = params["altitude_km"], local.scale_height_km
    picks = list(crossed[:: max(1, len(crossed) // 6)]) + list(quiet[:: max(1, len(quiet) // 6)])
    for i, j in picks:
        h, b = float(local.altitude_km[i]), float(local.ballistic[j])
        f = math.exp(-(h - h0) / scale)  # the documented two-level altitude scaling
        # C_D A/(m l) = b with C_D = 2.2, A = 1, l = 1000: choose the mass
        sim = Simulation({**params, "altitude_km": h, "mass_kg": 2.2 / (1000.0 * b),
                          "rho_day_kg_m3": params["rho_day_kg_m3"] * f,
                          "rho_night_kg_m3": params["rho_night_kg_m3"] * f})
        assert sim.c_day == pytest.approx(local.c_day[i, j], rel=1e-12)
        res = sim.run()
        fc = res.first_crossing.orbit if res.first_crossing else math.nan
        if math.isnan(fc):
            assert local.status[i, j] == STATUS_NO_CROSSING
        else:
            assert local.first_crossing_orbit[i, j] == pytest.approx(fc, abs=1e-9)
        assert local.max_abs_theta[i, j] == pytest.approx(res.max_abs_theta, abs=1e-9)
        assert res.max_abs_theta >= np.max(np.abs(res.theta))  # turning points inside steps count too


def test_workers_2_equals_workers_1(params, local):
    spec = SweepSpec.from_ranges(params, ALT, BAL)
    two = run_sweep(spec, workers=2, chunk_points=5, progress=False)
    np.testing.assert_array_equal(two.status, local.status)
    np.testing.assert_array_equal(two.first_crossing_orbit, local.first_crossing_orbit)
    np.testing.assert_array_equal(two.max_abs_theta, local.max_abs_theta)


@pytest.mark.slow  # several seconds: `make test` only
def test_dask_local_cluster_equals_local(params, local, tmp_path):
    distributed = pytest.importorskip("distributed")
    spec = SweepSpec.from_ranges(params, ALT, BAL)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        # by address, as --dask-scheduler does
        res = run_sweep(spec, dask_scheduler=cluster.scheduler_address, chunk_points=6, progress=False)
        npz = tmp_path / "dask.npz"
        rc = main(["sweep", "--altitude-km-min", str(ALT[0]), "--altitude-km-max", str(ALT[1]), "--altitude-points",
                   str(ALT[2]), "--ballistic-min", str(BAL[0]), "--ballistic-max", str(BAL[1]), "--ballistic-points",
                   str(BAL[2]), "--orbits", "10", "--step-deg", "5", "--dask-scheduler", cluster.scheduler_address,
                   "--out", str(tmp_path / "dask.png"), "--npz", str(npz), "--progress", "off"])
        assert rc == 0
    np.testing.assert_array_equal(res.status, local.status)
    np.testing.assert_array_equal(res.first_crossing_orbit, local.first_crossing_orbit)
    np.testing.assert_array_equal(res.max_abs_theta, local.max_abs_theta)
    with np.load(npz) as z:  # the CLI's --dask-scheduler path too
        np.testing.assert_array_equal(z["first_crossing_orbit"], local.first_crossing_orbit)
        np.testing.assert_array_equal(z["status"], local.status)


def test_unreachable_scheduler_is_a_parameter_error(params):
    spec = SweepSpec.from_ranges(params, (160.0, 160.0, 1), (1e-4, 1e-4, 1))
    with pytest.raises(ParameterError, match="^dask_scheduler: cannot connect"):  # the argument, not a CLI flag
        run_sweep(spec, dask_scheduler="tcp://127.0.0.1:1", progress=False, dask_timeout_s=1.0)


def test_progress_bar_only_on_a_terminal(monkeypatch):
    import io

    from tether_sim.studies.sweep import _progress

    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    monkeypatch.setattr(sys, "stderr", io.StringIO())
    bar = _progress(10, None)
    assert not hasattr(bar, "format_dict")  # not a tqdm bar
    bar.update(10)
    bar.close()
    assert sys.stderr.getvalue() == ""
    tty = Tty()
    monkeypatch.setattr(sys, "stderr", tty)
    bar = _progress(10, None)
    bar.update(10)
    bar.close()
    assert "10/10" in tty.getvalue()


def test_nrlmsis_densities_per_altitude(params):
    p = {**params, "density_model": "nrlmsis", "f107_sfu": 70.0, "f107a_sfu": 70.0}
    res = run_sweep(SweepSpec.from_ranges(p, (150.0, 200.0, 3), (1e-4, 1e-4, 1)), progress=False)
    assert np.all(np.diff(res.rho_night) < 0) and np.all(res.rho_day > res.rho_night)


def test_cli_writes_png_csv_and_json(tmp_path, capsys):
    out, csv = tmp_path / "map.png", tmp_path / "map.csv"
    rc = main(["sweep", "--altitude-km-min", "140", "--altitude-km-max", "190", "--altitude-points", "4",
               "--ballistic-min", "3e-5", "--ballistic-max", "4e-4", "--ballistic-points", "5", "--orbits", "6",
               "--step-deg", "5", "--out", str(out), "--csv", str(csv), "--json", "--progress", "off"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["points"] == 20 and summary["crossed"] + summary["no_crossing"] + summary["no_steady_state"] == 20
    from matplotlib.image import imread

    assert imread(out)[..., :3].std() > 0.05  # a drawn map, not a blank canvas
    rows = np.genfromtxt(csv, delimiter=",", names=True)
    assert rows.size == 20 and "status" in rows.dtype.names
    assert int(np.sum(rows["status"] == STATUS_CROSSED)) == summary["crossed"]


@pytest.mark.parametrize("argv, needle", [
    (["--altitude-km-min", "200", "--altitude-km-max", "100"], "empty range"),
    (["--altitude-km-min", "-10"], "--altitude-km-min: must be in [0, 1000] km"),
    (["--ballistic-min", "1e-4", "--ballistic-max", "1e-4", "--ballistic-points", "5"], "empty range"),
    (["--ballistic-min", "0"], "--ballistic-min: must be in [1e-12, 1e+06]"),
    (["--altitude-points", "0"], "--altitude-points"),
    (["--altitude-points", "100000", "--ballistic-points", "100000"], "too large"),
    (["--workers", "0"], "--workers"),
    (["--f107-sfu", "-3"], "f107_sfu"),
])
def test_bad_input_is_one_line_exit_2(argv, needle, tmp_path, capsys):
    out = tmp_path / "never.png"
    assert main(["sweep", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], err
    assert not out.exists()  # rejected before any work


def test_memory_guard_direct():
    with pytest.raises(ParameterError, match="too large"):
        check_memory(10**5, 10**5)
    check_memory(100, 100)


@pytest.mark.slow  # heavy for `make test-fast`'s inner loop; `make test` runs it
def test_grid_without_steady_state_is_marked_not_an_error(tmp_path, capsys, figures):
    rc = main(["sweep", "--altitude-km-min", "120", "--altitude-km-max", "130", "--altitude-points", "3",
               "--ballistic-min", "1e-2", "--ballistic-max", "2e-2", "--ballistic-points", "3", "--json",
               "--out", str(tmp_path / "m.png"), "--floquet-out", str(tmp_path / "f.png"), "--progress", "off"])
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    assert s["no_steady_state"] == 9 and s["crossed"] == 0 and s["fastest_crossing"] is None
    ax = figures[0].axes[0]
    assert np.all(np.isnan(mesh_data(ax, 0)))  # no crossing orbit anywhere ...
    assert np.all(mesh_data(ax, 1) == 1.0)  # ... and every cell drawn as "no steady state"
    assert any("no steady state" in str(h.get_label()) for h in ax.lines)
    assert (tmp_path / "m.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_single_point_is_the_paper_example(params):
    """1 x 1 map at h = 160 km, C_D A/(m l) = 1.1e-4: the paper_fig4 run (ninth orbit)."""
    p = {**params, "orbits": 12.0, "step_deg": 2.0}
    res = run_sweep(SweepSpec.from_ranges(p, (160.0, 160.0, 1), (1.1e-4, 1.1e-4, 1)), progress=False)
    ref = Simulation.from_scenario("paper_fig4").run().first_crossing.orbit
    assert res.first_crossing_orbit[0, 0] == pytest.approx(ref, abs=1e-9) and 8.0 < ref < 9.0
