"""ROS pipeline benchmark (not a test): the Fig. 4 run with every step published, beside a bare pub/sub floor.

::

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=57 .venv/bin/python benchmarks/bench_ros.py [--step-deg 0.5]

Pipeline: ``bringup`` (simulator + density model + monitor + 3D scene on one executor)
in a child process, ``publish_every`` 1, ``realtime_factor`` 0 (asked explicitly: the
default paces at 1000x); this process is a plain subscriber that counts every
/tether/theta message (and checks none is lost).  Messages moved by the pipeline per
step: request, density_stamped, density, is_day, joint_states, theta, theta_rate, psi,
drag, clock (10; the scene adds one MarkerArray per scene_period_s of sim time, not counted).
Start-up: the simulator alone (internal density model) is started as a user would, and the
wall time from the process start to the first /tether/joint_states sample is measured.
Two floors move the same number of std_msgs/Float64 messages with bare rclpy: "stream", a publisher in a child
process sending as fast as it can to a subscriber in this process (reliable,
deep enough that none is lost), and "lockstep chain", a publisher/subscriber
pair on one executor in this process where each message goes out when the
previous one arrived (the pattern of a lockstep pipeline).
Aims: at least 2000x real time, pipeline messages/s within 2x of the floor.
"""

from __future__ import annotations

import functools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # benchmarks/, for _common
import _common  # noqa: E402

_common.loopback_only("bench_ros")

import rclpy  # noqa: E402  (after the discovery range is fixed)
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from tether_sim.nodes import qos  # noqa: E402

MSGS_PER_STEP = 10
AIM_RTF = 2000.0
AIM_FLOOR_RATIO = 2.0

FLOOR_PUBLISHER = r"""
import sys, time, rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64
n = int(sys.argv[1])
rclpy.init()
node = rclpy.create_node("floor_publisher")
pub = node.create_publisher(Float64, "/bench/floor", QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=n,
                            reliability=ReliabilityPolicy.RELIABLE))
while pub.get_subscription_count() < 1:
    rclpy.spin_once(node, timeout_sec=0.05)
sys.stdin.readline()  # go
msg = Float64()
for i in range(n):
    msg.data = float(i)
    pub.publish(msg)
sys.stdin.readline()  # done: the subscriber has everything
"""


spin_until = functools.partial(_common.spin_until, prog="bench_ros", period=0.05)


def pipeline(node, executor, step_deg: float, scenario: str) -> dict:
    run = _common.Pipeline(node, spin_until, scenario, step_deg)
    run.wait_ready(executor)
    wall = run.run(executor, timeout=600)
    run.finish(exit_timeout=180)  # under heavy load the child takes a while to close its nodes
    assert run.future.done()
    got, res, steps = run.got, run.res, run.steps
    err = max(abs(a - b) for a, b in zip(got, res.theta[1:]))
    return {"steps": steps, "wall_s": wall, "sim_s": float(res.time_s[-1]), "lost": steps - len(got),
            "max_err_rad": err, "messages": MSGS_PER_STEP * steps}


def floor(node, executor, n: int) -> dict:
    count = [0]
    last = [0.0]

    def on_msg(_msg: Float64) -> None:
        count[0] += 1
        last[0] = time.perf_counter()

    sub = node.create_subscription(Float64, "/bench/floor", on_msg,
                                   QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=n,
                                              reliability=ReliabilityPolicy.RELIABLE))
    child = subprocess.Popen([sys.executable, "-c", FLOOR_PUBLISHER, str(n)], stdin=subprocess.PIPE, text=True)
    spin_until(executor, lambda: sub.get_publisher_count() >= 1, 60, "the floor publisher")
    t0 = time.perf_counter()
    child.stdin.write("go\n")
    child.stdin.flush()
    spin_until(executor, lambda: count[0] >= n, 600, f"{n} floor messages")
    wall = last[0] - t0
    child.stdin.write("done\n")
    child.stdin.flush()
    child.wait(timeout=30)
    node.destroy_subscription(sub)
    return {"messages": n, "wall_s": wall}


def floor_chain(ctx, n: int) -> dict:
    """Lockstep floor: a bare pair on one executor in this process, each message sent when the last arrived."""
    ex = SingleThreadedExecutor(context=ctx)
    a = rclpy.create_node("floor_ping", context=ctx)
    b = rclpy.create_node("floor_pong", context=ctx)
    ex.add_node(a)
    ex.add_node(b)
    profile = qos.STATE_QOS
    pub_a = a.create_publisher(Float64, "/bench/ping", profile)
    pub_b = b.create_publisher(Float64, "/bench/pong", profile)
    moved = [0]

    def relay(pub):
        def cb(msg: Float64) -> None:
            moved[0] += 1
            if moved[0] < n:
                pub.publish(msg)
        return cb

    b.create_subscription(Float64, "/bench/ping", relay(pub_b), profile)
    a.create_subscription(Float64, "/bench/pong", relay(pub_a), profile)
    spin_until(ex, lambda: pub_a.get_subscription_count() >= 1 and pub_b.get_subscription_count() >= 1, 60,
               "the chain floor pair")
    t0 = time.perf_counter()
    pub_a.publish(Float64(data=0.0))
    spin_until(ex, lambda: moved[0] >= n, 600, f"{n} chained messages")
    wall = time.perf_counter() - t0
    ex.shutdown()
    a.destroy_node()
    b.destroy_node()
    return {"messages": n, "wall_s": wall}


def startup(node, executor, scenario: str) -> dict:
    """Wall time from starting ``simulator`` (defaults, full speed) to its first sample, and its own log of the wait."""
    from sensor_msgs.msg import JointState

    got: list[float] = []
    sub = node.create_subscription(JointState, qos.JOINT_STATES, lambda m: got.append(time.perf_counter()),
                                   qos.STATE_QOS)
    t0 = time.perf_counter()
    child = subprocess.Popen([sys.executable, "-m", "tether_sim.nodes.simulator", "--ros-args", "--params-file",
                              scenario, "-p", "orbits:=0.05", "-p", "realtime_factor:=0.0"],
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=_common.REPO)
    spin_until(executor, lambda: bool(got), 120, "the first sample")
    first = got[0] - t0
    child.send_signal(signal.SIGINT)  # a node runs until stopped
    out, _ = child.communicate(timeout=60)
    node.destroy_subscription(sub)
    import re
    m = re.search(r"start-up wait ([0-9.]+) s", out)
    return {"first_sample_s": first, "gate_s": float(m.group(1)) if m else float("nan")}


def main() -> int:
    ap = _common.arg_parser(__doc__)
    args = ap.parse_args()
    ctx, node, executor = _common.open_node("bench_ros")
    try:
        p = pipeline(node, executor, args.step_deg, args.scenario)
        f = floor(node, executor, p["messages"])
        c = floor_chain(ctx, p["messages"])
        s = startup(node, executor, args.scenario)
    finally:
        _common.close_node(ctx, node, executor)
    rtf = p["sim_s"] / p["wall_s"]
    rate = p["messages"] / p["wall_s"]
    floor_rate = f["messages"] / f["wall_s"]
    print(f"Fig. 4, step_deg {args.step_deg:g}, every step published: {p['steps']} steps, "
          f"{p['sim_s']:.0f} s simulated in {p['wall_s']:.2f} s wall (ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}, "
          f"loopback, {os.cpu_count()} CPUs)")
    print(f"  pipeline: {rtf:,.0f}x real time, {p['steps'] / p['wall_s']:,.0f} steps/s, {rate:,.0f} messages/s "
          f"({MSGS_PER_STEP}/step); theta lost {p['lost']}, max |theta - library| {p['max_err_rad']:.1e} rad")
    print(f"  floor (stream, publisher process -> this process): bare rclpy pub/sub moved {f['messages']} "
          f"Float64 in {f['wall_s']:.2f} s = {floor_rate:,.0f} messages/s")
    chain_rate = c["messages"] / c["wall_s"]
    print(f"  floor (lockstep chain, one executor, like bringup): {c['messages']} Float64 in {c['wall_s']:.2f} s = "
          f"{chain_rate:,.0f} messages/s")
    print(f"  real time: {rtf:,.0f}x vs aim >= {AIM_RTF:,.0f}x -> {rtf / AIM_RTF:.1f}x the aim "
          f"({'met' if rtf >= AIM_RTF else 'NOT met'})")
    print(f"  start-up (simulator alone, defaults): first sample {s['first_sample_s']:.2f} s after the process "
          f"start, of which the discovery wait (start_wait_s + quiet) {s['gate_s']:.2f} s")
    for name, fr in (("stream", floor_rate), ("lockstep chain", chain_rate)):
        print(f"  floor ratio ({name}): floor/pipeline messages/s = {fr / rate:.2f} vs aim <= {AIM_FLOOR_RATIO:g} "
              f"({'met' if fr / rate <= AIM_FLOOR_RATIO else 'NOT met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
