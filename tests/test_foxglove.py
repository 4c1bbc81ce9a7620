"""The Foxglove view (issue 27 item 4): a simulated trial's transforms and markers,
``detect --write-mcap`` keeping every input topic and adding the risk topics and typed
detections, and the shipped layout naming topics that exist."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from _bags import write_bag
from detector.io import read_trace
from detector.io.mcap_reader import open_mcap
from paddysim.cli import main
from paddysim.physics.trial_config import TrialConfig
from paddysim.seeds import seed_range
from paddysim.trial.mcap_file import read_ground_truth, read_trial_metadata
from paddysim.trial.run import simulate_to_file
from paddysim.trial.scene_view import robot_geometry

pytestmark = pytest.mark.sim  # every test here steps MuJoCo or uses a fixture that does

ROOT = Path(__file__).resolve().parents[1]
LAYOUT = ROOT / "docs" / "foxglove" / "paddysim-layout.json"
SEED = seed_range("default_run").first + 271


@pytest.fixture(scope="module")
def trial(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("foxglove") / "t50.mcap"
    simulate_to_file(TrialConfig(height_m=0.05), SEED, path)
    return path


def _messages(path: Path, topics: list[str]) -> dict[str, list]:
    out: dict[str, list] = {t: [] for t in topics}
    with open_mcap(path) as f:
        for topic, ns, msg in f.messages(topics):
            out[topic].append((ns, msg))
    return out


def _raw(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    out: dict[str, list] = {}
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            out.setdefault(channel.topic, []).append((message.log_time, bytes(message.data)))
    return out


def test_a_trial_publishes_its_transforms_and_markers(trial) -> None:
    got = _messages(trial, ["/tf_static", "/tf", "/scene/markers", "/robot/markers"])
    ((_ns, static),) = got["/tf_static"]
    tf = static.transforms[0]
    assert (tf.header.frame_id, tf.child_frame_id) == ("base_link", "imu_link")
    assert [tf.transform.translation.x, tf.transform.translation.y, tf.transform.translation.z] == (
        robot_geometry()["imu_pos"]
    )
    gt = read_ground_truth(trial)
    assert len(got["/tf"]) == gt["t"].shape[0]
    k = len(got["/tf"]) // 2
    moving = got["/tf"][k][1].transforms[0]
    assert (moving.header.frame_id, moving.child_frame_id) == ("world", "base_link")
    t = moving.transform
    np.testing.assert_allclose([t.translation.x, t.translation.y, t.translation.z], gt["pos"][k])
    np.testing.assert_allclose(
        [t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z], gt["quat"][k]
    )
    layout = read_trial_metadata(trial)["parameters"]["ridge_layout"]
    ((_ns, scene),) = got["/scene/markers"]
    ridge = next(m for m in scene.markers if m.ns == "ridge")
    assert ridge.header.frame_id == "world" and ridge.type == 1
    assert ridge.scale.x == pytest.approx(layout["x_far_m"] - layout["x_near_m"])
    assert ridge.scale.y == pytest.approx(layout["y_max_m"] - layout["y_min_m"])
    assert ridge.scale.z == pytest.approx(0.05) and ridge.pose.position.z == pytest.approx(0.025)
    ((_ns, robot),) = got["/robot/markers"]
    assert len(robot.markers) == 6 and all(m.frame_locked for m in robot.markers)
    assert {m.header.frame_id for m in robot.markers} == {"base_link"}
    wheels = [m for m in robot.markers if m.type == 3]
    assert len(wheels) == 2 and wheels[0].scale.x == pytest.approx(2 * 0.082)


def test_no_ridge_marker_without_a_ridge(tmp_path) -> None:
    flat = tmp_path / "flat.mcap"
    simulate_to_file(TrialConfig(height_m=0.0, duration_s=3.0), SEED, flat)
    ((_ns, scene),) = _messages(flat, ["/scene/markers"])["/scene/markers"]
    assert [m.ns for m in scene.markers] == ["water"]


def _write_mcap(capsys, src: Path, out: Path, *extra: str) -> dict:
    assert main(["detect", str(src), "--write-mcap", str(out), "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out)


def test_write_mcap_keeps_every_input_topic_and_adds_the_risk_topics(
    trial, tmp_path, capsys
) -> None:
    out = tmp_path / "out.mcap"
    doc = _write_mcap(capsys, trial, out, "--mode", "online")
    before, after = _raw(trial), _raw(out)
    for topic, messages in before.items():
        assert after[topic] == messages, topic  # every input topic, byte for byte
    assert read_trial_metadata(out) == read_trial_metadata(trial)
    np.testing.assert_array_equal(read_trace(out).accel, read_trace(trial).accel)
    added = _messages(
        out, ["/detector/p_stranded", "/detector/stranded_now", "/detector/detections"]
    )
    dets = [m for _ns, m in added["/detector/detections"]]
    assert [d.t_collision_s for d in dets] == [d["t_collision_s"] for d in doc["detections"]]
    assert [d.p_stranded for d in dets] == [d["p_stranded"] for d in doc["detections"]]
    assert type(dets[0]).__name__ == "CollisionDetection" and dets[0].mode == "online"
    p = [m.data for _ns, m in added["/detector/p_stranded"]]
    assert p == [d["p_stranded"] for d in doc["detections"]]
    now = np.array([m.data for _ns, m in added["/detector/stranded_now"]])
    assert now.shape == (read_trace(trial).n,) and set(np.unique(now)) <= {0.0, 1.0}
    t_now = doc["t_stranded_s"]
    assert (not now.any()) if t_now is None else now[-1] == 1.0


def test_write_mcap_of_a_rosbag_keeps_its_topics(trial, tmp_path, capsys) -> None:
    bag = write_bag(tmp_path / "bag", read_trace(trial), storage="sqlite3")
    out = tmp_path / "bag_out.mcap"
    _write_mcap(capsys, bag, out)
    after = _raw(out)
    assert len(after["/imu/data"]) == read_trace(trial).n
    assert len(after["/cmd_vel"]) == read_trace(trial).n
    assert "/imu" not in after  # the input is kept, not re-encoded
    got = read_trace(out, options=None)
    np.testing.assert_array_equal(got.accel, read_trace(bag).accel)
    np.testing.assert_array_equal(got.motor, read_trace(bag).motor)


def _layout_topics(layout: dict) -> set[str]:
    topics: set[str] = set()
    for panel in layout["configById"].values():
        topics |= set(panel.get("topics", {}))
        for path in panel.get("paths", []):
            topics.add(re.split(r"[.\[{]", path["value"], maxsplit=1)[0])
        if "topicPath" in panel:
            topics.add(re.split(r"[.\[{]", panel["topicPath"], maxsplit=1)[0])
    return topics


def test_the_layout_parses_and_names_topics_that_exist(trial, tmp_path, capsys) -> None:
    layout = json.loads(LAYOUT.read_text())
    out = tmp_path / "view.mcap"
    _write_mcap(capsys, trial, out, "--mode", "online")
    with open_mcap(out) as f:
        present = {c.topic for c in f.channels()}
    named = _layout_topics(layout)
    assert len(named) >= 8
    assert named <= present, named - present

    # every panel of the layout tree is configured
    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert set(leaves(layout["layout"])) == set(layout["configById"])
    assert layout["configById"]["3D!paddysim"]["followTf"] in {"base_link", "world"}
    assert math.isfinite(layout["configById"]["3D!paddysim"]["cameraState"]["distance"])
