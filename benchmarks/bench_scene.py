"""Scene benchmark (not a test): what the /tether/scene MarkerArray costs the pipeline.

::

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=57 .venv/bin/python benchmarks/bench_scene.py [--step-deg 0.5]

The Fig. 4 ``bringup`` pipeline (every step published, full speed; ``benchmarks/_common.Pipeline``) is run
in four configurations, interleaved ``--rounds`` times so that load changes hit all of them alike:
``--no-scene``; the scene at its default rate (``scene_period_s`` 240 s of sim time); and a scene for
every sample (``scene_period_s`` 0, the worst case); and the default scene with ``--foxglove`` and a
WebSocket client (a thread here) subscribed to every channel.  This process counts every /tether/theta (none may be
lost) and every /tether/scene (serialized, not decoded), and reads the bringup's CPU time (user + system,
/proc) over the run: on this shared machine the CPU time is the robust measure of the cost, the wall
time moves with other jobs' load.  It also times, in this process, building one
scene (:func:`tether_sim.nodes.scene.build_markers`) and serializing it, the per-scene cost.
Aim: with the scene on, still >= 2000x real time; cost of the default scene small (printed as a ratio).
"""

from __future__ import annotations

import functools
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # benchmarks/, for _common
import _common  # noqa: E402

_common.loopback_only("bench_scene")

from tether_sim.nodes import qos  # noqa: E402

AIM_RTF = 2000.0
spin_until = functools.partial(_common.spin_until, prog="bench_scene", period=0.05)
CONFIGS = {
    "no scene": ("--no-scene",),
    "scene every 240 s sim (default)": (),
    "scene every sample": ("--ros-args", "-p", "scene_period_s:=0.0", "--"),
    "scene + Foxglove client on all": ("--foxglove", "--foxglove-port", "{port}"),
}


class FoxgloveClient:
    """A Foxglove WebSocket client in a thread of its own: subscribes to every advertised channel, counts data."""

    def __init__(self, port: int):
        import threading

        self.port, self.count, self.channels, self.error = port, 0, 0, None
        self.stop = False
        self.thread = threading.Thread(target=self._main, daemon=True)
        self.thread.start()

    def _main(self) -> None:
        import asyncio

        try:
            asyncio.run(self._run())
        except Exception as exc:  # reported by the benchmark
            self.error = exc

    async def _run(self) -> None:
        import asyncio
        import json

        import websockets

        for _ in range(200):  # the bringup starts its server after its nodes
            try:
                ws = await websockets.connect(f"ws://127.0.0.1:{self.port}", subprotocols=["foxglove.sdk.v1"],
                                              max_size=None)
                break
            except OSError:
                await asyncio.sleep(0.1)
        else:
            raise RuntimeError(f"no Foxglove server on port {self.port}")
        async with ws:
            while not self.stop:
                try:
                    frame = await asyncio.wait_for(ws.recv(), 0.2)
                except asyncio.TimeoutError:
                    continue
                except websockets.exceptions.ConnectionClosed:
                    return
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg["op"] == "advertise":
                        subs = [{"id": ch["id"], "channelId": ch["id"]} for ch in msg["channels"]]
                        self.channels += len(subs)
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                elif frame[0] == 1:
                    self.count += 1


def proc_cpu_s(pid: int) -> float:
    """User + system CPU time of process ``pid`` so far, s (Linux /proc)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_once(node, executor, args, bringup_args) -> dict:
    from visualization_msgs.msg import MarkerArray

    client = None
    if "--foxglove" in bringup_args:
        port = free_port()
        bringup_args = tuple(a.format(port=port) for a in bringup_args)
        client = FoxgloveClient(port)
    scenes = []
    sub = node.create_subscription(MarkerArray, qos.SCENE, lambda data: scenes.append(len(data)), qos.STATE_QOS,
                                   raw=True)
    try:
        run = _common.Pipeline(node, spin_until, args.scenario, args.step_deg, bringup_args)
        run.wait_ready(executor, also=lambda: ("--no-scene" in bringup_args or sub.get_publisher_count() >= 1)
                       and (client is None or client.channels > 0))
        if client is not None:  # let the bridge create its subscriptions (checked every 0.1 s)
            end = time.monotonic() + 1.0
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.05)
        cpu0 = proc_cpu_s(run.child.pid)
        wall = run.run(executor, timeout=600)
        cpu = proc_cpu_s(run.child.pid) - cpu0  # the bringup's CPU time over the run: robust to other load
        # the last scenes (the settle timer draws the final sample 0.5 s after the stream stops)
        end = time.monotonic() + 1.5
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        run.finish(exit_timeout=60)
        lost = run.steps - len(run.got)
        err = max(abs(a - b) for a, b in zip(run.got, run.res.theta[1:]))
        return {"wall_s": wall, "cpu_s": cpu, "sim_s": float(run.res.time_s[-1]), "steps": run.steps, "lost": lost,
                "err": err,
                "scenes": len(scenes), "scene_bytes": statistics.mean(scenes) if scenes else 0.0,
                "foxglove": None if client is None else (client.count, client.channels, client.error)}
    finally:
        node.destroy_subscription(sub)
        if client is not None:
            client.stop = True
            client.thread.join(timeout=5)


def scene_cost(args, n: int = 300) -> tuple[float, int]:
    """Median time to build one scene and serialize it (what a publish converts), s; and its size, bytes."""
    import json

    from builtin_interfaces.msg import Time
    from rclpy.serialization import serialize_message

    from tether_sim.config.scenario import load_scenario
    from tether_sim.core.simulation import Simulation
    from tether_sim.nodes.params import json_safe
    from tether_sim.nodes.scene import build_markers
    from tether_sim.protocol.scene import parse_scenario, scene_state

    sim = Simulation(load_scenario(args.scenario, {"step_deg": args.step_deg}))
    sc = parse_scenario(json.dumps({"parameters": json_safe(sim.params), "derived": json_safe(sim.summary()),
                                    "psi_start_rad": sim.psi_start}))
    times, size = [], 0
    for i in range(n):
        t0 = time.perf_counter()
        data = serialize_message(build_markers(scene_state(sc, 30.0 * i, 0.01 * i), Time(sec=30 * i), sc))
        times.append(time.perf_counter() - t0)
        size = len(data)
    return statistics.median(times), size


def main() -> int:
    ap = _common.arg_parser(__doc__)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="only the no-scene and default-scene configurations")
    args = ap.parse_args()
    configs = dict(list(CONFIGS.items())[:2]) if args.quick else CONFIGS
    ctx, node, executor = _common.open_node("bench_scene")
    results: dict[str, list[dict]] = {k: [] for k in configs}
    try:
        for _ in range(args.rounds):
            for name, extra in configs.items():
                results[name].append(run_once(node, executor, args, extra))
    finally:
        _common.close_node(ctx, node, executor)
    per_scene_s, size = scene_cost(args)
    load = os.getloadavg()[0]
    first = next(iter(results.values()))[0]
    print(f"Fig. 4, step_deg {args.step_deg:g}, every step published: {first['steps']} steps, {first['sim_s']:.0f} s "
          f"simulated; best of {args.rounds} interleaved rounds (ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}, "
          f"loopback, {os.cpu_count()} CPUs, load average {load:.1f})")
    base = min(r["wall_s"] for r in results["no scene"])
    base_cpu = min(r["cpu_s"] for r in results["no scene"])
    for name, runs in results.items():
        best = min(runs, key=lambda r: r["wall_s"])
        rtf = best["sim_s"] / best["wall_s"]
        sps = best["steps"] / best["wall_s"]
        cpu = min(r["cpu_s"] for r in runs)
        print(f"  {name:32s}: {best['wall_s']:6.2f} s wall, {rtf:8,.0f}x real time, {sps:6,.0f} steps/s,"
              f" wall / no-scene = {best['wall_s'] / base:.3f}; bringup CPU {cpu:.2f} s = "
              f"{cpu / best['steps'] * 1e6:.0f} us/step, CPU / no-scene = {cpu / base_cpu:.3f}; "
              f"scenes received {best['scenes']} "
              f"({best['scene_bytes']:.0f} B each), theta lost {best['lost']}, max |theta - library| {best['err']:.1e}"
              f" rad; real time aim >= {AIM_RTF:,.0f}x {'met' if rtf >= AIM_RTF else 'NOT met'}")
        if best["foxglove"] is not None:
            n, chans, err = best["foxglove"]
            print(f"  {'':32s}  the Foxglove client received {n} messages on {chans} channels"
                  + (f" (error: {err})" if err else ""))
    print(f"  one scene (build_markers + serialize, this process): {per_scene_s * 1e6:.0f} us, {size} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
