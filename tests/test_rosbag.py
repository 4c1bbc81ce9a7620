"""rosbag2 recordings as a ROS 2 robot records them (issue 27 item 1): bag directories in
sqlite3 and mcap storage, single ``.db3`` files, any drive-command topic, bad bags."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from _bags import EPOCH_NS, write_bag, write_split_bag
from detector.io import ReadError, ReadOptions, read_trace
from detector.trace import MOTOR_ON_LEVEL
from paddysim.cli import main
from paddysim.physics.trial_config import TrialConfig
from paddysim.seeds import seed_range
from paddysim.trial.mcap_file import read_trial_metadata
from paddysim.trial.run import simulate_to_file

pytestmark = pytest.mark.sim  # every test here steps MuJoCo or uses a fixture that does

#: A fresh 50 mm trial of the default test run's seeds.
SEED = seed_range("default_run").first + 270


@pytest.fixture(scope="module")
def trial(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("rosbag") / "t50.mcap"
    simulate_to_file(TrialConfig(height_m=0.05), SEED, path)
    return path


@pytest.fixture(scope="module")
def truth(trial):
    return read_trial_metadata(trial)


@pytest.fixture(scope="module")
def sim_trace(trial):
    return read_trace(trial)


def _detect_json(capsys, argv: list[str]) -> dict:
    rc = main(["detect", *argv, "--json"])
    out = capsys.readouterr().out
    assert rc == 0
    return json.loads(out)


def _edges(trace) -> tuple[float, float]:
    on = np.flatnonzero(trace.motor > MOTOR_ON_LEVEL)
    return float(trace.t[on[0]]), float(trace.t[on[-1]])


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_a_bag_directory_reads_as_the_trial_it_recorded(tmp_path, sim_trace, storage) -> None:
    """The command at every IMU sample and the wheel channels: the bag's trace is the
    simulated trace, on epoch stamps."""
    bag = write_bag(tmp_path / "bag", sim_trace, storage=storage, wheels=True)
    got = read_trace(bag)
    assert got.meta["format"] == "rosbag2" and got.meta["topic"] == "/imu/data"
    assert got.meta["motor_topic"] == "/cmd_vel"
    assert got.t0_stamp_s == pytest.approx(EPOCH_NS * 1e-9)
    np.testing.assert_allclose(got.t, sim_trace.t, atol=1e-9)
    np.testing.assert_array_equal(got.accel, sim_trace.accel)
    np.testing.assert_array_equal(got.gyro, sim_trace.gyro)
    np.testing.assert_array_equal(got.motor, sim_trace.motor)
    assert got.wheels is not None
    np.testing.assert_allclose(got.wheels.velocity, sim_trace.wheels.velocity, atol=1e-9)
    assert not got.motor_inferred


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_detect_on_a_robot_bag_finds_the_true_contact(
    tmp_path, capsys, trial, sim_trace, truth, storage
) -> None:
    """/cmd_vel at 10 Hz, published 13 ms before the IMU sample (as a drive stack does): one
    command, the detections of the simulator's own file, near the true contact."""
    bag = write_bag(
        tmp_path / "bag", sim_trace, storage=storage, command_period_s=0.1, command_lead_s=0.013
    )
    got = read_trace(bag)
    on, off = _edges(got)
    true_on, true_off = _edges(sim_trace)
    assert abs(on - true_on) <= 0.1 and abs(off - true_off) <= 0.1
    assert not any("inferred" in w for w in got.meta["warnings"])
    for mode in ("offline", "online"):
        from_bag = _detect_json(capsys, [str(bag), "--mode", mode])
        from_sim = _detect_json(capsys, [str(trial), "--mode", mode])
        t_bag = [d["t_collision_s"] for d in from_bag["detections"]]
        t_sim = [d["t_collision_s"] for d in from_sim["detections"]]
        assert t_bag == pytest.approx(t_sim, abs=0.051), mode
    t_c = truth["t_contact_s"]
    online = _detect_json(capsys, [str(bag), "--mode", "online"])["detections"]
    assert any(t_c - 0.25 <= d["t_collision_s"] <= t_c + 1.0 for d in online)


def test_a_single_db3_file_reads_as_its_bag(tmp_path, sim_trace) -> None:
    bag = write_bag(tmp_path / "bag", sim_trace, storage="sqlite3")
    db3 = next(bag.glob("*.db3"))
    loose = tmp_path / "loose.db3"
    shutil.copy(db3, loose)
    a, b = read_trace(bag), read_trace(loose)
    np.testing.assert_array_equal(a.accel, b.accel)
    np.testing.assert_array_equal(a.motor, b.motor)
    assert b.meta["format"] == "rosbag2"


@pytest.mark.parametrize(
    ("kind", "topic"),
    [
        ("float64", "/drive/enable"),
        ("bool", "/drive/on"),
        ("twist_stamped", "/cmd_vel_stamped"),
        ("joint_state", "/wheel_cmd"),
    ],
)
def test_motor_topic_of_every_accepted_type(tmp_path, sim_trace, kind, topic) -> None:
    bag = write_bag(tmp_path / "bag", sim_trace, command=kind, command_topic=topic)
    default = read_trace(bag)  # not a default command topic: inferred, with a warning
    assert default.motor_inferred
    got = read_trace(bag, options=ReadOptions(motor_topic=topic))
    assert got.meta["motor_topic"] == topic and not got.motor_inferred
    np.testing.assert_array_equal(got.motor > MOTOR_ON_LEVEL, sim_trace.motor > MOTOR_ON_LEVEL)


def test_motor_threshold_decides_what_counts_as_moving(tmp_path, sim_trace) -> None:
    bag = write_bag(tmp_path / "bag", sim_trace)  # /cmd_vel at 0.12 m/s while driving
    never = read_trace(bag, options=ReadOptions(motor_threshold=0.2))
    assert not never.motor.any()


def test_without_a_command_topic_the_inferred_motor_is_flagged(tmp_path, capsys, sim_trace):
    bag = write_bag(tmp_path / "bag", sim_trace, command=None)
    got = read_trace(bag)
    assert got.motor_inferred
    assert any("no drive-command topic" in w and "inferred" in w for w in got.meta["warnings"])
    rc = main(["detect", str(bag)])
    err = capsys.readouterr().err
    assert rc == 0 and "no drive-command topic" in err


def test_wheel_topic_option_reads_joint_states_under_another_name(tmp_path, sim_trace) -> None:
    bag = write_bag(tmp_path / "bag", sim_trace, wheels=True)
    renamed = tmp_path / "renamed"
    # the same bag with /joint_states under another name, written afresh
    from rosbags.rosbag2 import Reader, Writer

    with Reader(bag) as r, Writer(renamed, version=9) as w:
        conns = {}
        for c in r.connections:
            topic = "/wheels/state" if c.topic == "/joint_states" else c.topic
            conns[c.id] = w.add_connection(topic, c.msgtype, msgdef=c.msgdef.data, rihs01=c.digest)
        for c, ns, raw in r.messages():
            w.write(conns[c.id], ns, raw)
    assert read_trace(renamed).wheels is None
    got = read_trace(renamed, options=ReadOptions(wheel_topic="/wheels/state"))
    assert got.wheels is not None and got.meta["wheel_topic"] == "/wheels/state"


# -- bad and partial bags: one line naming the file and the topic, exit 2 ----------------


def _one_line_error(capsys, argv: list[str], *needles: str) -> str:
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    for needle in needles:
        assert needle in err[0], err[0]
    assert "Traceback" not in err[0]
    return err[0]


@pytest.fixture
def bag(tmp_path, sim_trace) -> Path:
    return write_bag(tmp_path / "robot_bag", sim_trace)


def test_missing_imu_topic(capsys, bag) -> None:
    _one_line_error(capsys, ["detect", str(bag), "--imu-topic", "/imu"], "robot_bag", "'/imu'")


def test_missing_motor_topic(capsys, bag) -> None:
    _one_line_error(capsys, ["detect", str(bag), "--motor-topic", "/nope"], "robot_bag", "/nope")


def test_motor_topic_of_a_wrong_type(capsys, bag) -> None:
    _one_line_error(
        capsys, ["detect", str(bag), "--motor-topic", "/imu/data"], "robot_bag", "/imu/data"
    )


def test_missing_wheel_topic(capsys, bag) -> None:
    _one_line_error(capsys, ["detect", str(bag), "--wheel-topic", "/js"], "robot_bag", "/js")


def test_bad_motor_threshold(capsys, bag) -> None:
    _one_line_error(capsys, ["detect", str(bag), "--motor-threshold", "-1"], "--motor-threshold")


def test_directory_without_metadata(capsys, tmp_path) -> None:
    empty = tmp_path / "not_a_bag"
    empty.mkdir()
    _one_line_error(capsys, ["detect", str(empty)], "not_a_bag", "metadata.yaml")


def test_bag_with_its_storage_file_missing(capsys, bag) -> None:
    next(bag.glob("*.db3")).unlink()
    _one_line_error(capsys, ["detect", str(bag)], "robot_bag")


def test_truncated_storage_file(capsys, tmp_path, sim_trace) -> None:
    bag = write_bag(tmp_path / "cut_bag", sim_trace, storage="mcap")
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    _one_line_error(capsys, ["detect", str(bag)], "cut_bag")


def test_truncated_db3_file(capsys, tmp_path, bag) -> None:
    db3 = next(bag.glob("*.db3"))
    cut = tmp_path / "cut.db3"
    cut.write_bytes(db3.read_bytes()[:3000])
    _one_line_error(capsys, ["detect", str(cut)], "cut.db3")


def test_bag_without_imu_messages_names_the_topic(tmp_path, sim_trace) -> None:
    empty = sim_trace.head(0)
    bag = write_bag(tmp_path / "quiet", empty, command=None)
    with pytest.raises(ReadError, match=r"quiet.*/imu/data"):
        read_trace(bag)


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_a_split_bag_reads_as_one_recording(tmp_path, sim_trace, storage) -> None:
    """Two storage files listed in one metadata.yaml (ros2 bag record's splitting)."""
    split = write_split_bag(tmp_path / "split", sim_trace, storage=storage)
    assert len(list(split.glob("*.db3" if storage == "sqlite3" else "*.mcap"))) == 2
    whole = read_trace(write_bag(tmp_path / "whole", sim_trace, storage=storage))
    got = read_trace(split)
    assert got.n == whole.n == sim_trace.n
    np.testing.assert_array_equal(got.accel, whole.accel)
    np.testing.assert_array_equal(got.motor, whole.motor)


def test_a_split_bag_missing_a_file_names_it(tmp_path, capsys, sim_trace) -> None:
    split = write_split_bag(tmp_path / "split", sim_trace)
    (split / "split_1.db3").unlink()
    _one_line_error(capsys, ["detect", str(split)], "split")
