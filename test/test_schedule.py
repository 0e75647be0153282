"""tether_sim.core.schedule: one sample grid for the library run, the Stepper, the laws and the simulator node.

The count the simulator node announces on ``/tether/scenario`` (``steps``, built by
:func:`tether_sim.protocol.simulator.scenario_document`) must be the number of steps the library run
records, for every shipped scenario and for random schema-valid parameters; the grid points must be the
run's sample angles bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import SCENARIOS
from hypothesis import given, settings
from hypothesis import strategies as st

from tether_sim.config.run_config import RunConfig
from tether_sim.config.scenario import load_scenario
from tether_sim.control import make_controller
from tether_sim.core.physics import SNAP
from tether_sim.core.schedule import Schedule, arc_steps, next_switch, steps_in
from tether_sim.core.simulation import Simulation
from tether_sim.errors import TetherSimError
from tether_sim.protocol.simulator import scenario_document

SHIPPED = sorted(p.stem for p in SCENARIOS.glob("*.yaml"))


def announced_steps(sim: Simulation) -> int:
    return int(scenario_document(sim, sim.params, 0, "test")["steps"])


def check_grid(sim: Simulation) -> None:
    """Announced steps == recorded steps, and the grid's step ends are the run's samples, bit for bit.

    A run that ends on a slack tether stops inside its last step: its samples are the grid's up to there.
    """
    res = sim.run()
    pa, pb = sim.schedule.intervals()
    assert announced_steps(sim) == sim.schedule.n_steps == pa.size
    assert res.psi[0] == sim.psi_start
    assert np.array_equal(pa[1:], pb[:-1])
    if res.slack_events:
        n = res.psi.size - 1
        assert n <= pa.size and np.array_equal(res.psi[1:-1], pb[:n - 1])
        assert pa[n - 1] <= res.psi[-1] <= pb[n - 1] and res.psi[-1] == res.slack_events[0].psi_rad
        return
    assert res.psi.size - 1 == pa.size
    assert np.array_equal(res.psi[1:], pb)


def test_the_shipped_scenarios_are_found():
    assert {"paper_fig4", "retrieve_160km", "deploy_160km", "inclined_msis_2024"} <= set(SHIPPED)


@pytest.mark.parametrize("name", SHIPPED)
def test_announced_steps_equal_the_library_run_for_every_shipped_scenario(name):
    check_grid(Simulation.from_scenario(name))


def test_the_extended_scenarios_cut_at_their_own_switches():
    """retrieve_160km stops reeling at length_min_m (a switch of its own): 363 steps, one more than the paper's."""
    sim = Simulation.from_scenario("retrieve_160km")
    paper = Schedule.paper(sim.psi_start, sim.psi_end, sim.psi1, sim.step_rad)
    assert sim.extended and sim.schedule.n_steps == 363 and paper.n_steps == 362
    assert any(abs(s - sim.psi_length_limit) < 1e-12 for s in sim.schedule.switches)
    assert Simulation.from_scenario("inclined_msis_2024").schedule.n_steps == 2195


PARAMETERS = st.fixed_dictionaries({
    "altitude_km": st.floats(140.0, 400.0),
    "orbits": st.floats(0.05, 1.5),
    "step_deg": st.floats(1.0, 30.0),
    "initial_psi_deg": st.one_of(st.just(math.nan), st.floats(-360.0, 360.0)),
}, optional={
    "length_rate_m_s": st.floats(-2.0, 2.0),
    "length_law": st.sampled_from(["rate", "exponential"]),
    "length_min_m": st.floats(200.0, 999.0),
    "initial_phi_deg": st.floats(-10.0, 10.0),
    "orbit_model": st.sampled_from(["ecliptic", "inclined"]),
    "inclination_deg": st.floats(0.0, 98.0),
    "shadow_model": st.sampled_from(["cylindrical", "conical"]),
    "corotating_atmosphere": st.booleans(),
    "rho_night_kg_m3": st.floats(1e-10, 1.5e-9),
})


def runnable(values: dict) -> Simulation | None:
    """The run of ``values``, or None for a schema-valid set the physics refuses (C_i >= 3, a spun-up retrieval)."""
    try:
        sim = Simulation(values)
        sim.run()
    except TetherSimError:
        return None
    return sim


@settings(max_examples=40)
@given(PARAMETERS)
def test_announced_steps_equal_the_library_run_for_random_parameters(values):
    sim = runnable(values)
    if sim is None:
        return
    check_grid(sim)
    assert Schedule.of_run(sim.params).edges.tolist() == sim.schedule.edges.tolist()


@pytest.mark.slow  # heavy for `make test-fast`'s inner loop; `make test` runs it
@settings(max_examples=6)  # each example steps a whole run through the Stepper, one Python call per step
@given(PARAMETERS)
def test_the_stepper_peeks_the_schedule(values):
    """Stepper.peek walks the grid in order; its end is the run's end."""
    sim = runnable({**values, "orbits": min(values["orbits"], 0.3)})
    if sim is None:
        return
    stp, sched = sim.stepper(), sim.schedule
    k = 0
    while not stp.done:
        assert stp.peek() == sched.interval(k)
        stp.advance(sim.model.step_density(*stp.peek()))
        k += 1
    assert k == sched.n_steps or stp.slack is not None


def test_the_paper_grid_is_the_kernels_rule():
    """Schedule.paper's edges are the arcs the compiled kernels find one after another (arc_steps)."""
    sim = Simulation.from_scenario("paper_fig4")
    psi, edges, counts = sim.psi_start, [sim.psi_start], []
    while psi < sim.psi_end - SNAP:
        psi, n = arc_steps(psi, sim.psi_end, sim.psi1, sim.step_rad)
        edges.append(psi)
        counts.append(n)
    assert sim.schedule.edges.tolist() == edges and sim.schedule.counts == counts
    assert next_switch(sim.psi_start, sim.psi1) == sim.schedule.edges[1]


def test_steps_in_cuts_an_arc_into_equal_steps_no_longer_than_the_step():
    h = math.radians(2.0)
    assert steps_in(10 * h, h) == 10 and steps_in(10 * h * (1 + 1e-9), h) == 11 and steps_in(1e-15, h) == 1


def test_interval_snap_and_steps_to():
    s = Schedule([0.0, 1.0, 2.5], math.radians(30.0))
    assert s.counts == [2, 3] and s.n_steps == 5
    assert [s.interval(k) for k in range(5)] == [(0.0, 0.5), (0.5, 1.0), (1.0, 1.5), (1.5, 2.0), (2.0, 2.5)]
    assert s.interval(1) == (0.5, 1.0)  # out of order: found again
    assert s.snap(1.5 + 3e-10) == 1.5 and s.snap(1.5 + 1e-6) == 1.5 + 1e-6 and s.snap(2.5 - 1e-12) == 2.5
    assert s.steps_to(1.5, 2.5) == 2 and s.steps_to(0.0, 1.0) == 2
    assert s.steps_to(0.0, 2.0) == 4  # not an edge: ~(target - psi) / step
    assert Schedule([0.3], 0.1).n_steps == 0 and Schedule([0.3], 0.1).snap(0.3) == 0.3


def test_the_control_law_and_the_controller_session_use_the_run_schedule():
    """The law reads psi_start, omega and the grid from the configuration, with the simulator's numbers."""
    from tether_sim.protocol.controller import ControllerSession

    cfg = RunConfig.from_mapping(load_scenario("retrieve_160km", {"controller": "rupp"}))
    sim = Simulation(cfg)
    law = make_controller("rupp", cfg)
    assert law is not None
    assert law.grid.edges.tolist() == sim.schedule.edges.tolist() and law.psi_start == sim.psi_start
    session = ControllerSession(cfg)
    assert (session.psi_start, session.omega) == (sim.psi_start, sim.config.omega_rad_s)
    pa, pb = sim.schedule.intervals()
    k = 200
    t = (pb[k] - sim.psi_start) / sim.config.omega_rad_s
    assert law.snap_psi(sim.psi_start + round(t * 1e9) * 1e-9 * sim.config.omega_rad_s) == pb[k]
