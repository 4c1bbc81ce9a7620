"""Wheel encoders and motor current (issue 18 items 1 and 3): the simulated sensors, the
``/joint_states`` topic, the optional CSV columns and the plug-in ``wheels`` keyword."""

from __future__ import annotations

import math
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from _trial_files import write_clear_set
from detector.decision import accepts_wheels
from detector.io import ReadError, read_trace
from detector.io.mcap_writer import Ros2Record, imu_records, stamp_ns, write_ros2_mcap
from detector.io.ros2_msgs import JOINT_STATE
from detector.pipeline import detect
from detector.profiles import load_profile
from detector.trace import ImuTrace
from detector.wheels import WHEEL_JOINT_NAMES
from paddysim.evaluation.plugin import run_plugin
from paddysim.physics.params import MotorParams, PerturbationRanges, Randomization
from paddysim.physics.perturbation import (
    PERTURBATION_STREAM,
    apply_perturbation,
    draw_perturbation,
)
from paddysim.physics.simulator import Simulator
from paddysim.physics.trial_config import TrialConfig
from paddysim.physics.wheel_sensors import (
    WheelSensorParams,
    draw_current_errors,
    measure_wheels,
    noise_rng,
)
from paddysim.trial.mcap_file import write_trial_mcap
from paddysim.trial.results import TrialResult, TrialSummary
from paddysim.trial.run import drive_trial, run_trial

pytestmark = pytest.mark.sim  # every test here steps MuJoCo or uses a fixture that does

with warnings.catch_warnings():  # the independent reader: mcap-ros2-support's own
    warnings.simplefilter("ignore", DeprecationWarning)  # (deprecated, still shipped)
    from mcap_ros2.reader import read_ros2_messages

#: A trial that drives onto a 50 mm ridge (motor 2-17 s, contact near 5.5 s), 17 s long
#: (the readers want 16 s).
SHORT = TrialConfig.for_duration(17.0, height_m=0.05)


def _simulate(config: TrialConfig, seed: int) -> tuple[Simulator, TrialResult]:
    """Drive ``config`` as the runner does; the simulator (for its wheel truth) and the
    result (for the file)."""
    sim = drive_trial(config, seed)
    summary = TrialSummary(height_mm=config.height_m * 1e3, seed=seed)
    result = TrialResult(imu=sim.imu_trace(), ground_truth=sim.ground_truth(), summary=summary)
    return sim, result


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    sim, result = _simulate(SHORT, 7)
    path = tmp_path_factory.mktemp("wheels") / "trial.mcap"
    write_trial_mcap(path, result)
    return sim, result, path


def test_joint_states_decode_with_ros2_reader_and_match_the_wheels(simulated) -> None:
    """An independent ROS 2 reader decodes /joint_states; positions are the true wheel
    angles (since the first sample) within the encoder's resolution, speeds the true mean
    speed over each sample interval within one count per interval, efforts the true motor
    torque plus the documented current noise."""
    sim, result, path = simulated
    msgs = list(read_ros2_messages(str(path), topics=["/joint_states"]))
    imu = result.imu
    assert len(msgs) == imu.n
    assert msgs[0].schema.name == "sensor_msgs/msg/JointState"
    truth = sim.wheel_truth()  # angle L R, speed L R, torque L R
    res = WheelSensorParams().resolution
    dt = 1.0 / SHORT.imu.rate_hz
    pos = np.array([m.ros_msg.position for m in msgs])
    vel = np.array([m.ros_msg.velocity for m in msgs])
    effort = np.array([m.ros_msg.effort for m in msgs])
    for k, m in enumerate(msgs):
        assert list(m.ros_msg.name) == list(WHEEL_JOINT_NAMES)
        stamp = m.ros_msg.header.stamp
        assert stamp.sec * 1_000_000_000 + stamp.nanosec == stamp_ns(float(imu.t[k]))
    angle = truth[:, 0:2] - truth[0, 0:2]
    assert np.all(np.abs(pos - angle) < res)
    assert np.all(np.abs(np.round(pos / res) * res - pos) < 1e-9)  # whole counts
    mean_speed = np.diff(truth[:, 0:2], axis=0) / dt
    assert np.all(np.abs(vel[1:] - mean_speed) < res / dt + 1e-9) and np.all(vel[0] == 0.0)
    assert angle[-1].min() > 2.0  # the wheels turned (rad) while driving
    error = effort - truth[:, 4:6]
    noise = WheelSensorParams().current_noise * MotorParams().stall_torque  # N m
    n = error.size
    assert abs(error.mean()) < 4.0 * noise / math.sqrt(n)
    assert abs(error.std() / noise - 1.0) < 4.0 / math.sqrt(2 * n)
    # the reader's trace carries the same numbers as the simulator's
    trace = read_trace(path)
    for name in ("position", "velocity", "effort"):
        np.testing.assert_array_equal(getattr(trace.wheels, name), getattr(imu.wheels, name))


def test_wheel_sensors_leave_the_imu_and_ground_truth_alone() -> None:
    """Other wheel-sensor parameters (other noise, resolution, calibration) change the
    wheel channels only: the IMU and the ground truth come from streams and reads of
    their own."""
    config = TrialConfig(height_m=0.05, duration_s=3.0, motor_on_s=0.5, motor_off_s=3.0)
    other = replace(
        config,
        wheel_sensors=WheelSensorParams(
            counts_per_rev=3, gear_ratio=50.0, current_noise=0.2, current_gain=(1.1, 0.9)
        ),
    )
    _, a = _simulate(config, 3)
    _, b = _simulate(other, 3)
    for name in ("t", "accel", "gyro", "angles", "motor"):
        np.testing.assert_array_equal(getattr(a.imu, name), getattr(b.imu, name))
    for name in ("pos", "quat", "linvel", "ridge_force", "wheel_load"):
        np.testing.assert_array_equal(getattr(a.ground_truth, name), getattr(b.ground_truth, name))
    assert not np.array_equal(a.imu.wheels.effort, b.imu.wheels.effort)


def test_encoder_and_current_model() -> None:
    """Counts are edges crossed since the first sample; effort = (gain tau / k_t + offset)
    k_t without noise; the noise of a sample does not depend on how many follow."""
    params = WheelSensorParams(
        counts_per_rev=4, gear_ratio=1.0, current_noise=0.0,
        current_offset=(0.1, -0.2), current_gain=(1.5, 0.5),
    )  # fmt: skip
    motor = MotorParams()
    quarter = math.pi / 2  # one count
    angle = np.array([[0.1, -0.1], [0.1 + 2.5 * quarter, -0.1 - quarter]])
    torque = np.array([[1.0, 1.0], [0.0, 2.0]])
    ch = measure_wheels(params, motor, 0.05, angle, torque, np.random.default_rng(0))
    np.testing.assert_array_equal(ch.position[0], [0.0, 0.0])
    np.testing.assert_array_equal(ch.velocity[0], [0.0, 0.0])
    np.testing.assert_allclose(ch.position[1], [2 * quarter, -quarter])  # edges at k pi/2
    np.testing.assert_allclose(ch.velocity[1], [2 * quarter / 0.05, -quarter / 0.05])
    k_t = motor.stall_torque / params.stall_current
    stall = params.stall_current
    np.testing.assert_allclose(ch.effort[0], [1.5 + 0.1 * stall * k_t, 0.5 - 0.2 * stall * k_t])
    np.testing.assert_allclose(ch.effort[1], [0.1 * stall * k_t, 1.0 - 0.2 * stall * k_t])
    assert ch.sample(1) == (*ch.velocity[1], *ch.effort[1])
    noisy = WheelSensorParams()
    long = np.zeros((50, 2))
    a = measure_wheels(noisy, motor, 0.05, long, long, noise_rng(9))
    b = measure_wheels(noisy, motor, 0.05, long[:20], long[:20], noise_rng(9))
    np.testing.assert_array_equal(a.effort[:20], b.effort)


def test_perturbation_draws_gear_friction_last_and_current_errors_apart() -> None:
    """The gearbox friction is the perturbation stream's ninth draw (the eight older
    draws keep their values); the current errors come from the wheel-sensor stream."""
    r = PerturbationRanges()
    for seed in (0, 21, 10_005):
        p = draw_perturbation(r, seed)
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(PERTURBATION_STREAM,)))
        u = rng.uniform(size=9)
        lo, hi = r.gear_friction
        assert p.gear_friction == pytest.approx(lo + (hi - lo) * u[8], rel=1e-12)
        assert p.ridge_strength == pytest.approx(1 - r.ridge_strength + 2 * r.ridge_strength * u[0])
        offset, gain = draw_current_errors(r.current_offset, r.current_gain, seed)
        assert (p.current_offset_left, p.current_offset_right) == offset
        assert (p.current_gain_left, p.current_gain_right) == gain
        assert max(abs(v) for v in offset) <= r.current_offset
        assert max(abs(v - 1) for v in gain) <= r.current_gain
        applied = apply_perturbation(SHORT, p)
        motor = applied.scene.robot.motor
        assert motor.gear_friction == pytest.approx(MotorParams().gear_friction * p.gear_friction)
        assert applied.wheel_sensors.current_offset == offset
        assert applied.wheel_sensors.current_gain == gain
    assert draw_perturbation(r, 0).gear_friction != draw_perturbation(r, 1).gear_friction


def test_perturbed_trial_records_the_gearbox_friction_and_sensor_errors() -> None:
    config = TrialConfig(
        height_m=0.0, duration_s=1.0, motor_on_s=0.2, motor_off_s=1.0,
        randomization=Randomization(perturb=True),
    )  # fmt: skip
    result = run_trial(config, 21)
    p = draw_perturbation(PerturbationRanges(), 21)
    params = result.parameters
    assert params["perturbation"] == p.to_dict()
    friction = params["scene"]["robot"]["motor"]["gear_friction"]
    assert friction == pytest.approx(MotorParams().gear_friction * p.gear_friction)
    sensors = params["wheel_sensors"]
    assert tuple(sensors["current_gain"]) == (p.current_gain_left, p.current_gain_right)
    assert tuple(sensors["current_offset"]) == (p.current_offset_left, p.current_offset_right)


def test_a_recording_without_wheels_reads_and_detects_as_before(tmp_path, simulated) -> None:
    """Files without /joint_states read with ``wheels = None`` and no warning; a trace
    with wheel channels gives the same detections as the same trace without them."""
    files = write_clear_set(tmp_path)
    for f in files:
        trace = read_trace(f)
        assert trace.wheels is None
        assert not any("wheel" in w for w in trace.meta["warnings"])
    _, _, path = simulated
    trace = read_trace(path)
    assert trace.wheels is not None
    profile = load_profile("paddysim")
    for method in ("paper", "cusum"):
        a = detect(trace, method=method, mode="online", profile=profile)
        b = detect(replace(trace, wheels=None), method=method, mode="online", profile=profile)
        assert a.detections == b.detections


def test_reader_resamples_wheels_and_drops_unusable_ones(tmp_path, simulated) -> None:
    _, result, path = simulated
    resampled = read_trace(path, "mcap", _options(rate_hz=25.0))
    assert resampled.wheels is not None and resampled.wheels.n == resampled.n
    np.testing.assert_allclose(
        resampled.wheels.position[:, 0],
        np.interp(resampled.t, result.imu.t, result.imu.wheels.position[:, 0]),
    )
    # a JointState without the right wheel: the IMU still reads, the wheels are dropped
    imu = result.imu
    records = imu_records(imu)
    for k in range(imu.n):
        t = float(imu.t[k])
        msg = {
            "header": {"stamp": {"sec": int(t), "nanosec": round((t % 1) * 1e9)}, "frame_id": ""},
            "name": ["wheel_left_joint"],
            "position": [0.0],
            "velocity": [0.0],
            "effort": [0.0],
        }
        records.append(
            Ros2Record(ns=stamp_ns(t), topic="/joint_states", schema=JOINT_STATE, message=msg)
        )
    bad = tmp_path / "one_wheel.mcap"
    write_ros2_mcap(bad, records)
    trace = read_trace(bad)
    assert trace.wheels is None
    assert any("wheel channels ignored" in w for w in trace.meta["warnings"])
    np.testing.assert_array_equal(trace.accel, imu.accel)


def _options(**kwargs):
    from detector.io import ReadOptions

    return ReadOptions(**kwargs)


def _write_csv(path: Path, trace: ImuTrace, wheel_header: list[str] | None) -> None:
    header = ["t(s)", "ax(m/s^2)", "ay(m/s^2)", "az(m/s^2)", "wx(rad/s)", "wy(rad/s)"]
    header += ["wz(rad/s)", "u_m"]
    cols = [trace.t, *trace.accel.T, *trace.gyro.T, trace.motor]
    if wheel_header is not None:
        w = trace.wheels
        header += wheel_header
        cols += [w.position[:, 0], w.position[:, 1], w.velocity[:, 0], w.velocity[:, 1]]
        cols += [w.effort[:, 0], w.effort[:, 1]]
    rows = np.column_stack(cols)
    lines = [",".join(header)] + [",".join(repr(float(v)) for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")


_WHEEL_HEADER = [
    "wheel_left_pos(rad)", "wheel_right_pos(rad)", "wheel_left_vel(rad/s)",
    "wheel_right_vel(rad/s)", "wheel_left_effort(N m)", "wheel_right_effort(N m)",
]  # fmt: skip


def test_csv_wheel_columns_are_optional(tmp_path, simulated) -> None:
    _, result, _ = simulated
    imu = result.imu
    with_wheels, without = tmp_path / "w.csv", tmp_path / "n.csv"
    _write_csv(with_wheels, imu, _WHEEL_HEADER)
    _write_csv(without, imu, None)
    a, b = read_trace(with_wheels), read_trace(without)
    assert b.wheels is None and a.wheels is not None
    for name in ("position", "velocity", "effort"):
        np.testing.assert_array_equal(getattr(a.wheels, name), getattr(imu.wheels, name))
    np.testing.assert_array_equal(a.accel, b.accel)
    rpm = [h.replace("(rad/s)", "(rpm)") for h in _WHEEL_HEADER]
    _write_csv(tmp_path / "rpm.csv", imu, rpm)
    c = read_trace(tmp_path / "rpm.csv")
    np.testing.assert_allclose(c.wheels.velocity, imu.wheels.velocity * 2 * math.pi / 60)
    no_unit = [h.split("(")[0] for h in _WHEEL_HEADER]
    _write_csv(tmp_path / "nounit.csv", imu, no_unit)
    with pytest.raises(ReadError, match="has no unit"):
        read_trace(tmp_path / "nounit.csv")
    partial = tmp_path / "partial.csv"
    _write_csv(partial, imu, [*_WHEEL_HEADER[:5], "spare(rad)"])
    with pytest.raises(ReadError, match="wheel columns missing"):
        read_trace(partial)


def test_trace_head_and_shape_checks_cover_the_wheels(simulated) -> None:
    _, result, _ = simulated
    imu = result.imu
    head = imu.head(10)
    assert head.wheels.n == 10
    np.testing.assert_array_equal(head.wheels.effort, imu.wheels.effort[:10])
    with pytest.raises(ValueError, match="wheels"):
        replace(imu, wheels=imu.wheels.head(5))


_PLUGIN = """
seen = []

class WithWheels:
    def push(self, t, accel, gyro, u_m, *, wheels=None):
        seen.append(wheels)
        return []

class Old:
    def push(self, t, accel, gyro, u_m):
        return []

class Catchall:
    def push(self, t, accel, gyro, u_m, **kwargs):
        assert not kwargs
        return []
"""


def test_a_plugin_with_a_wheels_keyword_gets_the_channels(tmp_path, simulated) -> None:
    namespace: dict = {}
    exec(_PLUGIN, namespace)  # the test's own plug-in source
    seen = namespace["seen"]
    _, _, path = simulated
    trace = read_trace(path)
    assert accepts_wheels(namespace["WithWheels"]().push)
    assert not accepts_wheels(namespace["Old"]().push)
    assert not accepts_wheels(namespace["Catchall"]().push)
    run_plugin(namespace["WithWheels"], trace, spec="t:WithWheels", trial="sim")
    assert len(seen) == trace.n
    assert seen[50] == trace.wheels.sample(50)
    assert all(isinstance(v, float) for v in seen[50])
    seen.clear()
    bare = read_trace(write_clear_set(tmp_path)[0])
    run_plugin(namespace["WithWheels"], bare, spec="t:WithWheels", trial="synthetic")
    assert len(seen) == bare.n and all(w is None for w in seen)
    for name in ("Old", "Catchall"):
        assert run_plugin(namespace[name], trace, spec=f"t:{name}", trial="sim") == ()


def test_randomization_default_keeps_perturbation_off() -> None:
    """The nominal physics draws no sensor errors: offset 0 and gain 1."""
    assert not Randomization().perturb
    params = TrialConfig().wheel_sensors
    assert params.current_offset == (0.0, 0.0) and params.current_gain == (1.0, 1.0)
