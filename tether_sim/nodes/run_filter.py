"""The /tether/joint_states subscription of a consumer (monitor, controller) that follows one run, with a DDS
content filter on the run identity: :class:`RunSubscription`.

The :class:`~tether_sim.protocol.run.RunFilter` decides in Python which run a node follows; this keeps DDS in
step with it, so the samples of any other run are dropped by the middleware before they reach the
subscription's keep-last queue (a flood of foreign samples cannot push the run's own out of it) and cost the
executor nothing.  The filter is ``header.frame_id LIKE '<run_id>:%'`` for the run followed (bringup: its own
simulator, pinned before the run starts; alone: the run the node follows, from its first sample on) and
matches every sample (``'%'``) while nothing is followed or once the followed run has been silent for
``RunFilter.silence_s`` (then any run may be followed, as the RunFilter says).  The scenario's run id alone
does not narrow it: with Fast DDS, a change of the filter while a writer's reliable burst is in flight can
stall that writer's stream to this reader (the rest of the burst never arrives, the writer's acks never
complete; measured with bursts of 2173 samples at full speed: a change when the scenario arrived, in the
burst, stalled 1 to 3 of 8, a change at the first sample 1 of 16), and a replay at rate 0 publishes its
scenario inside the burst.  A middleware without content filters gets a plain subscription and the
RunFilter alone decides.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from typing import Any

from rclpy.node import Node

from tether_sim.nodes.stamps import steady_clock
from tether_sim.protocol.run import RunFilter

__all__ = ["RunSubscription", "FILTER", "filter_parameter", "filter_parameters", "publisher_gid"]

FILTER = "header.frame_id LIKE %0 OR header.frame_id = %1"
"""The content filter expression (DDS SQL): %0 the quoted LIKE pattern of the run, %1 '' where a sample
without a run id may still be the run's (nothing with a run id followed yet), else the pattern again."""
CHECK_PERIOD_S = 1.0
"""How often the filter is compared with the RunFilter (a silent run opens it again), s."""


def publisher_gid(info: Any) -> bytes:
    """The writer's GID of a take's message info (rclpy's ``MessageInfo``; b"" when the middleware gives none)."""
    gid = info.get("publisher_gid") if isinstance(info, dict) else None
    data = gid.get("data") if isinstance(gid, dict) else None
    return bytes(data) if data else b""


def filter_parameter(run_id: str | None) -> str:
    """The LIKE pattern (quoted) that matches the samples of every run of simulator ``run_id`` (None: all)."""
    if not run_id:
        return "'%'"
    return "'" + run_id.replace("%", "_") + ":%'"  # '%' in an id: '_' matches it (and any one character)


def filter_parameters(run_id: str | None, without_id: bool) -> list[str]:
    """The parameters of :data:`FILTER`: the runs of ``run_id`` (None: all), and samples without a run id when
    ``without_id``."""
    pattern = filter_parameter(run_id)
    return [pattern, "''" if without_id or run_id is None else pattern]


class RunSubscription:
    """``node``'s subscription to ``topic`` whose DDS content filter follows ``runs`` (see the module docstring).

    ``callback(msg, publisher)`` gets each sample with its writer's GID (:func:`publisher_gid`).  Call
    :meth:`update` after the RunFilter changed (a sample taken, a scenario accepted, a pin); a steady
    timer calls it too, so a followed run that falls silent opens the filter again.
    """

    def __init__(self, node: Node, msg_type: Any, topic: str, callback: Callable[[Any, bytes], None], profile: Any,
                 runs: RunFilter):
        self.node, self.runs = node, runs

        def take(msg: Any, info: Any) -> None:  # rclpy passes the message info to a two-argument callback
            callback(msg, publisher_gid(info))

        self.state: tuple[str | None, bool] = (None, True)
        """What the filter passes: (run_id, None: every sample; samples without a run id too)."""
        self.filtered = False
        """Whether DDS filters (False: a middleware without content filters; the RunFilter alone decides)."""
        self.subscription: Any = None
        with contextlib.suppress(Exception):  # a middleware without content filters: a plain subscription
            from rclpy.subscription_content_filter_options import ContentFilterOptions

            sub = node.create_subscription(msg_type, topic, take, profile, content_filter_options=(
                ContentFilterOptions(filter_expression=FILTER, expression_parameters=filter_parameters(None, True))))
            if sub.is_cft_enabled:
                self.subscription, self.filtered = sub, True
            else:
                node.destroy_subscription(sub)
        if self.subscription is None:
            self.subscription = node.create_subscription(msg_type, topic, take, profile)
        if self.filtered:
            node.create_timer(CHECK_PERIOD_S, self.update, clock=steady_clock())

    def wanted(self, now_s: float) -> tuple[str | None, bool]:
        """(the run_id the filter should pass now, None: every sample; whether samples without a run id pass)."""
        r = self.runs
        if r.pinned:  # samples without a run id are never the pinned run's
            return r.pinned, False
        if r.source:
            return (None, True) if now_s - r.last_seen_s > r.silence_s else (r.source, False)
        return None, True  # nothing with a run id followed yet: every sample (see the module docstring)

    def update(self) -> None:
        """Set the filter to what the RunFilter follows (nothing when it already is)."""
        if not self.filtered:
            return
        want = self.wanted(time.monotonic())
        if want == self.state or (want[0] is not None and ("'" in want[0] or "\\" in want[0])):
            return  # an id DDS SQL cannot quote: the RunFilter alone decides
        try:
            self.subscription.set_content_filter(FILTER, filter_parameters(*want))
        except Exception as exc:  # noqa: BLE001 -- keep the samples coming; the RunFilter still decides
            self.node.get_logger().warning(f"content filter on {self.subscription.topic_name} failed ({exc}): "
                                           "every sample is looked at", throttle_duration_sec=5.0)
            return
        self.state = want
        run_id = want[0]
        self.node.get_logger().info(f"{self.subscription.topic_name}: DDS passes "
                                    + (f"only the samples of run {run_id!r}" if run_id else "every run's samples")
                                    + (" and those without a run id" if run_id and want[1] else ""))
