"""``tether-sim watch`` (tether_sim.cli.watch): as written in the docs, against a real simulator over DDS,
and its message logic (the Watch class) without ROS."""

from __future__ import annotations

import json
import math
import re

import pytest
from conftest import SCENARIOS

from tether_sim.cli.watch import Watch
from tether_sim.config.scenario import load_scenario
from tether_sim.core.simulation import Simulation
from tether_sim.rosenv import apply_loopback, loopback_variables

# A run that crosses the local horizontal within a few hundred seconds of sim time (a fraction of an orbit).
QUICK = {"orbits": 0.5, "initial_theta_deg": 85.0, "initial_theta_rate_rad_s": 0.0005}


@pytest.mark.subprocess
def test_watch_started_before_the_simulator_prints_theta_psi_and_the_crossing(procs):
    """The recipe: ``tether-sim watch`` in one shell, then the simulator (with density model and monitor)."""
    sim = Simulation(load_scenario(str(SCENARIOS / "paper_fig4.yaml"), QUICK))
    lib = sim.run()
    watch = procs.module("tether_sim.cli.main", "watch", "--timeout", "120", "--period", "0")
    assert watch.stdout is not None
    assert watch.stdout.readline().startswith("watching /tether/joint_states")  # subscribed: start the run
    overrides = [x for k, v in QUICK.items() for x in ("-p", f"{k}:={v}")]
    run = procs.module("tether_sim.nodes.bringup", "--exit-when-done", "--no-scene", "--ros-args",
                       "--params-file", str(SCENARIOS / "paper_fig4.yaml"), "-p", "realtime_factor:=0.0", *overrides,
                       "--log-level", "warn")
    out, _ = watch.communicate(timeout=150)
    assert watch.returncode == 0, out
    run.communicate(timeout=60)
    lines = out.splitlines()
    assert lines[-1].startswith("run complete: 1 crossing(s)"), out
    samples = [ln for ln in lines if ln.startswith("t = ")]
    assert len(samples) == len(lib.psi), (len(samples), len(lib.psi))  # --period 0: every sample
    theta = [float(re.search(r"theta = +(\S+) deg", ln).group(1)) for ln in samples]  # type: ignore[union-attr]
    psi = [float(re.search(r"Psi = +(\S+) deg", ln).group(1)) for ln in samples]  # type: ignore[union-attr]
    assert theta[-1] == pytest.approx(math.degrees(lib.theta[-1]), abs=1e-3)  # printed to 3 decimals
    assert psi[-1] == pytest.approx(math.degrees(sim.psi_end), abs=1e-3)
    crossing = next(ln for ln in lines if ln.startswith("CROSSING"))
    orbit = float(re.search(r"orbit (\S+),", crossing).group(1))  # type: ignore[union-attr]
    assert lib.first_crossing is not None and orbit == pytest.approx(lib.first_crossing.orbit, abs=2e-4)


@pytest.mark.subprocess
def test_watch_with_nothing_running_says_so_and_exits_1(procs):
    p = procs.module("tether_sim.cli.main", "watch", "--timeout", "1")
    out, _ = p.communicate(timeout=60)
    assert p.returncode == 1
    assert "watch: error: no sample on /tether/joint_states within 1 s" in out


def _scenario(run: int = 0) -> str:
    return json.dumps({"run": run, "psi_start_rad": 0.0, "psi_end_rad": 2 * math.pi,
                       "derived": {"omega_rad_s": 1e-3}})


def test_watch_ends_with_the_run_and_prints_crossings_and_the_last_sample():
    w = Watch(period_s=10.0)
    w.scenario(_scenario())
    w.sample(0.0, 0.5, now=0.0)
    w.sample(100.0, 0.6, now=1.0)             # within the print period: not printed
    w.crossing(150.0, 0.0239, 1.0)
    end_s = 2 * math.pi / 1e-3
    w.sample(end_s, 0.7, now=2.0)              # the last sample: always printed, and the watch ends
    lines = w.take()
    assert lines[0].startswith("run 0: 1 orbits")
    assert [ln.split("theta")[0].split()[2] for ln in lines if ln.startswith("t =")] == ["0.0", f"{end_s:.1f}"]
    assert any(ln.startswith("CROSSING of the local horizontal (upward) at orbit 0.0239") for ln in lines)
    assert lines[-1] == "run complete: 1 crossing(s) of the local horizontal seen" and w.done


def test_watch_count_and_a_bad_scenario():
    w = Watch(period_s=0.0, count=2)
    w.scenario("{not json")
    w.scenario(json.dumps({"run": 0, "psi_start_rad": "nan", "psi_end_rad": 1.0, "derived": {"omega_rad_s": 1}}))
    w.psi(1.0)
    w.sample(1.0, 0.1, now=0.0)
    assert not w.done
    w.sample(2.0, 0.1, now=0.0)
    lines = w.take()
    assert w.done and sum(ln.startswith("watch: ignoring") for ln in lines) == 2
    assert "Psi =     57.296 deg" in lines[-1]  # without a scenario: the last /tether/psi


def test_loopback_variable_of_each_distro():
    assert loopback_variables({"ROS_DISTRO": "humble"}) == {"ROS_LOCALHOST_ONLY": "1"}
    assert loopback_variables({"ROS_DISTRO": "jazzy"}) == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    assert loopback_variables({}) == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}  # the PyPI wheels: Kilted
    chosen = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    assert apply_loopback(dict(chosen), force=False) == chosen  # the user's own choice is kept
    assert apply_loopback(dict(chosen))["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
