"""Recording and replay benchmark (not a test): recorder throughput with no loss, bag size, player speed.

::

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=58 .venv/bin/python benchmarks/bench_bag.py [--step-deg 0.5]

1. Pipeline: the Fig. 4 ``bringup`` (every step published, as fast as possible) in a
   child process, without a recorder, with the recorder in its executor
   (``--record``), and with the recorder as its own process; wall time from
   ``~/resume`` to the last /tether/theta seen by this process.  Every bag is
   checked for loss (one message per step on each state topic).
2. Recorder capacity: a publisher process floods 8 topics with pre-serialized
   Float64 as fast as it can (deep reliable queues, so nothing is dropped);
   the ``Recorder`` node runs in this process; messages/s from its first to its
   last write, and the count must equal what was sent.
3. Bag bytes per simulated orbit (from the pipeline bag).
4. Player: ``replay --rate 0`` of that bag beside a bare rclpy publisher that
   publishes the same serialized messages from memory on the same topics (same
   run, no subscribers).
Aims: the recorder never the bottleneck (capacity above the pipeline's message
rate; recording does not slow the pipeline much); the player within 2x of the
bare publisher.
"""

from __future__ import annotations

import functools
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # benchmarks/, for _common
import _common  # noqa: E402

_common.loopback_only("bench_bag")

from _common import REPO  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402  (after the discovery range is fixed)

from tether_sim.bag import BagReader  # noqa: E402
from tether_sim.nodes import qos  # noqa: E402
from tether_sim.nodes.recorder import Recorder  # noqa: E402

STATE = [qos.THETA, qos.THETA_RATE, qos.PSI, qos.DRAG, qos.CLOCK, qos.DENSITY, qos.IS_DAY,
         qos.DENSITY_REQUEST]
AIM_PLAYER_RATIO = 2.0

HERE = Path(__file__).resolve().parent
FLOOD = str(HERE / "_bag_flood.py")
"""Child: the flooding publisher."""
BARE = str(HERE / "_bag_bare_publisher.py")
"""Child: the bare publisher the player is compared with."""


spin_until = functools.partial(_common.spin_until, prog="bench_bag", period=0.02)


def pipeline(node, executor, scenario: str, step_deg: float, mode: str, bag: Path | None) -> dict:
    run = _common.Pipeline(node, spin_until, scenario, step_deg,
                           bringup_args=["--record", str(bag)] if mode == "in-executor" else [])
    steps = run.steps
    rec = None
    if mode == "own-process":
        rec = subprocess.Popen([sys.executable, "-m", "tether_sim.nodes.recorder", "-o", str(bag),
                                "--ros-args", "--log-level", "error"], cwd=REPO, stdout=subprocess.DEVNULL)

    def recorder_ready() -> bool:
        if mode == "none":
            return True
        return all(any(i.node_name == "recorder" for i in node.get_subscriptions_info_by_topic(t)) for t in STATE)

    run.wait_ready(executor, also=recorder_ready)
    time.sleep(0.5)  # let the recorder's readers and the writers finish matching (discovery is two-sided)
    wall = run.run(executor, timeout=900)
    run.finish(exit_timeout=120)
    if rec is not None:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # until the flushed metadata shows every step, then SIGINT
            try:
                if BagReader(bag, recover=True).open().topics[qos.THETA].message_count >= steps:
                    break
            except Exception:  # noqa: BLE001
                pass
            time.sleep(0.2)
        rec.send_signal(2)
        rec.wait(timeout=60)
    out = {"mode": mode, "steps": steps, "wall_s": wall, "sim_s": float(run.res.time_s[-1]),
           "orbits": run.sim.params["orbits"], "lost_by_probe": steps - len(run.got)}
    if bag is not None:
        r = BagReader(bag).open()
        counts = {t.name: t.message_count for t in r.topics.values()}
        out["lost_in_bag"] = {t: steps - counts.get(t, 0) for t in STATE if counts.get(t, 0) < steps
                              and t != qos.DENSITY_REQUEST}
        out["bag_messages"] = r.message_count
        out["bag_bytes"] = r.mcap_path.stat().st_size
    return out


def recorder_capacity(ctx, n: int, topics: int, out: Path) -> dict:
    rec = Recorder(output=out, context=ctx, topics=[f"/tether/flood{i}" for i in range(topics)])
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(rec)
    # the flood topics are not in the contract: the recorder learns their type from the graph
    child = subprocess.Popen([sys.executable, FLOOD, str(n), str(topics)], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True)
    spin_until(ex, lambda: len(rec._subs) == topics and all(s.get_publisher_count() >= 1
                                                           for s in rec._subs.values()), 60, "the flood publisher")
    first = [None]
    child.stdin.write("go\n")
    child.stdin.flush()
    deadline = time.monotonic() + 300
    while rec.message_count < n and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
        if first[0] is None and rec.message_count:
            first[0] = time.perf_counter()
    t_end = time.perf_counter()
    pub_n, pub_s = child.stdout.readline().split()
    child.stdin.write("done\n")
    child.stdin.flush()
    child.wait(timeout=30)
    got = rec.message_count
    rec.close()
    ex.remove_node(rec)
    rec.destroy_node()
    return {"sent": n, "recorded": got, "wall_s": t_end - (first[0] or t_end), "publisher_s": float(pub_s)}


def player(bag: Path) -> dict:
    p = subprocess.run([sys.executable, "-m", "tether_sim.nodes.replay", str(bag), "--rate", "0"],
                       capture_output=True, text=True, cwd=REPO, timeout=300)
    b = subprocess.run([sys.executable, BARE, str(bag), str(REPO)], capture_output=True, text=True,
                       cwd=REPO, timeout=300)
    pat = re.compile(r"published (\d+) messages in ([0-9.]+) s")
    mp, mb = pat.search(p.stdout), pat.search(b.stdout)
    tot = re.search(r"([0-9.]+) s in all", p.stdout)
    if not mp or not mb or not tot:
        raise SystemExit(f"bench_bag: player run failed:\n{p.stdout}{p.stderr}\n{b.stdout}{b.stderr}")
    return {"messages": int(mp.group(1)), "player_s": float(mp.group(2)), "player_total_s": float(tot.group(1)),
            "bare_s": float(mb.group(2))}


def main() -> int:
    ap = _common.arg_parser(__doc__)
    ap.add_argument("--flood", type=int, default=200_000, help="messages for the recorder capacity run")
    ap.add_argument("--repeat", type=int, default=3, help="pipeline runs per mode (the median is shown)")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_bag_"))
    ctx, node, executor = _common.open_node("bench_bag")
    try:
        trials: dict[str, list[dict]] = {"none": [], "in-executor": [], "own-process": []}
        for k in range(args.repeat):  # interleaved, so machine load hits every mode alike
            for mode in trials:
                bag = None if mode == "none" else tmp / f"{mode}_{k}"
                trials[mode].append(pipeline(node, executor, args.scenario, args.step_deg, mode, bag))
        runs = [sorted(t, key=lambda r: r["wall_s"])[len(t) // 2] for t in trials.values()]  # the medians
        for r, t in zip(runs, trials.values()):
            r["walls"] = [round(x["wall_s"], 2) for x in t]
            r["lost_total"] = sum(sum(x.get("lost_in_bag", {}).values()) for x in t)
        cap = recorder_capacity(ctx, args.flood, 8, tmp / "flood")
    finally:
        _common.close_node(ctx, node, executor)
    play = player(tmp / "own-process_0")

    base = runs[0]
    rate0 = 8 * base["steps"] / base["wall_s"]
    print(f"bench_bag: Fig. 4, step_deg {args.step_deg:g}, every step published, {base['steps']} steps, "
          f"{base['orbits']:g} orbits ({os.cpu_count()} CPUs, loopback, ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']})")
    for r in runs:
        rtf = r["sim_s"] / r["wall_s"]
        extra = ""
        if "bag_messages" in r:
            extra = (f"; bag {r['bag_messages']} messages, lost {r['lost_total']} in {args.repeat} runs, "
                     f"{r['bag_bytes'] / 1e6:.2f} MB = {r['bag_bytes'] / r['orbits'] / 1e3:.1f} kB per simulated orbit")
        print(f"  pipeline, recorder {r['mode']:<12}: {r['wall_s']:6.2f} s wall, {rtf:7,.0f}x real time, "
              f"{8 * r['steps'] / r['wall_s']:8,.0f} pipeline messages/s, slowdown x{r['wall_s'] / base['wall_s']:.2f}"
              f" (walls {r['walls']})" + extra)
    cap_rate = cap["recorded"] / cap["wall_s"] if cap["wall_s"] > 0 else float("nan")
    print(f"  recorder capacity: {cap['recorded']} of {cap['sent']} flooded messages recorded "
          f"(lost {cap['sent'] - cap['recorded']}) in {cap['wall_s']:.2f} s = {cap_rate:,.0f} messages/s sustained; "
          f"the flooding publisher alone sent {cap['sent'] / cap['publisher_s']:,.0f} messages/s")
    print(f"  recorder vs pipeline: capacity {cap_rate:,.0f} / pipeline rate {rate0:,.0f} messages/s = "
          f"{cap_rate / rate0:.1f}x ({'never the bottleneck' if cap_rate > rate0 else 'BOTTLENECK'})")
    pr, br = play["messages"] / play["player_s"], play["messages"] / play["bare_s"]
    tr = play["messages"] / play["player_total_s"]
    print(f"  player --rate 0: {play['messages']} messages published in {play['player_s']:.3f} s = {pr:,.0f} "
          f"messages/s ({tr:,.0f} messages/s counting the read-ahead of the bag, {play['player_total_s']:.3f} s); "
          f"bare rclpy publisher (same messages from memory): {br:,.0f} messages/s; bare/player = {br / pr:.2f} "
          f"({br / tr:.2f} with the reading) vs aim <= {AIM_PLAYER_RATIO:g} "
          f"({'met' if br / pr <= AIM_PLAYER_RATIO else 'NOT met'})")
    print(json.dumps({"runs": runs, "capacity": cap, "player": play}, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
