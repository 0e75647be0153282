"""The scene in a recorded bag: ``bringup --record`` (the demo's layout) writes /tether/scene, read back with the
``mcap`` reader and mcap_ros2's decoder (independent of tether_sim's bag code): one scene per scene_period_s of
sim time plus the last sample, each stamped and logged at the sim time of the sample it draws and drawing it;
every topic the Foxglove layout plots is in the bag."""

from __future__ import annotations

import json

import numpy as np
from conftest import REPO, SCENARIOS
from test_viz_scene import expected_scenes, scenario_json

from tether_sim.config.schema import PARAM_BY_NAME
from tether_sim.core.simulation import Simulation
from tether_sim.protocol.scene import parse_scenario, scene_state


def test_scene_in_the_bag(procs, tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    bag = tmp_path / "run"
    p = procs.module("tether_sim.nodes.bringup", "--record", str(bag), "--exit-when-done", "--ros-args",
                     "--params-file", str(SCENARIOS / "paper_fig4.yaml"), "-p", "orbits:=1.0",
                     "-p", "realtime_factor:=0.0")
    out, _ = p.communicate(timeout=240)
    assert p.returncode == 0, out[-3000:]
    (mcap_path,) = bag.glob("*.mcap")
    scenes: list[tuple[int, object]] = []
    joints: dict[int, tuple[int, float]] = {}
    with open(mcap_path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        counts = {ch.topic: summary.statistics.channel_message_counts.get(cid, 0)
                  for cid, ch in summary.channels.items()}
        for _sch, ch, msg, dec in reader.iter_decoded_messages(topics=["/tether/scene", "/tether/joint_states"]):
            if ch.topic == "/tether/scene":
                scenes.append((msg.log_time, dec))
            else:
                ns = dec.header.stamp.sec * 10**9 + dec.header.stamp.nanosec
                joints[ns] = (msg.log_time, float(dec.position[list(dec.name).index("in_plane_libration")]))
    stamps = sorted(joints)
    sim = Simulation.from_scenario("paper_fig4", orbits=1.0)
    res = sim.run()
    assert len(stamps) == res.psi.size  # every sample (the initial state included) has its joint state
    want = expected_scenes(stamps, int(round(PARAM_BY_NAME["scene_period_s"].default * 1e9)))
    assert len(scenes) == len(want)
    sc = parse_scenario(scenario_json(sim))
    for (log_ns, arr), i in zip(scenes, want):
        by = {m.ns: m for m in arr.markers}
        st = by["tether"].header.stamp
        ns = st.sec * 10**9 + st.nanosec
        assert ns == stamps[i]
        assert log_ns == ns  # logged at the sim time of the sample it draws
        assert all(m.header.frame_id == "orbit_frame" for m in arr.markers)
        s = scene_state(sc, ns * 1e-9, joints[ns][1])
        pos = by["subsatellite"].pose.position
        assert np.allclose([pos.x, pos.y, pos.z], s.subsatellite_m, atol=1e-6)
    # the Foxglove layout's topics are all in this bag (no crossing happens in 1 orbit: its channel is there)
    layout = json.loads((REPO / "foxglove" / "tether_sim_layout.json").read_text())
    paths = [pth["value"] for cfg in layout["configById"].values() for pth in cfg.get("paths", [])]
    used = {next(t for t in counts if v.startswith(t + ".")) for v in paths if not v.startswith("/studio_script/")
            if any(v.startswith(t + ".") for t in counts)}
    assert len(used) == len({v.split(".")[0] for v in paths if not v.startswith("/studio_script/")})
    for topic in used | {"/tether/scene", "/diagnostics", "/tether/scenario"}:
        assert topic in counts, topic
    assert counts["/tether/scene"] == len(want)
