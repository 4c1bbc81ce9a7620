"""``paddysim fit-profile`` (issue 27 item 3): the sensor's tilt and biases, the drive
response and the wheel constants fitted to a robot's own recordings, written as a
validated profile that ``detect --profile`` uses."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from detector.estimation.sensor_correction import SensorCorrection, corrected, levelling_rotation
from detector.estimation.synthetic import collision_trace
from detector.io import read_trace
from detector.profiles import load_profile
from detector.profiles.fit import FitOptions, fit_profile
from paddysim.cli import main
from paddysim.physics.perturbation import Perturbation, apply_perturbation
from paddysim.physics.trial_config import TrialConfig
from paddysim.seeds import seed_range
from paddysim.trial.run import simulate_to_file
from test_readers import write_csv

#: A robot with slower motors and a noisier IMU (the demo's, experiments/fit_profile_demo.py).
SLOW = Perturbation(
    ridge_strength=1.0,
    bed_timeconst=1.0,
    bed_friction=1.0,
    water_depth_m=0.05,
    imu_roll_rad=0.035,
    imu_pitch_rad=0.05,
    motor_speed=0.8,
    imu_noise=2.0,
)
SEED = seed_range("default_run").first + 272
FAST = FitOptions(max_iter=3)


def test_levelling_rotation_turns_gravity_onto_z() -> None:
    for rot in (Rotation.from_euler("xy", [0.03, -0.08]), Rotation.identity()):
        g = rot.apply([0.0, 0.0, 9.81])
        r = levelling_rotation(g)
        np.testing.assert_allclose(r @ g, [0.0, 0.0, 9.81], atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="rotation"):
        SensorCorrection(rotation=(2.0, 0, 0, 0, 1, 0, 0, 0, 1))


def _tilted(trace, rot: Rotation, gyro_bias):
    """``trace`` as a sensor mounted with ``rot`` (sensor = rot^-1 robot) and a gyro bias."""
    inv = rot.inv()
    return replace(
        trace, accel=inv.apply(trace.accel), gyro=inv.apply(trace.gyro) + np.asarray(gyro_bias)
    )


@pytest.mark.heavy
def test_the_fit_recovers_a_mounting_tilt_and_gyro_bias(rng) -> None:
    robot = collision_trace(rng, t_c=None).trace  # rest 0-2 s, free driving 2-14 s
    tilt = Rotation.from_euler("xy", [0.035, 0.05])
    bias = (0.002, -0.004, 0.001)
    traces = [_tilted(robot, tilt, bias)]
    report = fit_profile(traces, load_profile("paddysim"), name="mine", options=FAST)
    sensor = report.profile.sensor
    assert sensor is not None
    levelled = sensor.apply(traces[0])
    rest = slice(10, 30)  # 0.5-1.5 s: at rest (the fit's stretch)
    g_rest = levelled.accel[rest].mean(axis=0)
    np.testing.assert_allclose(g_rest[:2], [0.0, 0.0], atol=1e-9)  # levelled
    assert g_rest[2] == pytest.approx(np.linalg.norm(robot.accel[rest].mean(axis=0)))
    # the tilt found is that of the mounted sensor's gravity (the mount + the robot's own)
    mounted = tilt.inv().apply(robot.accel[rest].mean(axis=0))
    expected = math.degrees(math.acos(mounted[2] / np.linalg.norm(mounted)))
    assert report.fitted["sensor"]["tilt_deg"] == pytest.approx(expected, abs=0.01)
    assert abs(expected - math.degrees(tilt.magnitude())) < 0.5  # mostly the mount's
    # the gyro bias found: the mounted sensor's mean rate at rest (the bias + the robot's
    # own rate at rest), in the levelled axes; removed, the rate at rest averages 0
    own = tilt.inv().apply(robot.gyro[rest].mean(axis=0)) + np.asarray(bias)
    np.testing.assert_allclose(sensor.gyro_bias, sensor.matrix @ own, atol=1e-12)
    np.testing.assert_allclose(levelled.gyro[rest].mean(axis=0), 0.0, atol=1e-12)
    assert np.linalg.norm(np.asarray(sensor.gyro_bias) - sensor.matrix @ bias) < 0.01
    assert report.profile.model.g == pytest.approx(report.fitted["sensor"]["gravity_mps2"])
    fit = report.fitted["model_fit"]
    assert fit["cost_per_sample"][1] <= fit["cost_per_sample"][0]  # the likelihood improved
    assert any(line.startswith("wheel radius, free wheel speed") for line in report.not_fitted)


@pytest.mark.heavy
def test_without_a_stationary_stretch_the_sensor_is_not_fitted(rng) -> None:
    robot = collision_trace(rng, t_c=None, motor_on=(0.2, 14.0)).trace
    report = fit_profile([robot], load_profile("paddysim"), name="mine", options=FAST)
    assert report.profile.sensor is None
    assert any("sensor tilt" in line and "at rest" in line for line in report.not_fitted)


def test_too_little_driving_is_refused(rng) -> None:
    robot = collision_trace(rng, t_c=None, motor_on=(2.0, 4.0)).trace
    with pytest.raises(ValueError, match="free driving"):
        fit_profile([robot], load_profile("paddysim"), name="mine", options=FAST)


def test_the_sensor_correction_reaches_the_detector(rng) -> None:
    trace = collision_trace(rng, t_c=8.0).trace
    prof = replace(
        load_profile("paddysim"),
        sensor=SensorCorrection(gyro_bias=(0.0, 0.01, 0.0)),
    )
    got = corrected(trace, prof)
    np.testing.assert_allclose(got.gyro[:, 1], trace.gyro[:, 1] - 0.01)
    assert corrected(trace, load_profile("paddysim")) is trace


@pytest.fixture(scope="module")
def slow_robot_run(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("fit") / "free.mcap"
    simulate_to_file(apply_perturbation(TrialConfig(height_m=0.0), SLOW), SEED, path)
    return path


@pytest.mark.sim
def test_fit_profile_cli_writes_a_profile_detect_uses(slow_robot_run, tmp_path, capsys) -> None:
    out = tmp_path / "myrobot.json"
    argv = ["fit-profile", str(slow_robot_run), "--out", str(out), "--max-iter", "3", "--json"]
    assert main(argv) == 0
    report = json.loads(capsys.readouterr().out)
    prof = load_profile(out)  # validated
    assert prof.name == "myrobot" and prof.sensor is not None
    assert prof.provenance["recordings"] == [slow_robot_run.name]
    assert report["fitted"]["model"]["tau"] == prof.model.tau
    # the wheels: 80 % motor speed -> about 80 % of the nominal free wheel speed
    nominal = load_profile("paddysim").stranded.free_speed
    assert prof.stranded.free_speed == pytest.approx(0.8 * nominal, rel=0.1)
    assert prof.speed_aid.free_speed_mps == pytest.approx(
        prof.speed_aid.wheel_radius_m * prof.stranded.free_speed
    )
    assert any(line.startswith("wheel radius: needs") for line in report["not_fitted"])
    assert report["provenance"]["engine"]["mujoco"]  # which engine fitted it (issue 25)
    assert main(["detect", str(slow_robot_run), "--profile", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["method"] == "paper"


@pytest.mark.sim
def test_fit_profile_cli_bad_inputs(slow_robot_run, tmp_path, capsys, rng) -> None:
    def one_line(argv, *needles):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and all(n in err[0] for n in needles), err

    one_line(["fit-profile", str(slow_robot_run), "--out", str(tmp_path / "p.txt")], "--out")
    one_line(
        ["fit-profile", str(tmp_path / "none.mcap"), "--out", str(tmp_path / "p.json")],
        "none.mcap",
    )
    csv = tmp_path / "nomotor.csv"
    write_csv(csv, read_trace(slow_robot_run), accel_unit="mps2", motor=False)
    one_line(["fit-profile", str(csv), "--out", str(tmp_path / "p.json")], "nomotor.csv", "motor")
    assert not (tmp_path / "p.json").exists()
