"""``bringup``: simulator, density model and monitor in one process, on one executor.

::

    python -m tether_sim.nodes.bringup --ros-args --params-file msg_configs/paper_fig4.yaml
    python -m tether_sim.nodes.bringup --record bags/run --ros-args --params-file msg_configs/paper_fig4.yaml
    python -m tether_sim.nodes.bringup --controller robust --sensing realistic --ros-args \
        --params-file msg_configs/realistic.yaml

``--record DIR`` adds the MCAP recorder (:mod:`tether_sim.nodes.recorder`, imported
only then) to the same executor.  ``--exit-when-done`` ends the process once the
run is complete (for scripts and benchmarks).  A recording that fails (disk
full, file too large) stops the run: the bag keeps its readable prefix
(:class:`tether_sim.bag.BagWriter`) and the exit status is 1, with one
``bringup: error:`` line naming the failure.  The monitor and the controller
follow this launch's simulator only (its run id, :mod:`tether_sim.protocol.run`);
every 2 s the bringup looks for other publishers of the run's topics on the
domain (nodes left by another launch, a replay) and warns when it finds some:
their samples are ignored, a recorder records them too (it stores what the
domain carries; the run id in /tether/joint_states tells them apart).  The parameter file's ``/**``
block reaches every node; each node takes the schema parameters it needs.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from typing import Any

import rclpy
from rclpy.node import Node

from tether_sim import topics as topic_table
from tether_sim.config.schema import CONTROLLERS, PARAMS
from tether_sim.nodes import runner
from tether_sim.nodes.density_model import DensityModelNode
from tether_sim.nodes.monitor import MonitorNode
from tether_sim.nodes.simulator import SimulatorNode
from tether_sim.nodes.stamps import stamp_ns

__all__ = ["build_parser", "make_nodes", "main"]

DRAIN_S = 0.5
"""With --exit-when-done: how long the executor keeps serving callbacks after the last step, s."""
DRAIN_MAX_S = 30.0
"""With --exit-when-done: the longest wait for a monitor still behind the last sample, s."""
FOREIGN_CHECK_S = 2.0
"""How often the bringup looks for other publishers of the run's topics on the domain, s (wall)."""


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``bringup``."""
    parser = argparse.ArgumentParser(prog="bringup", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--record", metavar="DIR", help="also record every topic to an MCAP bag in DIR")
    parser.add_argument("--no-monitor", action="store_true", help="run without the monitor node")
    parser.add_argument("--no-density", action="store_true",
                        help="run without the density model (another density source answers the requests)")
    parser.add_argument("--exit-when-done", action="store_true", help="exit once the run is complete")
    parser.add_argument("--no-scene", action="store_true", help="run without the 3D scene node (/tether/scene)")
    parser.add_argument("--foxglove", action="store_true",
                        help="also serve every topic live to the Foxglove app (WebSocket, default ws://127.0.0.1:8765)")
    parser.add_argument("--foxglove-host", default="127.0.0.1", help="interface for --foxglove (default loopback)")
    parser.add_argument("--foxglove-port", type=int, default=8765, help="port for --foxglove (0 = any free port)")
    parser.add_argument("--controller", choices=CONTROLLERS, default="none",
                        help="also run the controller node with this reel-rate law (tether_sim.control), closing "
                        "the loop over /tether/reel_rate_cmd (default none: the scenario's own length law)")
    parser.add_argument("--sensing", choices=("perfect", "realistic"), default=None,
                        help="what the controller's law sees: perfect (the true state) or realistic (the sensor "
                        "model and the Kalman filter inside the controller node; default: the parameter file's)")
    return parser


def make_nodes(args: argparse.Namespace, **node_kwargs: Any) -> list[Node]:
    """The nodes of one bringup (the simulator first)."""
    sim_kwargs = dict(node_kwargs)
    if getattr(args, "controller", "none") != "none":  # the simulator takes its reel rate from the controller
        from rclpy.parameter import Parameter

        sim_kwargs["parameter_overrides"] = list(sim_kwargs.get("parameter_overrides", [])) + [
            Parameter("reel_rate_source", Parameter.Type.STRING, "command")]
    nodes: list[Node] = []
    recorder: Node | None = None
    try:
        if args.record:  # first: a recording path that cannot be written is refused before any node starts
            from tether_sim.nodes.recorder import Recorder  # the recorder (and MCAP) only when asked for

            recorder = Recorder(output=args.record, **node_kwargs)
        simulator = SimulatorNode(**sim_kwargs)
        nodes.append(simulator)
        _add_others(args, nodes, node_kwargs, simulator.run_id)
    except BaseException:
        for n in reversed(nodes + ([recorder] if recorder is not None else [])):
            n.destroy_node()
        raise
    return nodes + ([recorder] if recorder is not None else [])


def _behind(node: Node, final_ns: int) -> bool:
    """A monitor that has not watched the sample stamped ``final_ns`` yet."""
    if not isinstance(node, MonitorNode):
        return False
    last = node.watch.last
    return last is None or last[0] < final_ns


def foreign_publishers(nodes: Sequence[Node]) -> dict[str, int]:
    """Publishers of the run's topics on the domain beyond this process's own: topic -> how many more."""
    ours: dict[str, int] = {}
    for n in nodes:
        for pub in n.publishers:
            ours[pub.topic_name] = ours.get(pub.topic_name, 0) + 1
    out: dict[str, int] = {}
    for t in topic_table.TOPICS:
        if t.name in ours:
            extra = nodes[0].count_publishers(t.name) - ours[t.name]
            if extra > 0:
                out[t.name] = extra
    return out


def _add_others(args: argparse.Namespace, nodes: list[Node], node_kwargs: dict[str, Any], run_id: str) -> None:
    """The nodes beside the simulator; the monitor and the controller follow the runs of ``run_id``."""
    if not args.no_density:
        nodes.append(DensityModelNode(**node_kwargs))
    if not args.no_monitor:
        nodes.append(MonitorNode(follow_run_id=run_id, **node_kwargs))  # its DDS filter set at creation
    if not args.no_scene:
        from tether_sim.nodes.scene import SceneNode

        nodes.append(SceneNode(**node_kwargs))
    if args.foxglove:
        from tether_sim.nodes.foxglove_bridge import FoxgloveBridge  # foxglove-sdk only when asked for

        nodes.append(FoxgloveBridge(args.foxglove_host, args.foxglove_port, **node_kwargs))
    if getattr(args, "controller", "none") != "none":
        from rclpy.parameter import Parameter

        from tether_sim.nodes.controller import ControllerNode  # python-control and slycot only when a law is asked for

        kw = dict(node_kwargs)
        kw["parameter_overrides"] = list(kw.get("parameter_overrides", [])) + [
            Parameter("controller", Parameter.Type.STRING, args.controller)]
        if getattr(args, "sensing", None) is not None:
            kw["parameter_overrides"].append(Parameter("sensing", Parameter.Type.STRING, args.sensing))
        nodes.append(ControllerNode(follow_run_id=run_id, **kw))


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``bringup`` (``argv`` without the program name; see :mod:`tether_sim.nodes.runner`)."""

    made: list[Node] = []

    def make(args: argparse.Namespace) -> list[Node]:
        made[:] = make_nodes(args)
        return made

    def failed() -> Exception | None:
        return next((e for e in (getattr(n, "error", None) for n in made) if isinstance(e, Exception)), None)

    def loop(run: runner.Run, args: argparse.Namespace) -> None:
        sim = run.nodes[0]
        assert isinstance(sim, SimulatorNode)  # make_nodes puts the simulator first
        check_at = time.monotonic() + FOREIGN_CHECK_S
        foreign: dict[str, int] = {}
        while rclpy.ok() and not run.stop.is_set():
            run.executor.spin_once(timeout_sec=0.5)
            if time.monotonic() >= check_at:
                check_at = time.monotonic() + FOREIGN_CHECK_S
                now = foreign_publishers(run.nodes)
                if now and now != foreign:
                    sim.get_logger().warning(
                        "another run publishes on this domain: " + ", ".join(f"{t} (+{k})" for t, k in now.items())
                        + "; this run's monitor and controller ignore its samples (run id), a recorder records "
                        "them too (use a ROS_DOMAIN_ID of its own)")
                foreign = now
            if failed() is not None:  # the recording failed: the run is not what was asked for
                return
            if args.exit_when_done and sim.done:
                # let the last samples reach the monitor and recorder of this process before leaving; a monitor
                # behind (foreign traffic on the executor) is waited for, at most DRAIN_MAX_S
                final = stamp_ns(sim.stepper.time_s)
                end, latest = time.monotonic() + DRAIN_S, time.monotonic() + DRAIN_MAX_S
                while rclpy.ok() and not run.stop.is_set() and time.monotonic() < latest and (
                        time.monotonic() < end or any(_behind(n, final) for n in run.nodes)):
                    run.executor.spin_once(timeout_sec=0.05)
                return

    status = runner.main("bringup", make, argv, runner.first_line(__doc__), PARAMS, build_parser(), loop)
    err = failed()
    if status == 0 and err is not None:
        print(f"bringup: error: {err}", file=sys.stderr, flush=True)
        return 1
    return status


if __name__ == "__main__":
    raise SystemExit(main())
