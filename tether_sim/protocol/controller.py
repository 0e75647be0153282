"""The controller node's protocol state, ROS-free: one answer per stamped state sample.

The node receives /tether/joint_states samples (names, position, velocity,
stamp in integer nanoseconds of sim time) and answers each with one reel-rate
command carrying the sample's stamp.  This class does everything but the
messaging, so it is tested without ROS:

* Psi of a sample from its stamp: Psi = Psi_start + omega t (the simulator
  stamps t = (Psi - Psi_start) / omega; the 1 ns stamp resolution is 6e-13 rad);
* the law sees every sample of the run it follows once, in order: the run is the
  run id in ``header.frame_id`` (:mod:`tether_sim.protocol.run`); a sample of
  another run (a second simulator, a replayed bag, a hostile publisher) gets no
  command, a new run of the followed simulator (a reset) starts the law over;
  within the run a repeated stamp (a re-sent sample) gets the command already
  given, and a stamp earlier than the last one gets no command (for a stream
  without run ids an earlier stamp means a reset, as it cannot be told apart);
* a sample that cannot be used (joint missing, NaN/inf, zero or negative length)
  gets no command, and the reason is returned for a (throttled) warning.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from tether_sim.config.run_config import RunConfig
from tether_sim.control import make_controller
from tether_sim.control.laws import ControlLaw, LawInput
from tether_sim.control.sensing import SensedLaw
from tether_sim.errors import ParameterError
from tether_sim.protocol.run import FOREIGN, NEW, RunFilter

__all__ = ["ControllerSession", "Answer"]

THETA, PHI, LENGTH = "in_plane_libration", "out_of_plane_libration", "tether_length"



@dataclass(frozen=True)
class Answer:
    """The controller's answer to one sample: a command to publish, or why there is none."""
    command_m_s: float | None
    """The reel rate to publish (None: nothing, see ``problem``)."""
    problem: str = ""
    repeated: bool = False
    reset: bool = False


class ControllerSession:
    """Turns stamped samples into reel-rate commands with the law named by ``params['controller']``."""

    def __init__(self, params: RunConfig | Mapping[str, Any]):
        p = RunConfig.from_mapping(params)
        law = make_controller(p.controller, p)
        if law is None:
            raise ParameterError("controller", "the controller node needs a law: rupp or robust (none = no node)")
        self.params = p
        # sensing: realistic puts the sensor model and the estimator in front of the law (control/sensing.py)
        self.law: ControlLaw | SensedLaw = law
        self.psi_start = law.psi_start
        self.omega = float(law.omega)
        self.last_stamp_ns: int | None = None
        self.last_command: float | None = None
        self.answered = 0
        self.runs = RunFilter(strict=True)
        """The run followed (bringup pins it to its own simulator)."""

    def answer(self, stamp_ns: int, names: Sequence[str], position: Sequence[float],
               velocity: Sequence[float], run: str = "", now_s: float = 0.0, publisher: bytes = b"") -> Answer:
        """The command for the sample stamped ``stamp_ns`` (sim time, ns) of run ``run`` (its frame_id), taken at
        wall time ``now_s`` from writer ``publisher`` (its GID)."""
        verdict, why = self.runs.classify(run, now_s, publisher)
        if verdict == FOREIGN:
            return Answer(None, f"{why}: ignored")
        if stamp_ns < 0:
            return Answer(None, f"joint_states sample stamped {stamp_ns} ns < 0: ignored")
        try:
            it, il = list(names).index(THETA), list(names).index(LENGTH)
        except ValueError:
            return Answer(None, f"joint_states sample without joints {THETA!r} and {LENGTH!r}: ignored")
        if len(position) <= max(it, il) or len(velocity) <= max(it, il):
            return Answer(None, "joint_states sample with fewer positions/velocities than names: ignored")
        theta, rate, length, lrate = (float(position[it]), float(velocity[it]), float(position[il]),
                                      float(velocity[il]))
        if not all(math.isfinite(x) for x in (theta, rate, length, lrate)) or length <= 0.0:
            return Answer(None, f"joint_states sample with a non-finite value or length <= 0 "
                                f"(theta={theta!r}, l={length!r}): ignored")
        reset = False
        if verdict == NEW and self.last_stamp_ns is not None:  # a reset of the followed simulator
            self.law.reset()
            reset = True
        elif self.last_stamp_ns is not None:
            if stamp_ns == self.last_stamp_ns and self.last_command is not None:
                return Answer(self.last_command, repeated=True)
            if stamp_ns < self.last_stamp_ns:
                if self.runs.source != "":
                    return Answer(None, f"joint_states sample stamped {stamp_ns} ns, before the run's last one "
                                        f"({self.last_stamp_ns} ns): ignored")
                self.law.reset()  # a stream without run ids: the simulator started over
                reset = True
        t = stamp_ns * 1e-9
        st = LawInput(self.law.snap_psi(self.psi_start + t * self.omega), t, theta, rate, length, lrate)
        u = float(self.law(st))
        self.last_stamp_ns, self.last_command = stamp_ns, u
        self.runs.follow(run, now_s, publisher)
        self.answered += 1
        return Answer(u, reset=reset)
