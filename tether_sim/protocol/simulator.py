"""The simulator node's protocol as a ROS-free state machine (injected clock): start gate, density source,
request identity, pause / resume / reset, timeouts, pacing and the reel-rate command lockstep.

The node (:mod:`tether_sim.nodes.simulator`) is wiring: it feeds events in
(``graph``, ``on_density``, ``on_command``, ``pause`` ...) and carries out the
actions :meth:`Lockstep.poll` returns, one at a time, until ``poll`` says ``wait``.
Every decision lives here and is tested in milliseconds (``test/test_protocol_simulator.py``).

Rules (docs/nodes.md, "Lockstep with the density source", says the same):

* **Start gate** (nobody misses the start): the first step waits until
  ``start_wait_s`` has passed since the node came up *and* no subscription has
  matched in the last :data:`QUIET_S` *and* at least ``wait_for_subscribers``
  subscriptions are matched on the state topics; never longer than
  ``start_timeout_s`` (then a warning, and the run starts).  Then the source is
  chosen (``prepare``) and :data:`QUIET_S` later the initial sample goes out.
* **Density source** ``auto``: external when a source is on the graph once the gate
  opens, otherwise the internal model (the core's ``DensityModel.step_density``,
  the same rule, so the run is bit-identical); an external source that appears
  later takes over at the next step.  An external source that vanishes with a
  request open: warn after ``density_timeout_s`` and hold (a run never switches from an
  external source to the internal one on its own, and never steps with a stale
  density); set ``density_source`` to ``internal`` to go on.  ``internal``: never
  asks; ``external``: always asks, holds while nobody answers.
* **Request identity**: a reply drives a step only when it carries this
  simulator's run id and the number of the open request; anything else is
  refused with the reason.
* **Pacing**: with ``realtime_factor`` f > 0 a step ending at sim time t is
  published at wall time anchor + (t - t_anchor) / f; a step that is late by more
  than :data:`LATE_S` re-anchors (no catch-up burst that would overflow a
  shallow subscriber).  f = 0: as fast as possible.
* **Reel-rate command** (``reel_rate_source="command"``): each step also waits for the command
  whose stamp is that of the last published sample.  After ``command_timeout_s`` without
  one: warn, and step with the safe command 0 m/s (hold the length) until the
  controller answers again.  Commands that are not finite or beyond
  ``max_reel_rate_m_s`` are refused with the reason.

The settings are those of :class:`LockstepConfig` (the simulator's schema parameters of the same
names); :meth:`Lockstep.configure` applies a new set at once, except ``reel_rate_source`` and
``max_reel_rate_m_s``, which hold for a whole run and apply at the next reset.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from tether_sim.config.schema import json_safe
from tether_sim.core.simulation import Simulation

__all__ = ["Lockstep", "LockstepConfig", "Action", "ActionKind", "Request", "scenario_document", "QUIET_S", "LATE_S",
           "RESEND_S", "SOURCES", "REEL_SOURCES"]

QUIET_S = 0.25
"""Start gate: no new subscription matched for this long, s."""
LATE_S = 0.25
"""A paced step later than this re-anchors the pacing, s."""
RESEND_S = 0.25
"""Re-send period of an unanswered density request, s."""
SOURCES = ("auto", "internal", "external")
REEL_SOURCES = ("schema", "command")
SAFE_REEL_RATE_M_S = 0.0
"""The command used while the controller is silent: hold the length."""


@dataclass(frozen=True)
class Request:
    """One density request: Psi at the start and end of the step (rad), its sim times (s), its number."""

    number: int
    psi_a: float
    psi_b: float
    time_a_s: float
    time_b_s: float


class ActionKind(enum.Enum):
    """What the node does next (the ``kind`` of an :class:`Action`)."""

    WAIT = "wait"
    """Nothing until ``wake_at`` (or an event)."""
    PREPARE = "prepare"
    """The gate opened and the source is chosen: create the internal source's writers when ``internal``."""
    START = "start"
    """:data:`QUIET_S` after PREPARE: log ``text``, publish the initial sample."""
    RESET = "reset"
    """Back to the start of the run."""
    REQUEST = "request"
    """Open ``request``: publish it, or answer it internally when ``internal``."""
    RESEND = "resend"
    """Publish the open ``request`` again."""
    STEP = "step"
    """Integrate with ``rho`` and ``command``, then publish."""
    LOG = "log"
    """Log ``text`` at ``level``."""


@dataclass(frozen=True)
class LockstepConfig:
    """The settings of one simulator's lockstep, named as the simulator's schema parameters."""

    density_source: str = "auto"
    density_timeout_s: float = 2.0
    command_timeout_s: float | None = None
    """The wait for a reel-rate command (None: ``density_timeout_s``); the node's is longer, since a law may
    think (the robust law's periodic schedule takes ~1 s to solve when the densities change)."""
    realtime_factor: float = 0.0
    start_wait_s: float = 3.5
    start_timeout_s: float = 10.0
    wait_for_subscribers: int = 0
    reel_rate_source: str = "schema"
    max_reel_rate_m_s: float = math.inf
    """The largest |dl/dt| command accepted (the node's: ``controller_max_reel_rate_m_s``)."""

    def __post_init__(self) -> None:
        if self.density_source not in SOURCES:
            raise ValueError(f"density_source must be one of {SOURCES}, got {self.density_source!r}")
        if self.reel_rate_source not in REEL_SOURCES:
            raise ValueError(f"reel_rate_source must be one of {REEL_SOURCES}, got {self.reel_rate_source!r}")

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> LockstepConfig:
        """From the simulator's (validated) schema values."""
        names = {f.name for f in dataclasses.fields(cls)} - {"max_reel_rate_m_s"}
        return cls(**{k: values[k] for k in names}, max_reel_rate_m_s=float(values["controller_max_reel_rate_m_s"]))

    @property
    def command_wait_s(self) -> float:
        """How long to wait for the controller's command: command_timeout_s, else density_timeout_s."""
        return self.density_timeout_s if self.command_timeout_s is None else self.command_timeout_s


@dataclass(frozen=True)
class Action:
    """What the node does next (see :class:`ActionKind` for what each kind carries)."""

    kind: ActionKind
    request: Request | None = None
    rho: float = math.nan
    command: float | None = None
    internal: bool = False
    wake_at: float | None = None
    level: str = "info"
    text: str = ""


WAIT = Action(ActionKind.WAIT)


class Lockstep:
    """Protocol state of one simulator (see the module docstring)."""

    def __init__(self, run_id: str, now: float, config: LockstepConfig | None = None, *, running: bool = True):
        self.run_id = run_id
        self.config = config if config is not None else LockstepConfig()
        self.running = running
        # per run (a change applies at the next reset): the reel-rate source and the command limit
        self.reel = self.config.reel_rate_source
        self.max_reel_rate_m_s = self.config.max_reel_rate_m_s
        self._t0 = now
        self._prepared: float | None = None
        self.started = False
        self.done = False
        self.reset_pending = False
        self.source: str | None = None  # "internal" / "external" once chosen
        self.external_sources = 0
        self.subscribers = 0
        self._last_match = now
        self._number = 0
        self.open: Request | None = None
        self._rho: float | None = None
        self._open_since = self._last_send = self._last_warn = now
        self._warned = False
        self._logs: list[Action] = []
        self._anchor_wall = now
        self._anchor_sim = 0.0
        # reel command lockstep
        self._awaiting: int | None = None  # stamp (ns) of the last published sample
        self._cmd: float | None = None  # the command answering it
        self._cmd_since = now
        self.controller_lost = False

    # --- events in ----------------------------------------------------------------------------------------------
    def graph(self, now: float, external_sources: int, subscribers: int) -> None:
        """What the graph shows: density sources other than this node, matched subscriptions on the state topics."""
        if subscribers > self.subscribers:
            self._last_match = now
        self.subscribers, self.external_sources = subscribers, external_sources

    def pause(self) -> None:
        """Stop stepping until :meth:`resume`."""
        self.running = False

    def resume(self, now: float, sim_time_s: float) -> bool:
        """Go on; returns whether it was running already."""
        was, self.running = self.running, True
        if not was:
            self.anchor(now, sim_time_s)
        return was

    def reset(self) -> None:
        """Back to the start at the next poll; the open request is dropped (its reply will not match)."""
        self.reset_pending = True

    def reset_applied(self, now: float, done: bool) -> None:
        """The run was reset at wall time ``now``: clear the pending request and command, pace from sim time 0."""
        self.reset_pending = False
        self.reel, self.max_reel_rate_m_s = self.config.reel_rate_source, self.config.max_reel_rate_m_s
        self.open, self._rho = None, None
        self.done = done
        self._awaiting, self._cmd, self.controller_lost = None, None, False
        self.anchor(now, 0.0)

    def configure(self, config: LockstepConfig, now: float, sim_time_s: float) -> None:
        """New settings at run time: all at once, ``reel_rate_source`` and ``max_reel_rate_m_s`` at the next reset.

        A new ``realtime_factor`` restarts the pacing from this state; a new ``density_source`` drops an
        unanswered request (it is asked again).
        """
        old, self.config = self.config, config
        if config.realtime_factor != old.realtime_factor:
            self.anchor(now, sim_time_s)
        if config.density_source != old.density_source:
            self._source_changed()

    def set_source(self, mode: str) -> None:
        """Change ``density_source`` at run time; an unanswered request is dropped and asked again."""
        self.config = dataclasses.replace(self.config, density_source=mode)
        self._source_changed()

    def _source_changed(self) -> None:
        if self.started:
            new = self._choose()
            if new != self.source:
                self._log("info", f"density source now {self._name(new)}")
                self.source = new
                if new == "internal":
                    self._logs.append(Action(ActionKind.PREPARE, internal=True))
                if self.open is not None and self._rho is None:
                    self.open = None
                    self._warned = False

    def anchor(self, now: float, sim_time_s: float) -> None:
        """Restart the pacing from this state (start, resume, a factor change, after a hold)."""
        self._anchor_wall, self._anchor_sim = now, sim_time_s

    def on_density(self, run_id: str, number: int, rho: float) -> str | None:
        """A density reply; None when it is the open request's (it then drives the step), else why not
        ("" for a late reply to an earlier request of this simulator: ignore it silently)."""
        if run_id != self.run_id:
            return f"reply for requester {run_id!r}, not this simulator ({self.run_id!r})"
        if self.open is None or number != self.open.number or self._rho is not None:
            if self.open is not None and number < self.open.number:
                return ""  # a late reply to a request already answered or dropped: silently ignored
            return f"reply to request {number}, which is not the open request"
        if not (math.isfinite(rho) and rho >= 0.0):
            return f"density {rho!r} kg/m^3: need a finite value >= 0"
        self._rho = rho
        return None

    def answer_internally(self, number: int, rho: float) -> None:
        """The internal model's answer to the open request (same checks as a reply)."""
        reason = self.on_density(self.run_id, number, rho)
        if reason is not None:
            raise ValueError(reason or "no request open")

    def published(self, stamp_ns: int, now: float) -> None:
        """A sample went out with this stamp (the reel-rate command answers it)."""
        self._awaiting, self._cmd, self._cmd_since = stamp_ns, None, now

    def on_command(self, stamp_ns: int, rate: float, now: float) -> str | None:
        """A reel-rate command; None when accepted for the next step, else why not."""
        if self.reel != "command":
            return "reel_rate_source is schema: commands are not used"
        if not math.isfinite(rate):
            return f"reel rate {rate!r} m/s is not finite"
        if abs(rate) > self.max_reel_rate_m_s:
            return f"reel rate {rate!r} m/s beyond the limit +-{self.max_reel_rate_m_s:g} m/s"
        if self._awaiting is None or stamp_ns != self._awaiting:
            return f"command for stamp {stamp_ns} ns, not the last published sample ({self._awaiting} ns)"
        if self._cmd is not None:
            return f"a command for stamp {stamp_ns} ns was already taken"
        self._cmd = rate
        if self.controller_lost:
            self.controller_lost = False
            self._log("info", "reel-rate commands are back: lockstep with the controller again")
            self.anchor(now, self._anchor_sim)
        return None

    # --- the decision --------------------------------------------------------------------------------------------
    def poll(self, now: float, sim_time_s: float, next_step: Callable[[], tuple[float, float, float, float]]
             ) -> Action:
        """The next action.  ``next_step()`` gives (psi_a, psi_b, t_a, t_b) of the next step."""
        if self._logs:
            return self._logs.pop(0)
        if self.reset_pending:
            return Action(ActionKind.RESET)
        if not self.started:
            return self._start_up(now, sim_time_s)
        if self.open is None:
            if not self.running or self.done:
                return WAIT  # paused: no new step (a step already asked for completes first)
            return self._open_step(now, next_step)
        if self._rho is None:
            return self._waiting_density(now)
        return self._step(now)

    def _start_up(self, now: float, sim_time_s: float) -> Action:
        """Before the first step: wait at the gate, prepare the density source, let it settle, start."""
        if self._prepared is None:
            if not self._gate(now):
                return Action(ActionKind.WAIT, wake_at=now + 0.05)
            self._prepared = now
            self.source = self._choose()
            return Action(ActionKind.PREPARE, internal=self.source == "internal")
        if now - self._prepared < QUIET_S:  # the internal source's new writers get matched too
            return Action(ActionKind.WAIT, wake_at=self._prepared + QUIET_S)
        self.started = True
        self.anchor(now, sim_time_s)
        mode = self.config.density_source
        why = ("a source is on the graph" if self.source == "external" and mode == "auto" else
               f"density_source {mode}" if mode != "auto" else "no external source on the graph")
        return Action(ActionKind.START, text=f"density source: {self._name(self.source)} ({why}); start-up wait "
                                             f"{now - self._t0:.2f} s, {self.subscribers} subscriptions matched")

    def _open_step(self, now: float, next_step: Callable[[], tuple[float, float, float, float]]) -> Action:
        """Open the next step's density request (switching to a source that appeared)."""
        new = self._choose()
        if new != self.source:
            self._log("info", f"density source now {self._name(new)} (a source appeared)")
            self.source = new
        psi_a, psi_b, t_a, t_b = next_step()
        self._number += 1
        self.open = Request(self._number, psi_a, psi_b, t_a, t_b)
        self._rho = None
        self._open_since = self._last_send = now
        return Action(ActionKind.REQUEST, request=self.open, internal=self.source == "internal")

    def _command_wait(self, now: float) -> Action | None:
        """A wait for the controller's command (or the warning that it is lost), None when none is due."""
        if self._cmd is None and self._awaiting is not None and not self.controller_lost:
            waited = now - self._cmd_since
            if waited < self.config.command_wait_s:
                return Action(ActionKind.WAIT, wake_at=self._cmd_since + self.config.command_wait_s)
            self.controller_lost = True
            return Action(ActionKind.LOG, level="warning", text=(
                f"no reel-rate command answering the sample at t = {self._awaiting * 1e-9:.3f} s for "
                f"{waited:.1f} s: stepping with the safe reel rate {SAFE_REEL_RATE_M_S:g} m/s "
                "(length held) until the controller answers"))
        return None

    def _step(self, now: float) -> Action:
        """The open step with its density and reel command, once the command is in and the pace allows."""
        assert self.open is not None and self._rho is not None
        command = None
        if self.reel == "command":
            wait = self._command_wait(now)
            if wait is not None:
                return wait
            command = self._cmd if self._cmd is not None else (
                SAFE_REEL_RATE_M_S if (self.controller_lost or self._awaiting is not None) else None)
        if self.config.realtime_factor > 0.0:
            due = self._anchor_wall + (self.open.time_b_s - self._anchor_sim) / self.config.realtime_factor
            if due > now + 1e-4:
                return Action(ActionKind.WAIT, wake_at=due)
            if now - due > LATE_S:
                self.anchor(now, self.open.time_b_s)
        act = Action(ActionKind.STEP, request=self.open, rho=self._rho, command=command)
        self.open, self._rho = None, None
        return act

    def stepped(self, done: bool) -> None:
        """The node integrated the step of the last ``step`` action."""
        self.done = done

    # --- helpers -------------------------------------------------------------------------------------------------
    def _gate(self, now: float) -> bool:
        waited = now - self._t0
        if waited >= self.config.start_timeout_s:
            if self.subscribers < self.config.wait_for_subscribers:
                self._log("warning", f"starting after {waited:.1f} s with {self.subscribers} of "
                                     f"{self.config.wait_for_subscribers} subscriptions (start_timeout_s)")
            return True
        return (waited >= self.config.start_wait_s and now - self._last_match >= QUIET_S
                and self.subscribers >= self.config.wait_for_subscribers)

    def _choose(self) -> str:
        if self.config.density_source == "auto":
            if self.source == "external":
                return "external"  # never back to internal on its own (see the module docstring)
            return "external" if self.external_sources > 0 else "internal"
        return self.config.density_source

    @staticmethod
    def _name(source: str | None) -> str:
        return {"internal": "internal model (DensityModel.step_density, as the library)",
                "external": "external, lockstep on /atmosphere/density_request"}.get(source or "", str(source))

    def _waiting_density(self, now: float) -> Action:
        assert self.open is not None
        if now - self._last_send >= RESEND_S:
            self._last_send = now
            return Action(ActionKind.RESEND, request=self.open)
        waited = now - self._open_since
        timeout = self.config.density_timeout_s
        if waited >= timeout and now - self._last_warn >= timeout:
            self._last_warn = now
            self._warned = True
            hint = ("; set density_source to internal to go on with the internal model"
                    if self.config.density_source != "internal" else "")
            return Action(ActionKind.LOG, level="warning", text=(
                f"no density for step at Psi = {self.open.psi_a:.6f} rad (request {self.open.number}) for "
                f"{waited:.1f} s: holding until a density source answers ({self.external_sources} sources){hint}"))
        return Action(ActionKind.WAIT, wake_at=min(self._last_send + RESEND_S, self._open_since + timeout)
                      if not self._warned else self._last_send + RESEND_S)

    def note_answered(self, now: float) -> None:
        """A reply arrived after a warning: log the return and re-anchor the pacing."""
        if self._warned:
            self._warned = False
            self._log("info", f"density source is back after {now - self._open_since:.1f} s")
            if self.open is not None:
                self.anchor(now, self.open.time_a_s)

    def _log(self, level: str, text: str) -> None:
        self._logs.append(Action(ActionKind.LOG, level=level, text=text))


def scenario_document(sim: Simulation, values: Mapping[str, Any], run: int, run_id: str) -> dict[str, Any]:
    """The JSON document of ``/tether/scenario`` for run ``run`` of ``sim`` (``steps``: its schedule's steps)."""
    return {"run": run, "run_id": run_id, "parameters": json_safe(values), "derived": json_safe(sim.summary()),
            "psi_start_rad": sim.psi_start, "psi_end_rad": sim.psi_end, "theta_start_rad": sim.theta_start,
            "theta_rate_start_rad_s": sim.theta_prime_start * sim.config.omega_rad_s,
            "steps": sim.schedule.n_steps, "frame_id": "lvlh"}
