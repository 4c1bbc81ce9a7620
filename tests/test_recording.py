"""Simulated trial -> MCAP (paddysim.trial.mcap_file) and the detector's MCAP loader."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer as RawMcapWriter
from mcap_ros2.decoder import DecoderFactory

import paddysim
from detector.io.mcap_reader import read_mcap
from detector.trace import ImuTrace
from paddysim.physics.ground_truth import GroundTruthSeries
from paddysim.trial.mcap_file import read_ground_truth, read_trial_metadata, write_trial_mcap
from paddysim.trial.results import TrialResult, TrialSummary

DT = 0.05  # s, the paper's IMU interval
DURATION = 20.0  # s, longer than the detector's minimum (16 s)
GT_RATE_HZ = 100.0  # ground-truth rate of the synthetic trial


def _unit_quats(rng: np.random.Generator, m: int) -> np.ndarray:
    q = rng.normal(size=(m, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def synthetic_trial(rng: np.random.Generator, *, with_angles: bool = True) -> TrialResult:
    """A small TrialResult with random (but finite, unclipped) signals."""
    n = round(DURATION / DT)
    t = np.arange(n) * DT
    motor = ((t >= 2.0) & (t < 14.0)).astype(float)
    imu = ImuTrace(
        t=t,
        accel=rng.normal(0.0, 1.0, size=(n, 3)) + np.array([0.0, 0.0, 9.81]),
        gyro=rng.normal(0.0, 0.2, size=(n, 3)),
        angles=rng.uniform(-1.0, 1.0, size=(n, 3)) if with_angles else None,
        motor=motor,
        source="sim",
    )
    m = round(DURATION * GT_RATE_HZ)
    tg = np.arange(m) / GT_RATE_HZ
    gt = GroundTruthSeries(
        t=tg,
        pos=rng.normal(size=(m, 3)),
        quat=_unit_quats(rng, m),
        linvel=rng.normal(size=(m, 3)),
        angvel=rng.normal(size=(m, 3)),
        ridge_force=rng.normal(size=(m, 3)),
        ridge_normal=rng.uniform(0, 5, size=m),
        buoyancy=rng.normal(size=(m, 3)),
        drag=rng.normal(size=(m, 3)),
        wheel_load=rng.uniform(0, 10, size=(m, 2)),
        # changes between IMU samples, to exercise "write on every change"
        motor=((tg >= 2.01) & (tg < 14.01)).astype(float),
    )
    summary = TrialSummary(height_mm=40.0, seed=7, t_contact_s=5.25, stranded=True)
    imu_params = {
        "accel_noise_density": 0.003,
        "bandwidth_hz": 20.0,
        "gyro_noise_std": 0.001,
        "roll_pitch_noise_std": 0.002,
        "yaw_offset_std": 0.02,
    }
    params = {"height_mm": 40.0, "imu": imu_params, "array": [1, 2]}
    return TrialResult(imu=imu, ground_truth=gt, summary=summary, parameters=params)


@pytest.fixture(scope="module")
def trial() -> TrialResult:
    """One trial for the module's tests, which only read it (drawn with the seed of the
    ``rng`` fixture, which is function-scoped)."""
    return synthetic_trial(np.random.default_rng(20261213))


@pytest.fixture(scope="module")
def trial_file(tmp_path_factory, trial):
    """``trial`` written once for the module's tests, which only read the file."""
    path = tmp_path_factory.mktemp("recording") / "trial.mcap"
    write_trial_mcap(path, trial)
    return path


def test_trial_file_opens_and_every_message_decodes(trial_file, trial):
    with open(trial_file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        counts: dict[str, int] = {}
        for schema, channel, _message, decoded in reader.iter_decoded_messages():
            assert schema.encoding == "ros2msg"
            assert channel.message_encoding == "cdr"
            assert decoded is not None
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert header.profile == "ros2"
    schema_names = {s.name for s in summary.schemas.values()}
    assert schema_names == {
        "sensor_msgs/msg/Imu",
        "std_msgs/msg/Float64",
        "nav_msgs/msg/Odometry",
        "geometry_msgs/msg/WrenchStamped",
        "tf2_msgs/msg/TFMessage",  # the 3-D view (issue 27 item 4)
        "visualization_msgs/msg/MarkerArray",
    }
    m = trial.ground_truth.t.shape[0]
    assert counts["/tf"] == m and counts["/tf_static"] == 1
    assert counts["/imu"] == trial.imu.n
    for topic in (
        "/ground_truth/odom",
        "/ground_truth/ridge_wrench",
        "/ground_truth/buoyancy",
        "/ground_truth/drag",
        "/ground_truth/wheel_load/left",
        "/ground_truth/wheel_load/right",
        "/ground_truth/ridge_normal",
    ):
        assert counts[topic] == m
    # every IMU sample plus the two changes of the ground-truth motor
    assert counts["/motor/command"] == trial.imu.n + 2


def test_messages_are_in_log_time_order(trial_file):
    with open(trial_file, "rb") as f:
        times = [m.log_time for _s, _c, m in make_reader(f).iter_messages(log_time_order=False)]
    assert times == sorted(times)


def test_metadata_record_present_and_parses(trial_file, trial):
    with open(trial_file, "rb") as f:
        records = [m for m in make_reader(f).iter_metadata() if m.name == "paddysim.trial"]
    assert len(records) == 1
    raw = records[0].metadata
    assert json.loads(raw["parameters"]) == trial.parameters
    assert json.loads(raw["summary"]) == trial.summary.to_dict()
    meta = read_trial_metadata(trial_file)
    assert meta["seed"] == 7
    assert meta["version"] == paddysim.__version__
    assert meta["t_contact_s"] == 5.25
    assert meta["stranded"] is True
    assert meta["cleared"] is False


def test_metadata_absent_gives_empty_dict(tmp_path):
    path = tmp_path / "foreign.mcap"
    _write_foreign_bag(path, np.random.default_rng(1), n=20)
    assert read_trial_metadata(path) == {}


def test_imu_round_trips_within_float_precision(trial_file, trial):
    got = read_mcap(trial_file)
    imu = trial.imu
    assert got.n == imu.n
    np.testing.assert_allclose(got.t, imu.t, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(got.accel, imu.accel)
    np.testing.assert_array_equal(got.gyro, imu.gyro)
    np.testing.assert_allclose(got.angles, imu.angles, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(got.motor, imu.motor)
    assert got.t0_stamp_s == 0.0
    assert not got.motor_inferred
    assert got.meta["topic"] == "/imu" and got.meta["frame_id"] == "imu_link"
    assert got.meta["warnings"] == []


def test_no_angles_written_as_orientation_not_produced(tmp_path, rng):
    trial = synthetic_trial(rng, with_angles=False)
    path = tmp_path / "noangles.mcap"
    write_trial_mcap(path, trial)
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        msg = next(reader.iter_decoded_messages(topics=["/imu"]))[3]
    assert msg.orientation_covariance[0] == -1.0
    assert read_mcap(path).angles is None


def test_imu_covariance_from_noise_parameters(trial_file, trial):
    with open(trial_file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        msg = next(reader.iter_decoded_messages(topics=["/imu"]))[3]
    var = 0.003**2 * 20.0  # density^2 x bandwidth
    assert msg.linear_acceleration_covariance[0] == pytest.approx(var)
    assert msg.linear_acceleration_covariance[8] == pytest.approx(var)
    assert msg.linear_acceleration_covariance[1] == 0.0
    assert msg.angular_velocity_covariance[4] == pytest.approx(0.001**2)
    rp, yaw = 0.002**2, 0.02**2
    assert list(msg.orientation_covariance) == pytest.approx([rp, 0, 0, 0, rp, 0, 0, 0, yaw])


def test_ground_truth_round_trips(trial_file, trial):
    gt = trial.ground_truth
    got = read_ground_truth(trial_file)
    np.testing.assert_allclose(got["t"], gt.t, atol=1e-9)
    np.testing.assert_array_equal(got["pos"], gt.pos)
    np.testing.assert_array_equal(got["quat"], gt.quat)
    # written as a body-frame twist, converted back to the world frame
    np.testing.assert_allclose(got["linvel"], gt.linvel, atol=1e-12)
    np.testing.assert_array_equal(got["angvel"], gt.angvel)
    for key in ("ridge_force", "buoyancy", "drag", "ridge_normal", "wheel_load"):
        np.testing.assert_array_equal(got[key], getattr(gt, key))
        np.testing.assert_allclose(got[f"{key}_t"], gt.t, atol=1e-9)
    assert set(np.unique(got["motor"])) == {0.0, 1.0}


def test_odometry_twist_is_in_the_body_frame(tmp_path, trial):
    path = tmp_path / "trial.mcap"
    write_trial_mcap(path, trial)
    gt = trial.ground_truth
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        msg = next(reader.iter_decoded_messages(topics=["/ground_truth/odom"]))[3]
    w, x, y, z = gt.quat[0]
    # rotation matrix W <- body of (w, x, y, z); body velocity = R^T v_world
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    v_body = r.T @ gt.linvel[0]
    lin = msg.twist.twist.linear
    np.testing.assert_allclose([lin.x, lin.y, lin.z], v_body, atol=1e-12)
    assert msg.header.frame_id == "world" and msg.child_frame_id == "base_link"
    q = msg.pose.pose.orientation
    np.testing.assert_array_equal([q.w, q.x, q.y, q.z], gt.quat[0])


def test_write_is_atomic_on_failure(tmp_path, trial):
    path = tmp_path / "bad.mcap"
    path.write_bytes(b"previous content")
    gt = trial.ground_truth
    broken_gt = GroundTruthSeries(
        **{k: getattr(gt, k) for k in gt.__dataclass_fields__ if k != "wheel_load"},
        wheel_load=gt.wheel_load[:, :1],  # one column: fails while writing messages
    )
    bad = TrialResult(imu=trial.imu, ground_truth=broken_gt, summary=trial.summary)
    with pytest.raises(IndexError):
        write_trial_mcap(path, bad)
    assert [p.name for p in tmp_path.iterdir()] == ["bad.mcap"]
    assert path.read_bytes() == b"previous content"


def test_unserialisable_parameters_fail_before_writing(tmp_path, trial):
    path = tmp_path / "bad.mcap"
    bad = TrialResult(
        imu=trial.imu,
        ground_truth=trial.ground_truth,
        summary=trial.summary,
        parameters={"thing": object()},
    )
    with pytest.raises(TypeError, match="not JSON serialisable"):
        write_trial_mcap(path, bad)
    assert list(tmp_path.iterdir()) == []


# --- a bag written by a different writer path: raw mcap Writer + hand-made CDR ---------

# A definition as rosbag2 stores it: with comments, the top level first, dependencies after.
_FOREIGN_IMU_DEF = """# IMU data (comment lines as in the ROS sources)
std_msgs/Header header # stamp and frame

geometry_msgs/Quaternion orientation
float64[9] orientation_covariance # row major about x, y, z axes

geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance

geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance
================================================================================
MSG: std_msgs/msg/Header
# Standard metadata
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/msg/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/msg/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
================================================================================
MSG: geometry_msgs/msg/Vector3
float64 x
float64 y
float64 z
"""


class _Cdr:
    """Minimal little-endian CDR (XCDR1) encoder, independent of mcap_ros2."""

    def __init__(self) -> None:
        self.buf = bytearray(b"\x00\x01\x00\x00")  # encapsulation: CDR_LE

    def _align(self, n: int) -> None:
        while (len(self.buf) - 4) % n:
            self.buf.append(0)

    def i32(self, v: int) -> None:
        self._align(4)
        self.buf += struct.pack("<i", v)

    def u32(self, v: int) -> None:
        self._align(4)
        self.buf += struct.pack("<I", v)

    def f64(self, *vs: float) -> None:
        for v in vs:
            self._align(8)
            self.buf += struct.pack("<d", v)

    def string(self, s: str) -> None:
        data = s.encode() + b"\x00"
        self.u32(len(data))
        self.buf += data


def _foreign_imu_cdr(stamp_ns: int, accel, gyro, quat_xyzw, frame: str) -> bytes:
    c = _Cdr()
    c.i32(stamp_ns // 1_000_000_000)
    c.u32(stamp_ns % 1_000_000_000)
    c.string(frame)
    c.f64(*quat_xyzw)
    c.f64(*([0.01] + [0.0] * 8))
    c.f64(*gyro)
    c.f64(*([0.0] * 9))
    c.f64(*accel)
    c.f64(*([0.0] * 9))
    return bytes(c.buf)


EPOCH_NS = 1_715_344_201_250_000_000  # 2024-05-10 12:30:01.25 UTC


def _write_foreign_bag(path, rng, *, n: int, topics=("/witmotion/imu",)) -> dict:
    """A bag like ``ros2 bag record --storage mcap`` makes: epoch stamps, other topics."""
    data = {
        "accel": rng.normal(size=(n, 3)),
        "gyro": rng.normal(size=(n, 3)),
        "stamps": EPOCH_NS + np.arange(n, dtype=np.int64) * 50_000_000,
    }
    with open(path, "wb") as f:
        w = RawMcapWriter(f)
        w.start(profile="ros2", library="rosbag2-like test writer")
        imu_schema = w.register_schema("sensor_msgs/msg/Imu", "ros2msg", _FOREIGN_IMU_DEF.encode())
        str_schema = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data\n")
        chans = [w.register_channel(t, "cdr", imu_schema) for t in topics]
        log_chan = w.register_channel("/rosout_text", "cdr", str_schema)
        json_chan = w.register_channel("/diagnostics_json", "json", 0)
        for k in range(n):
            stamp = int(data["stamps"][k])
            for chan in chans:
                payload = _foreign_imu_cdr(
                    stamp, data["accel"][k], data["gyro"][k], (0.0, 0.0, 0.0, 1.0), "imu"
                )
                w.add_message(chan, log_time=stamp + 3_000_000, publish_time=stamp, data=payload)
            c = _Cdr()
            c.string(f"tick {k}")
            w.add_message(log_chan, log_time=stamp, publish_time=stamp, data=bytes(c.buf))
            w.add_message(json_chan, log_time=stamp, publish_time=stamp, data=b'{"ok": true}')
        w.finish()
    return data


def test_reads_a_bag_written_by_another_tool(tmp_path, rng):
    path = tmp_path / "rosbag.mcap"
    n = 360  # 18 s at 20 Hz
    data = _write_foreign_bag(path, rng, n=n)
    got = read_mcap(path, motor_on_s=2.0, motor_off_s=14.0)
    assert got.meta["topic"] == "/witmotion/imu"
    assert got.t0_stamp_s == pytest.approx(EPOCH_NS * 1e-9, abs=1e-6)
    np.testing.assert_allclose(got.t, np.arange(n) * 0.05, atol=1e-9)
    np.testing.assert_array_equal(got.accel, data["accel"])
    np.testing.assert_array_equal(got.gyro, data["gyro"])
    np.testing.assert_allclose(got.angles, 0.0, atol=1e-15)  # identity quaternion, valid
    np.testing.assert_array_equal(got.motor, ((got.t >= 2.0) & (got.t < 14.0)).astype(float))
    assert not got.motor_inferred


def test_foreign_bag_without_motor_infers_it_with_a_warning(tmp_path, rng):
    path = tmp_path / "rosbag.mcap"
    _write_foreign_bag(path, rng, n=360)
    got = read_mcap(path)
    assert got.motor_inferred
    assert any("motor command inferred" in w for w in got.meta["warnings"])


def test_topic_option_picks_among_several_imu_channels(tmp_path, rng):
    path = tmp_path / "two.mcap"
    _write_foreign_bag(path, rng, n=360, topics=("/a/imu", "/b/imu"))
    assert read_mcap(path, topic="/b/imu", motor_on_s=1.0).meta["topic"] == "/b/imu"
    two_with_default = tmp_path / "two_default.mcap"
    _write_foreign_bag(two_with_default, rng, n=360, topics=("/a/imu", "/imu"))
    assert read_mcap(two_with_default, motor_on_s=1.0).meta["topic"] == "/imu"
