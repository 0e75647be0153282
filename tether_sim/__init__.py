"""tether_sim: libration of a tethered subsatellite driven by the day/night atmospheric density.

The library in five lines: a packaged scenario, one run, its first crossing of the local horizontal
(the paper's ninth orbit), the step schedule it ran on, and a batch of runs at once.

>>> from tether_sim import RunConfig, Simulation, load_scenario, simulate_batch
>>> sim = Simulation.from_scenario("paper_fig4")
>>> result = sim.run()
>>> round(result.first_crossing.orbit, 4), result.psi.size == sim.schedule.n_steps + 1
(8.5806, True)
>>> cfg = RunConfig.from_mapping(load_scenario("paper_fig4", {"orbits": 2.0}))
>>> Simulation(cfg).schedule.n_steps
362
>>> import numpy as np
>>> batch = simulate_batch(np.array([sim.psi1]), np.array([sim.c_day]), np.array([sim.c_night]), 12.0,
...                        sim.step_rad)
>>> bool(abs(batch.first_crossing_orbit[0] - result.first_crossing.orbit) < 1e-9)
True

Layers, lowest first: :mod:`tether_sim.config` (the parameter schema, the typed
:class:`RunConfig`, parameter files), :mod:`tether_sim.core` (physics, density,
orbit, the :class:`Schedule`, the integrators, :class:`Simulation`), then
:mod:`tether_sim.control` and :mod:`tether_sim.studies`, then
:mod:`tether_sim.protocol` (the ROS-free logic of every node), :mod:`tether_sim.bag`
and :mod:`tether_sim.plots`, and on top :mod:`tether_sim.cli` and the ROS 2 nodes
of :mod:`tether_sim.nodes`.  Nothing here imports ROS; the names below are loaded
on first use, so ``import tether_sim`` alone costs nothing (a node that needs only
the density model never loads the compiled kernels).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_PUBLIC = {
    "Simulation": "tether_sim.core.simulation",
    "SimResult": "tether_sim.core.results",
    "Stepper": "tether_sim.core.stepper",
    "State": "tether_sim.core.results",
    "Crossing": "tether_sim.core.results",
    "SlackEvent": "tether_sim.core.results",
    "BatchResult": "tether_sim.core.results",
    "simulate_batch": "tether_sim.core.batch",
    "IntegrationError": "tether_sim.core.results",
    "Schedule": "tether_sim.core.schedule",
    "RunConfig": "tether_sim.config.run_config",
    "PARAMS": "tether_sim.config.schema",
    "load_scenario": "tether_sim.config.scenario",
    "list_scenarios": "tether_sim.config.scenario",
    "make_controller": "tether_sim.control",
    "TetherSimError": "tether_sim.errors",
    "ParameterError": "tether_sim.errors",
}

__all__ = ["__version__", "Simulation", "SimResult", "Stepper", "State", "Crossing", "SlackEvent", "BatchResult",
           "simulate_batch", "IntegrationError", "Schedule", "RunConfig", "PARAMS", "load_scenario", "list_scenarios",
           "make_controller", "TetherSimError", "ParameterError"]

if TYPE_CHECKING:
    from tether_sim.config.run_config import RunConfig
    from tether_sim.config.scenario import list_scenarios, load_scenario
    from tether_sim.config.schema import PARAMS
    from tether_sim.control import make_controller
    from tether_sim.core.batch import simulate_batch
    from tether_sim.core.results import BatchResult, Crossing, IntegrationError, SimResult, SlackEvent, State
    from tether_sim.core.schedule import Schedule
    from tether_sim.core.simulation import Simulation
    from tether_sim.core.stepper import Stepper
    from tether_sim.errors import ParameterError, TetherSimError


def __getattr__(name: str) -> Any:
    """The public names, imported from their modules on first use (PEP 562)."""
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'tether_sim' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))
