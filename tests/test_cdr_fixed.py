"""The fixed-layout CDR encoders give mcap_ros2's bytes for every message of a trial file."""

from __future__ import annotations

import numpy as np
import pytest
from mcap_ros2._dynamic import serialize_dynamic
from scipy.spatial.transform import Rotation

from _ros_cases import joint_state_messages
from detector.io import ros2_msgs
from detector.io.cdr_fixed import ENCODERS, encode_float64_rows, encode_stamped_rows
from detector.io.mcap_writer import Ros2Record, imu_records, ros_time, stamp_ns
from detector.io.wheel_io import joint_state_records
from paddysim.physics.trial_config import TrialConfig
from paddysim.trial.mcap_file import (
    _ground_truth_records,
    _motor_records,
    _view_records,
    imu_covariances,
)
from paddysim.trial.run import run_trial


def _vector(v) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def reference_ground_truth_records(gt, t0: float) -> list[Ros2Record]:
    """The ground-truth messages as the trial writer built them before issue 31: one dict
    per message, row by row (the reference the array encoders are checked against)."""
    zero, zero36 = {"x": 0.0, "y": 0.0, "z": 0.0}, [0.0] * 36
    quat_wxyz = np.asarray(gt.quat, dtype=float)
    rot = Rotation.from_quat(quat_wxyz[:, [1, 2, 3, 0]])
    linvel_body = rot.inv().apply(gt.linvel)
    out = []
    for k in range(len(gt.t)):
        t = t0 + float(gt.t[k])
        ns = stamp_ns(t)
        header = {"stamp": ros_time(t), "frame_id": "world"}
        q = quat_wxyz[k]
        odom = {
            "header": header,
            "child_frame_id": "base_link",
            "pose": {
                "pose": {
                    "position": _vector(gt.pos[k]),
                    "orientation": {"x": q[1], "y": q[2], "z": q[3], "w": q[0]},
                },
                "covariance": zero36,
            },
            "twist": {
                "twist": {"linear": _vector(linvel_body[k]), "angular": _vector(gt.angvel[k])},
                "covariance": zero36,
            },
        }
        out.append(Ros2Record(ns, "/ground_truth/odom", ros2_msgs.ODOMETRY, odom))
        for topic, force in (
            ("/ground_truth/ridge_wrench", gt.ridge_force[k]),
            ("/ground_truth/buoyancy", gt.buoyancy[k]),
            ("/ground_truth/drag", gt.drag[k]),
            ("/ground_truth/wheel_load/left", (0.0, 0.0, gt.wheel_load[k][0])),
            ("/ground_truth/wheel_load/right", (0.0, 0.0, gt.wheel_load[k][1])),
        ):
            msg = {"header": header, "wrench": {"force": _vector(force), "torque": zero}}
            out.append(Ros2Record(ns, topic, ros2_msgs.WRENCH_STAMPED, msg))
        msg = {"data": float(gt.ridge_normal[k])}
        out.append(Ros2Record(ns, "/ground_truth/ridge_normal", ros2_msgs.FLOAT64, msg))
    return out


@pytest.fixture(scope="module")
def trial():
    return run_trial(TrialConfig(height_m=0.05, duration_s=3.0), seed=2)


@pytest.fixture(scope="module")
def trial_records(trial):
    r = trial
    recs = [
        *imu_records(r.imu, covariances=imu_covariances(r.parameters, 20.0)),
        *_motor_records(r.imu, r.ground_truth),
        *joint_state_records(r.imu),
        *reference_ground_truth_records(r.ground_truth, r.imu.t0_stamp_s),
    ]
    return recs


@pytest.mark.sim
def test_ground_truth_array_encoding_equals_the_message_by_message_one(trial) -> None:
    """The trial file's ground-truth messages (encoded per topic from the arrays) are the
    records of the dict-per-message writer: same order, stamps, topics, bytes."""
    gt, t0 = trial.ground_truth, trial.imu.t0_stamp_s
    new = _ground_truth_records(gt, t0)
    old = reference_ground_truth_records(gt, t0)
    assert len(new) == len(old) == 7 * len(gt.t) > 0
    for a, b in zip(new, old, strict=True):
        assert (a.ns, a.topic, a.schema) == (b.ns, b.topic, b.schema)
        assert a.data == ENCODERS[b.schema](b.message)


@pytest.mark.parametrize("frames", [("",), ("a",), ("abc",), ("world", "base_link"), ("wö", "")])
def test_array_encoders_equal_the_one_message_encoders(frames) -> None:
    rng = np.random.default_rng(5)
    stamps = [0, 1, 999_999_999, 1_000_000_000, 12_345_678_901]
    n = 85 if len(frames) == 2 else 6
    values = rng.normal(size=(len(stamps), n))
    values[0, 0] = -0.0
    rows = encode_stamped_rows(stamps, frames, values)
    for ns, row, v in zip(stamps, rows, values, strict=True):
        header = {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9}, "frame_id": frames[0]}
        if len(frames) == 2:
            msg = {
                "header": header,
                "child_frame_id": frames[1],
                "pose": {
                    "pose": {
                        "position": _vector(v[0:3]),
                        "orientation": dict(zip("xyzw", map(float, v[3:7]), strict=True)),
                    },
                    "covariance": list(v[7:43]),
                },
                "twist": {
                    "twist": {"linear": _vector(v[43:46]), "angular": _vector(v[46:49])},
                    "covariance": list(v[49:85]),
                },
            }
            assert row == ENCODERS[ros2_msgs.ODOMETRY](msg)
        else:
            wrench = {"force": _vector(v[0:3]), "torque": _vector(v[3:6])}
            msg = {"header": header, "wrench": wrench}
            assert row == ENCODERS[ros2_msgs.WRENCH_STAMPED](msg)
    floats = encode_float64_rows(values[:, 0])
    assert floats == [ENCODERS[ros2_msgs.FLOAT64]({"data": float(x)}) for x in values[:, 0]]


@pytest.mark.sim
def test_fixed_encoders_equal_the_dynamic_encoder(trial_records) -> None:
    dynamic = {}
    seen = set()
    for rec in trial_records:
        if rec.schema not in dynamic:
            text = ros2_msgs.DEFINITIONS[rec.schema]
            dynamic[rec.schema] = serialize_dynamic(rec.schema, text)[rec.schema]
        assert ENCODERS[rec.schema](rec.message) == dynamic[rec.schema](rec.message)
        seen.add(rec.schema)
    assert {
        ros2_msgs.IMU,
        ros2_msgs.ODOMETRY,
        ros2_msgs.WRENCH_STAMPED,
        ros2_msgs.FLOAT64,
        ros2_msgs.JOINT_STATE,
    } <= seen


@pytest.mark.parametrize("frame", ["", "a", "ab", "abc", "imu_link", "wörld"])
def test_strings_of_every_length_align_like_the_dynamic_encoder(frame: str) -> None:
    header = {"stamp": {"sec": 3, "nanosec": 7}, "frame_id": frame}
    vec = {"x": 1.0, "y": -2.0, "z": 3.5}
    msgs = {
        ros2_msgs.STRING: {"data": frame},
        ros2_msgs.WRENCH_STAMPED: {"header": header, "wrench": {"force": vec, "torque": vec}},
        ros2_msgs.ODOMETRY: {
            "header": header,
            "child_frame_id": frame + "x",
            "pose": {
                "pose": {"position": vec, "orientation": {**vec, "w": 0.5}},
                "covariance": [0.1] * 36,
            },
            "twist": {"twist": {"linear": vec, "angular": vec}, "covariance": [0.2] * 36},
        },
    }
    for name, msg in msgs.items():
        dyn = serialize_dynamic(name, ros2_msgs.DEFINITIONS[name])[name]
        assert ENCODERS[name](msg) == dyn(msg), name
    dyn = serialize_dynamic(ros2_msgs.JOINT_STATE, ros2_msgs.DEFINITIONS[ros2_msgs.JOINT_STATE])
    for msg in joint_state_messages(header, frame):
        assert ENCODERS[ros2_msgs.JOINT_STATE](msg) == dyn[ros2_msgs.JOINT_STATE](msg), msg


def _messages(path) -> list[tuple[str, int, int, int, bytes]]:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f)
        return [
            (channel.topic, m.log_time, m.publish_time, m.sequence, m.data)
            for _schema, channel, m in reader.iter_messages(log_time_order=False)
        ]


@pytest.mark.sim
def test_trial_file_messages_equal_the_message_by_message_writer(trial, tmp_path) -> None:
    """Every message of a trial file (topics, order, stamps, sequence numbers, bytes) is
    what the dict-per-message writer wrote."""
    from detector.io.mcap_writer import write_ros2_mcap
    from paddysim.trial.mcap_file import write_trial_mcap

    r = trial
    write_trial_mcap(tmp_path / "new.mcap", r)
    reference = [
        *imu_records(r.imu, covariances=imu_covariances(r.parameters, 20.0)),
        *_motor_records(r.imu, r.ground_truth),
        *joint_state_records(r.imu),
        *reference_ground_truth_records(r.ground_truth, r.imu.t0_stamp_s),
        *_view_records(r),  # the Foxglove view's transforms and markers, as written
    ]
    write_ros2_mcap(tmp_path / "old.mcap", reference)
    new, old = _messages(tmp_path / "new.mcap"), _messages(tmp_path / "old.mcap")
    assert len(new) == len(old) > 8 * len(r.ground_truth.t)
    assert new == old
