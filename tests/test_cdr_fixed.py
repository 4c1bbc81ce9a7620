"""The fixed-layout CDR encoders give mcap_ros2's bytes for every message of a trial file."""

from __future__ import annotations

import pytest
from mcap_ros2._dynamic import serialize_dynamic

from detector.io import ros2_msgs
from detector.io.cdr_fixed import ENCODERS
from detector.io.mcap_writer import imu_records
from paddysim.physics.trial_config import TrialConfig
from paddysim.trial.mcap_file import _ground_truth_records, _motor_records, imu_covariances
from paddysim.trial.run import run_trial


@pytest.fixture(scope="module")
def trial_records():
    r = run_trial(TrialConfig(height_m=0.05, duration_s=3.0), seed=2)
    recs = [
        *imu_records(r.imu, covariances=imu_covariances(r.parameters, 20.0)),
        *_motor_records(r.imu, r.ground_truth),
        *_ground_truth_records(r.ground_truth, r.imu.t0_stamp_s),
    ]
    return recs


def test_fixed_encoders_equal_the_dynamic_encoder(trial_records) -> None:
    dynamic = {}
    seen = set()
    for rec in trial_records:
        if rec.schema not in dynamic:
            text = ros2_msgs.DEFINITIONS[rec.schema]
            dynamic[rec.schema] = serialize_dynamic(rec.schema, text)[rec.schema]
        assert ENCODERS[rec.schema](rec.message) == dynamic[rec.schema](rec.message)
        seen.add(rec.schema)
    assert {ros2_msgs.IMU, ros2_msgs.ODOMETRY, ros2_msgs.WRENCH_STAMPED, ros2_msgs.FLOAT64} <= seen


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
