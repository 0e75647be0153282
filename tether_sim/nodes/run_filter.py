"""The /tether/joint_states subscription of a consumer (monitor, controller) that follows one run, with a DDS
content filter on the run identity: :class:`RunSubscription`.

The :class:`~tether_sim.protocol.run.RunFilter` decides in Python which run a node follows; this keeps DDS in
step with it, so the samples of any other run are dropped by the middleware before they reach the
subscription's keep-last queue (a flood of foreign samples cannot push the run's own out of it) and cost the
executor nothing.  The filter is ``header.frame_id LIKE '<run_id>:%'`` for the run followed (bringup: its own
simulator, pinned; alone: the run the node follows, or before any sample the one the scenario names) and
matches every sample (``'%'``) while nothing is followed or once the followed run has been silent for
``RunFilter.silence_s`` (then any run may be followed, as the RunFilter says).  A middleware without content
filters gets a plain subscription and the RunFilter alone decides.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from typing import Any

from rclpy.node import Node

from tether_sim.nodes.stamps import steady_clock
from tether_sim.protocol.run import RunFilter

__all__ = ["RunSubscription", "FILTER", "filter_parameter", "publisher_gid"]

FILTER = "header.frame_id LIKE %0"
"""The content filter expression (DDS SQL); %0 is the quoted LIKE pattern."""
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


class RunSubscription:
    """``node``'s subscription to ``topic`` whose DDS content filter follows ``runs`` (see the module docstring).

    Call :meth:`update` after the RunFilter changed (a sample taken, a scenario accepted, a pin); a steady
    timer calls it too, so a followed run that falls silent opens the filter again.
    """

    def __init__(self, node: Node, msg_type: Any, topic: str, callback: Callable[..., None], profile: Any,
                 runs: RunFilter):
        self.node, self.runs = node, runs
        self.run_id: str | None = None
        """The run_id the filter passes (None: every sample)."""
        self.filtered = False
        """Whether DDS filters (False: a middleware without content filters; the RunFilter alone decides)."""
        self.subscription: Any = None
        with contextlib.suppress(Exception):  # a middleware without content filters: a plain subscription
            from rclpy.subscription_content_filter_options import ContentFilterOptions

            sub = node.create_subscription(msg_type, topic, callback, profile, content_filter_options=(
                ContentFilterOptions(filter_expression=FILTER, expression_parameters=[filter_parameter(None)])))
            if sub.is_cft_enabled:
                self.subscription, self.filtered = sub, True
            else:
                node.destroy_subscription(sub)
        if self.subscription is None:
            self.subscription = node.create_subscription(msg_type, topic, callback, profile)
        if self.filtered:
            node.create_timer(CHECK_PERIOD_S, self.update, clock=steady_clock())

    def wanted(self, now_s: float) -> str | None:
        """The run_id the filter should pass now (None: every sample)."""
        r = self.runs
        if r.pinned:
            return r.pinned
        if r.source:
            return None if now_s - r.last_seen_s > r.silence_s else r.source
        return r.expected or None

    def update(self) -> None:
        """Set the filter to what the RunFilter follows (nothing when it already is)."""
        if not self.filtered:
            return
        want = self.wanted(time.monotonic())
        if want == self.run_id or (want is not None and ("'" in want or "\\" in want)):
            return  # an id DDS SQL cannot quote: the RunFilter alone decides
        try:
            self.subscription.set_content_filter(FILTER, [filter_parameter(want)])
        except Exception as exc:  # noqa: BLE001 -- keep the samples coming; the RunFilter still decides
            self.node.get_logger().warning(f"content filter on {self.subscription.topic_name} failed ({exc}): "
                                           "every sample is looked at", throttle_duration_sec=5.0)
            return
        self.run_id = want
        self.node.get_logger().info(f"{self.subscription.topic_name}: DDS passes "
                                    + (f"only the samples of run {want!r}" if want else "every run's samples"))
