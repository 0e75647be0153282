"""The /tether/joint_states subscription of a consumer (monitor, controller) that follows one run, with a DDS
content filter on the run identity: :class:`RunSubscription`.

The :class:`~tether_sim.protocol.run.RunFilter` decides in Python which samples are the run's; the filter is
flood protection only: the samples of other runs are dropped by the middleware before they reach the
subscription's keep-last queue (a flood of foreign samples cannot push the run's own out of it) and cost the
executor nothing.  The filter is ``header.frame_id LIKE '<run_id>:%'`` for the run followed, or ``'%'`` (every
sample); when it is set and changed is :class:`~tether_sim.protocol.dds_filter.FilterPolicy`'s: pinned from the
subscription's creation in bringup (its own simulator's id is known before the node is made), open for a node
alone until a foreign sample has reached the RunFilter, then narrowed to the followed run, and open again once
that run has been silent ``RunFilter.silence_s``.  A run alone on its domain never changes the filter.

A change creates a second subscription with the new filter (set at its creation) and destroys the first once
the second's stream has joined it (:class:`~tether_sim.protocol.dds_filter.Handover`: each sample delivered
once, in its writer's order, by the writers' publication sequence numbers); the filter's parameters are never
changed in place.  With Fast DDS (rclpy kilted wheels, Fast DDS 3.2), a change in place of a subscription's
filter while a writer's reliable burst is in flight can stall that writer's stream to it: the rest of the
burst never arrives and the writer's acks never complete.  ``benchmarks/bench_run_filter.py`` counts it (a
fresh writer per burst of 2173 samples at full speed, one foreign sample after the first, the filter narrowed
in that burst and opened again after it; load average 9 to 13 on 2 cores): changed in place, 2 of 20 bursts
stalled (their writers' processes crashed at their end); by a second subscription, 0 of 20 (no sample twice
or out of order); never changed (no foreign sample), 0 of 20 and 0 of 24.  A standalone monitor beside 20
Fig. 4 runs of ``bringup --no-monitor`` (realtime_factor 0), each with a foreign writer from the run's first
sample on, narrowed the filter in each run (the change took 24 to 106 ms) and flagged all 4 crossings of
each.  A bare rclpy subscriber counted the same: changed in place at the run's first sample, 1 and 3 of 16
bursts stalled; when the scenario arrived in the burst, 1 to 3 of 8; never changed, 0 of 12.

While a change is under way (until the old subscription's stream reaches the new one's first sample, or the
old one has taken nothing for ``HANDOVER_QUIET_S`` and the new one has matched its writers), the old filter
still passes what it passed; the node logs the new filter once the old subscription is gone.  With a
middleware that gives no publication sequence numbers a change is made at once (the old subscription goes at
the first sample after it); one without content filters gets a plain subscription and the RunFilter alone
decides.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from rclpy.node import Node

from tether_sim.nodes.stamps import steady_clock
from tether_sim.protocol.dds_filter import FilterPolicy, Handover, Want, like_pattern
from tether_sim.protocol.run import RunFilter

__all__ = ["RunSubscription", "FILTER", "filter_parameter", "filter_parameters", "publisher_gid"]

FILTER = "header.frame_id LIKE %0 OR header.frame_id = %1"
"""The content filter expression (DDS SQL): %0 the quoted LIKE pattern of the run, %1 '' where a sample
without a run id may still be the run's (nothing with a run id followed yet), else the pattern again."""
CHECK_PERIOD_S = 1.0
"""How often the filter is compared with the policy (a silent run opens it again) and a handover checked, s."""


def publisher_gid(info: Any) -> bytes:
    """The writer's GID of a take's message info (rclpy's ``MessageInfo``; b"" when the middleware gives none)."""
    gid = info.get("publisher_gid") if isinstance(info, dict) else None
    data = gid.get("data") if isinstance(gid, dict) else None
    return bytes(data) if data else b""


def filter_parameter(run_id: str | None) -> str:
    """The LIKE pattern (quoted) that matches the samples of every run of simulator ``run_id`` (None: all)."""
    return "'" + like_pattern(run_id) + "'" if run_id else "'%'"


def filter_parameters(run_id: str | None, without_id: bool) -> list[str]:
    """The parameters of :data:`FILTER`: the runs of ``run_id`` (None: all), and samples without a run id when
    ``without_id``."""
    pattern = filter_parameter(run_id)
    return [pattern, "''" if without_id or run_id is None else pattern]


class RunSubscription:
    """``node``'s subscription to ``topic`` whose DDS content filter follows ``runs`` (see the module docstring).

    ``callback(msg, publisher)`` gets each sample with its writer's GID (:func:`publisher_gid`), once and in its
    writer's order, also while the filter changes.  :meth:`update` is called after each sample and by a steady
    timer; the nodes call it after the RunFilter changed otherwise (a scenario accepted, a pin).
    """

    def __init__(self, node: Node, msg_type: Any, topic: str, callback: Callable[[Any, bytes], None], profile: Any,
                 runs: RunFilter):
        self.node, self.msg_type, self.topic, self.profile, self.callback = node, msg_type, topic, profile, callback
        self.policy = FilterPolicy(runs)
        self.state: Want = self.policy.initial()
        """What the filter of :attr:`subscription` passes: (run_id, None: every sample; samples without a run
        id too)."""
        self.handover: Handover[tuple[Any, bytes]] | None = None
        self.old: Any = None
        """The subscription being replaced during a handover (None otherwise)."""
        self.changes = 0
        """How many times the filter changed (each a new subscription)."""
        self.filtered = False
        """Whether DDS filters (False: a middleware without content filters; the RunFilter alone decides)."""
        self.subscription: Any = None
        self.timer: Any = None
        self.refused: Want | None = None
        """A filter the middleware refused: not asked for again until another change is made."""
        try:
            self.subscription = self._create(self.state)
            self.filtered = bool(self.subscription.is_cft_enabled)
        except Exception:  # noqa: BLE001 -- a middleware without content filters: a plain subscription
            self.subscription = None
        if not self.filtered:
            if self.subscription is not None:
                node.destroy_subscription(self.subscription)
            self.state = (None, True)
            self.subscription = node.create_subscription(msg_type, topic, self._taker(self.generation), profile)
        else:
            self.timer = node.create_timer(CHECK_PERIOD_S, self.update, clock=steady_clock())
            if self.state[0] is not None:
                self._log()

    def destroy(self) -> None:
        """Destroy the subscriptions and the timer (the node goes on)."""
        for entity, destroy in ((self.timer, self.node.destroy_timer), (self.old, self.node.destroy_subscription),
                                (self.subscription, self.node.destroy_subscription)):
            if entity is not None:
                destroy(entity)
        self.timer = self.old = self.subscription = self.handover = None

    @property
    def runs(self) -> RunFilter:
        """The RunFilter followed."""
        return self.policy.runs

    @runs.setter
    def runs(self, runs: RunFilter) -> None:
        self.policy.runs = runs

    def _taker(self, generation: int) -> Callable[[Any, Any], None]:
        def take(msg: Any, info: Any) -> None:  # rclpy passes the message info to a two-argument callback
            self._take(msg, info, generation == self.generation)

        return take

    def _create_next(self, want: Want) -> Any:
        """The subscription of the next generation (its taker knows it by its number)."""
        self.changes += 1
        try:
            return self._create(want)
        except BaseException:
            self.changes -= 1
            raise

    def _create(self, want: Want) -> Any:
        from rclpy.subscription_content_filter_options import ContentFilterOptions

        return self.node.create_subscription(self.msg_type, self.topic, self._taker(self.changes), self.profile,
                                             content_filter_options=ContentFilterOptions(
                                                 filter_expression=FILTER,
                                                 expression_parameters=filter_parameters(*want)))

    @property
    def generation(self) -> int:
        """The number of :attr:`subscription` (0 the first, then +1 at each change of the filter)."""
        return self.changes

    def _take(self, msg: Any, info: Any, new: bool) -> None:
        """A sample taken by the current subscription (``new``) or by the one it replaces."""
        gid = publisher_gid(info)
        h = self.handover
        if h is None:
            items = [(msg, gid)]
        else:
            seq = info.get("publication_sequence_number") if isinstance(info, dict) else None
            if not isinstance(seq, int) or seq <= 0:  # no sequence numbers: the new subscription alone, at once
                items = h.finish() + ([(msg, gid)] if new else [])
            elif new:
                items = h.from_new(gid, seq, str(msg.header.frame_id), (msg, gid))
            else:
                items = h.from_old(gid, seq, (msg, gid), time.monotonic())
        for m, g in items:
            self.callback(m, g)
        self.update()

    def _end_handover(self) -> None:
        h = self.handover
        if h is None:
            return
        for m, g in h.done(time.monotonic(), lambda: (self.subscription.get_publisher_count()
                                                       >= self.old.get_publisher_count())):
            self.callback(m, g)
        if h.finished:
            self.node.destroy_subscription(self.old)
            self.old, self.handover = None, None
            self._log()  # only now does DDS pass only what the new filter passes

    def update(self) -> None:
        """End a handover whose streams joined; start one when the policy wants another filter."""
        if not self.filtered:
            return
        self._end_handover()
        if self.handover is not None:
            return  # one change at a time: the next sample or tick tries again
        want = self.policy.wanted(time.monotonic())
        if want in (self.state, self.refused) or (want[0] is not None and ("'" in want[0] or "\\" in want[0])):
            return  # an id DDS SQL cannot quote: the RunFilter alone decides
        try:
            new = self._create_next(want)
        except Exception as exc:  # noqa: BLE001 -- keep the samples coming; the RunFilter still decides
            self.refused = want  # not tried again for every sample
            self.node.get_logger().warning(f"content filter on {self.topic} failed ({exc}): the filter stays")
            return
        self.handover = Handover(self.state, time.monotonic())
        self.old, self.subscription, self.state, self.refused = self.subscription, new, want, None

    def _log(self) -> None:
        run_id, without_id = self.state
        self.node.get_logger().info(f"{self.topic}: DDS passes "
                                    + (f"only the samples of run {run_id!r}" if run_id else "every run's samples")
                                    + (" and those without a run id" if run_id and without_id else ""))
