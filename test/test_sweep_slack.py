"""Resonance maps and the slack tether: a point whose tension reaches 0 is marked, in the map, its files and the
CLI's summary, and its numbers end at the event as its single run's do."""

from __future__ import annotations

import numpy as np
import pytest

from tether_sim.cli.main import main
from tether_sim.config.scenario import load_scenario
from tether_sim.studies.sweep import SweepSpec, run_sweep
from tether_sim.studies.sweep_map import SweepResult

# Day drag 1.5 x the night's over 10 orbits: a few points rotate and then go slack (7 of this 30 x 30 grid).
RHO_DAY = 1.56e-9
ALT = (140.0, 200.0, 30)
BAL = (1e-5, 1e-3, 30)


@pytest.fixture(scope="module")
def params() -> dict:
    return load_scenario("paper_fig4", {"orbits": 10.0, "step_deg": 5.0, "rho_day_kg_m3": RHO_DAY})


@pytest.fixture(scope="module")
def mapped(params) -> SweepResult:
    return run_sweep(SweepSpec.from_ranges(params, ALT, BAL), progress=False)


def test_slack_points_are_marked_and_end_at_their_event(mapped) -> None:
    slack = mapped.slack
    assert 3 <= int(slack.sum()) <= 30 and mapped.summary()["slack"] == int(slack.sum())
    so = mapped.slack_orbit
    assert np.all((so[slack] > 0) & (so[slack] < mapped.orbits)) and np.all(np.isnan(so[~slack]))
    # the crossing before the event stays, none after it is counted
    crossed = np.isfinite(mapped.first_crossing_orbit)
    assert np.all(mapped.first_crossing_orbit[slack & crossed] <= so[slack & crossed])


def test_a_slack_point_is_the_batch_member_of_its_parameters(mapped) -> None:
    """The map's point and simulate_batch (and so the single run, test_batch_slack.py) agree to the bit."""
    from tether_sim.core.batch import simulate_batch

    i, j = np.argwhere(mapped.slack)[0]
    r = simulate_batch(np.array([mapped.psi1[i]]), np.array([mapped.c_day[i, j]]), np.array([mapped.c_night[i, j]]),
                       mapped.orbits, np.radians(mapped.params["step_deg"]))
    assert r.slack_orbit[0] == mapped.slack_orbit[i, j]
    assert r.max_abs_theta[0] == mapped.max_abs_theta[i, j]


def test_npz_and_csv_keep_the_slack_column(mapped, tmp_path) -> None:
    back = SweepResult.read_npz(mapped.write_npz(tmp_path / "m.npz"))
    assert np.array_equal(back.slack_orbit, mapped.slack_orbit, equal_nan=True)
    rows = np.genfromtxt(mapped.write_csv(tmp_path / "m.csv"), delimiter=",", names=True)
    assert int(np.sum(np.isfinite(rows["slack_orbit"]))) == int(mapped.slack.sum())


def test_a_map_file_without_the_slack_column_reads_as_taut(mapped, tmp_path) -> None:
    path = mapped.write_npz(tmp_path / "m.npz")
    with np.load(path) as z:
        old = {k: z[k] for k in z.files if k != "slack_orbit"}
    np.savez_compressed(tmp_path / "old.npz", **old)
    back = SweepResult.read_npz(tmp_path / "old.npz")
    assert not np.any(back.slack) and back.slack_orbit.shape == mapped.shape


def test_a_lying_slack_column_is_one_error(mapped, tmp_path) -> None:
    path = mapped.write_npz(tmp_path / "m.npz")
    with np.load(path) as z:
        bad = {k: z[k] for k in z.files}
    bad["slack_orbit"] = np.full(mapped.shape, -1.0)
    np.savez_compressed(tmp_path / "bad.npz", **bad)
    from tether_sim.errors import ParameterError

    with pytest.raises(ParameterError, match="slack_orbit"):
        SweepResult.read_npz(tmp_path / "bad.npz")


def test_the_cli_summary_counts_the_slack_points(mapped, tmp_path, capsys) -> None:
    argv = ["sweep", "--altitude-km-min", "140", "--altitude-km-max", "200", "--altitude-points", "30",
            "--ballistic-min", "1e-5", "--ballistic-max", "1e-3", "--ballistic-points", "30", "--orbits", "10",
            "--step-deg", "5", "--rho-day-kg-m3", str(RHO_DAY), "--out", str(tmp_path / "m.png"),
            "--csv", str(tmp_path / "m.csv"), "--no-floquet-summary", "--no-floquet-overlay", "--progress", "off"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert f"slack tether (run ended at tension 0) {int(mapped.slack.sum())}" in text
    rows = np.genfromtxt(tmp_path / "m.csv", delimiter=",", names=True)
    assert int(np.sum(np.isfinite(rows["slack_orbit"]))) == int(mapped.slack.sum())
