"""DDS content filter of a consumer's /tether/joint_states (not a test): how often a change of the filter while a
writer's reliable burst is in flight stalls that writer's stream (``nodes/run_filter.py``).

::

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=62 .venv/bin/python benchmarks/bench_run_filter.py \\
        [--bursts 20] [--samples 2173] [--modes open,handover,set]

A ``RunSubscription`` (with its RunFilter, silence 0.5 s) in this process; a child process makes one fresh
writer per burst and publishes ``--samples`` samples of a new run at full speed (the Fig. 4 run at 0.5 deg has
2173), then waits for every ack.  Modes:

* ``open``: the run's samples only; the filter is never changed (the common case);
* ``handover``: one sample of another run after the run's first: the filter narrows to the run in the burst,
  by a second subscription and a handover (``RunSubscription``);
* ``set``: the same sample, the filter narrowed in place (``set_content_filter`` on the subscription).

Per mode: bursts stalled (not every sample delivered, or the writer's acks incomplete after 10 s), samples
delivered twice or out of order, foreign samples that reached the callback.  Aim: 0 stalled in every mode the
nodes use (open, handover).
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # benchmarks/, for _common
import _common  # noqa: E402

_common.loopback_only("bench_run_filter")

TOPIC = "/bench/joint_states"


def _load() -> str:
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


class _Burst:
    """What one burst of run ``bench#k`` delivered (``wanted`` samples)."""

    def __init__(self, k: int, wanted: int, got: dict[int, list[int]], child: subprocess.Popen[str]):
        self.k, self.wanted, self.got, self.child = k, wanted, got, child
        self.line = ""
        self.progress = (0, time.monotonic())

    def acked(self) -> bool:
        """The writer's line (``burst K acked True|False``) has come."""
        import select

        assert self.child.stdout is not None
        if not self.line and select.select([self.child.stdout], [], [], 0)[0]:
            self.line = self.child.stdout.readline().strip()
        if not self.line and self.child.poll() is not None:  # a stalled writer's process can crash at its end
            self.line = f"publisher died ({self.child.returncode})"
        return bool(self.line)

    def delivered(self) -> bool:
        """Every sample, or nothing more for 3 s (the rest of this process's queue taken)."""
        n = len(self.got.get(self.k, []))
        if n > self.progress[0]:
            self.progress = (n, time.monotonic())
        return n >= self.wanted or time.monotonic() - self.progress[1] > 3.0


def main() -> int:
    ap = _common.arg_parser(__doc__)
    ap.add_argument("--bursts", type=int, default=20)
    ap.add_argument("--samples", type=int, default=2173)
    ap.add_argument("--modes", default="open,handover,set")
    args = ap.parse_args()

    from sensor_msgs.msg import JointState

    from tether_sim.nodes import qos
    from tether_sim.nodes.run_filter import FILTER, RunSubscription, filter_parameters
    from tether_sim.protocol.dds_filter import OPEN
    from tether_sim.protocol.run import FOREIGN, RunFilter, split_run

    class SetInPlace(RunSubscription):
        """The filter changed in place, with set_content_filter (the comparison)."""

        def update(self) -> None:
            want = self.policy.wanted(time.monotonic())
            if want != self.state:
                self.subscription.set_content_filter(FILTER, filter_parameters(*want))
                self.state = want
                self.changes += 1

    class Consumer:
        """The run's samples a RunFilter follows, by burst: ``got[k]`` the stamps of run ``bench#k``."""

        def __init__(self) -> None:
            self.runs = RunFilter(silence_s=0.5)
            self.got: dict[int, list[int]] = {}
            self.foreign = 0

        def take(self, msg: JointState, publisher: bytes) -> None:
            now = time.monotonic()
            if self.runs.classify(msg.header.frame_id, now, publisher)[0] == FOREIGN:
                self.foreign += 1
                return
            self.runs.follow(msg.header.frame_id, now, publisher)
            k = int(split_run(msg.header.frame_id)[0].rpartition("#")[2])
            self.got.setdefault(k, []).append(msg.header.stamp.sec)

    print(f"load {_load()}", flush=True)
    def publisher() -> subprocess.Popen[str]:
        p = subprocess.Popen([sys.executable, str(Path(__file__).parent / "_run_filter_publisher.py"),
                              str(_common.REPO), TOPIC], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        assert p.stdout is not None and p.stdout.readline().strip() == "ready"
        return p

    child = publisher()
    ctx, node, executor = _common.open_node("bench_run_filter")

    def spin(cond: Callable[[], bool], timeout: float, what: str) -> None:
        _common.spin_until(executor, cond, timeout, what, prog="bench_run_filter", period=0.05)

    try:
        for mode in args.modes.split(","):
            c = Consumer()
            sub = (SetInPlace if mode == "set" else RunSubscription)(node, JointState, TOPIC, c.take,
                                                                      qos.STATE_QOS, c.runs)

            def ready(sub: RunSubscription = sub, runs: RunFilter = c.runs) -> bool:
                return (sub.state == OPEN and sub.handover is None
                        and time.monotonic() - runs.last_seen_s > runs.silence_s)

            stalled = disordered = 0
            t0 = time.monotonic()
            for k in range(args.bursts):
                spin(ready, 30, "the filter to open")
                if child.poll() is not None:
                    child = publisher()
                assert child.stdin is not None
                child.stdin.write(f"{k} {args.samples} {0 if mode == 'open' else 1}\n")
                child.stdin.flush()
                b = _Burst(k, args.samples, c.got, child)
                spin(b.acked, 60, f"burst {k}")
                spin(b.delivered, 600, "the rest")
                seen = c.got.get(k, [])
                ok = b.line.endswith("True") and len(seen) == args.samples
                stalled += not ok
                disordered += seen != sorted(set(seen))
                if not ok:
                    print(f"  {mode} burst {k}: {len(seen)} of {args.samples} delivered, {b.line}", flush=True)
                bad = [i for i in range(1, len(seen)) if seen[i] <= seen[i - 1]]
                if bad:
                    i = bad[0]
                    print(f"  {mode} burst {k}: {len(bad)} out of order, the first at {i}: "
                          f"{seen[max(0, i - 3):i + 3]}", flush=True)
            sub.destroy()
            print(f"{mode}: {stalled} of {args.bursts} bursts stalled, {disordered} with a sample twice or out of "
                  f"order, {c.foreign} foreign samples reached the callback, {sub.changes} filter changes, "
                  f"{time.monotonic() - t0:.0f} s; load {_load()}", flush=True)
    finally:
        if child.stdin is not None and child.poll() is None:
            child.stdin.close()
            child.wait(20)
        _common.close_node(ctx, node, executor)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
