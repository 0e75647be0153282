"""``make demo``: the paper's Fig. 4 scenario through the ROS 2 pipeline, recorded, then explained.

1. the configuration's derived quantities (steady-state angles, libration
   frequencies, the resonance condition of Eq. 10) from the core;
2. ``bringup`` (simulator, density model, monitor and recorder on one
   executor, real rclpy over Fast DDS on loopback) runs the scenario and
   records every topic to a rosbag2 MCAP bag under ``bags/``;
3. the bag is read back: message counts, the monitor's crossings of the
   local horizontal beside the library's event-located crossing, and a
   Fig. 4 plot next to the bag.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from datetime import datetime, timezone
from pathlib import Path

from tether_sim.cli.simulate import report, text_report
from tether_sim.config.scenario import load_scenario, scenario_path
from tether_sim.core.simulation import Simulation
from tether_sim.errors import TetherSimError
from tether_sim.rosenv import loopback_env


def _ros_env() -> dict[str, str]:
    """Loopback-only discovery (in the variable this distro reads) and a domain of this run's own (unless the
    caller chose one)."""
    env = loopback_env()
    env.setdefault("ROS_DOMAIN_ID", str(10 + os.getpid() % 90))
    return env


def main(argv: Sequence[str] | None = None) -> int:
    """Run the demo (``make demo``); returns the exit status."""
    parser = argparse.ArgumentParser(prog="tether_sim.cli.demo", description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="paper_fig4", help="scenario name or YAML path (default paper_fig4)")
    parser.add_argument("--bag", help="bag directory to write (default bags/demo_<UTC time>)")
    parser.add_argument("--timeout-s", type=float, default=900.0, help="give up on the pipeline after this long")
    args = parser.parse_args(argv)
    try:
        sim = Simulation(load_scenario(args.scenario))
        yaml_path = scenario_path(args.scenario)
    except TetherSimError as exc:
        print(f"demo: error: {exc}", file=sys.stderr)
        return 2
    library = sim.run()
    rep = report(sim, library)
    print("== Configuration (tether_sim core) ==")
    print("\n".join(text_report(rep).splitlines()[:6]))

    bag = Path(args.bag or f"bags/demo_{datetime.now(timezone.utc):%Y%m%d_%H%M%S}")
    env = _ros_env()
    cmd = [sys.executable, "-m", "tether_sim.nodes.bringup", "--record", str(bag), "--exit-when-done",
           "--ros-args", "--params-file", str(yaml_path), "-p", "realtime_factor:=0.0",  # full speed, explicitly
           "--log-level", "warn"]
    print(f"\n== ROS 2 pipeline (bringup, ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, discovery loopback only) ==")
    print("$ " + " ".join(cmd), flush=True)
    t0 = time.monotonic()
    try:
        rc = subprocess.run(cmd, env=env, timeout=args.timeout_s).returncode
    except subprocess.TimeoutExpired:
        print(f"demo: error: the pipeline did not finish in {args.timeout_s:g} s", file=sys.stderr)
        return 1
    wall = time.monotonic() - t0
    if rc != 0:
        print(f"demo: error: bringup exited with status {rc}", file=sys.stderr)
        return rc

    from tether_sim.bag import BagError, BagReader
    from tether_sim.bag.report import bag_info, plot_bag

    try:
        reader = BagReader(bag).open()
        info = bag_info(reader)
        fig = plot_bag(reader, str(bag / "fig4.png"))
    except BagError as exc:
        print(f"demo: error: {exc}", file=sys.stderr)
        return 1
    sim_s = info["duration_s"]
    print(f"simulated {sim_s:.0f} s ({sim.params['orbits']:g} orbits) in {wall:.1f} s wall "
          f"(~{sim_s / wall:,.0f}x real time, including start-up)")
    print(f"\n== Recording: {bag}/ ({info['size_bytes'] / 1e3:.0f} kB MCAP, {info['message_count']} messages) ==")
    for t in info["topics"]:
        print(f"  {t['name']:<32} {t['type']:<34} {t['count']:>6}")
    first, lib_first = info["first_crossing"], library.first_crossing
    print("\n== What happened ==")
    if first is None:
        print("The monitor saw no crossing of the local horizontal.")
    else:
        print(f"The libration diverges and crosses the local horizontal during orbit {first['orbit_number']} "
              f"(monitor: orbit {first['orbit']:.4f}, t = {first['time_s']:.0f} s sim time); "
              f"{info['crossings']} crossings in the run.")
    if lib_first is not None:
        diff = f"; monitor - library = {first['orbit'] - lib_first.orbit:+.1e} orbit" if first else ""
        print(f"Library, event-located on the step polynomial: orbit {lib_first.orbit:.6f}{diff}.")
    print(f"Fig. 4 plot: {fig['out']}")
    print(f"Inspect: .venv/bin/tether-sim bag info {bag}   |   replay: .venv/bin/replay {bag}")
    print(f"Foxglove: open {bag}/*.mcap, then Layouts -> Import from file -> foxglove/tether_sim_layout.json "
          "(3D scene on /tether/scene; live: bringup --foxglove, ws://127.0.0.1:8765)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
