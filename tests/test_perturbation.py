"""Perturbed physics (issue 8 item 2): per-trial model errors, seeded, recorded, in range."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest

from paddysim.physics.params import PerturbationRanges, Randomization
from paddysim.physics.perturbation import (
    Perturbation,
    apply_perturbation,
    draw_perturbation,
    effective_config,
)
from paddysim.physics.simulator import Simulator
from paddysim.physics.trial_config import TrialConfig
from paddysim.sweep.manifest import read_manifest
from paddysim.sweep.plan import SweepSpec
from paddysim.sweep.run import run_sweep
from paddysim.trial.mcap_file import read_trial_metadata
from paddysim.trial.run import run_trial, simulate_to_file

#: A short trial with a ridge contact (motor 2-6 s, contact near 5.5 s).
SHORT = TrialConfig(height_m=0.05, duration_s=6.0, motor_off_s=6.0)
PERTURBED = replace(SHORT, randomization=Randomization(perturb=True))


def _identity(config: TrialConfig) -> Perturbation:
    """A perturbation that changes nothing (every factor 1, nominal depth, no tilt)."""
    return Perturbation(
        ridge_strength=1.0,
        bed_timeconst=1.0,
        bed_friction=1.0,
        water_depth_m=config.scene.water.depth,
        imu_roll_rad=0.0,
        imu_pitch_rad=0.0,
        motor_speed=1.0,
        imu_noise=1.0,
    )


def test_same_seed_same_perturbation_other_seed_other() -> None:
    ranges = PerturbationRanges()
    assert draw_perturbation(ranges, 7) == draw_perturbation(ranges, 7)
    assert draw_perturbation(ranges, 7) != draw_perturbation(ranges, 8)


def test_drawn_values_lie_in_their_ranges_and_fill_them() -> None:
    r = PerturbationRanges()
    draws = [draw_perturbation(r, seed) for seed in range(400)]

    def values(name: str) -> np.ndarray:
        return np.array([getattr(p, name) for p in draws])

    bounds = {
        "ridge_strength": (1 - r.ridge_strength, 1 + r.ridge_strength),
        "bed_timeconst": r.bed_timeconst,
        "bed_friction": r.bed_friction,
        "water_depth_m": r.water_depth,
        "imu_roll_rad": (-r.imu_tilt, r.imu_tilt),
        "imu_pitch_rad": (-r.imu_tilt, r.imu_tilt),
        "motor_speed": (1 - r.motor_speed, 1 + r.motor_speed),
        "imu_noise": r.imu_noise,
    }
    for name, (lo, hi) in bounds.items():
        v = values(name)
        assert np.all((v >= lo) & (v <= hi)), name
        # 400 uniform draws reach within 2 % of the span of each end
        assert v.min() < lo + 0.02 * (hi - lo) and v.max() > hi - 0.02 * (hi - lo), name
    assert math.isclose(r.water_depth[0], 0.040) and math.isclose(r.water_depth[1], 0.060)
    assert math.isclose(r.imu_tilt, math.radians(3.0))
    # log-uniform noise factor: as many draws below 1 as above
    assert abs(np.mean(values("imu_noise") < 1.0) - 0.5) < 0.1


@pytest.mark.sim
def test_applied_perturbation_reaches_the_model() -> None:
    p = draw_perturbation(PerturbationRanges(), 3)
    config = apply_perturbation(SHORT, p)
    sim = Simulator(config.scene_params(), imu=config.imu, randomization=config.randomization)
    m = sim.model
    nominal = SHORT.scene
    bed = m.geom("bed")
    assert bed.solref[0] == pytest.approx(nominal.bed.solref[0] * p.bed_timeconst)
    assert bed.friction[0] == pytest.approx(nominal.bed.friction * p.bed_friction)
    lobe = m.geom("wheel_left_lobe_0")
    assert lobe.friction[0] == pytest.approx(nominal.robot.wheel_friction * p.bed_friction)
    assert m.geom("water_surface").pos[2] == pytest.approx(p.water_depth_m)
    assert sim.hydro.water.depth == p.water_depth_m
    motor = nominal.robot.motor
    assert m.actuator("wheel_left_motor").ctrlrange[1] == pytest.approx(
        motor.no_load_speed * p.motor_speed
    )
    z = sim.ridge.z_joints[0]
    assert m.jnt_springyield[z] == pytest.approx(
        nominal.ridge.yield_vertical * p.ridge_strength, rel=1e-9
    )
    # the IMU site is tilted by the drawn roll and pitch relative to base_link
    expected = np.zeros(4)
    mujoco.mju_euler2Quat(expected, np.array([p.imu_roll_rad, p.imu_pitch_rad, 0.0]), "XYZ")
    np.testing.assert_allclose(m.site("imu_site").quat, expected, atol=1e-12)
    assert config.imu.accel_noise_density == pytest.approx(
        SHORT.imu.accel_noise_density * p.imu_noise
    )
    assert not config.randomization.perturb  # applied once, not again


@pytest.mark.sim
def test_perturbation_off_is_the_nominal_trial_bit_for_bit() -> None:
    """The identity perturbation and perturb=False both give the nominal trace exactly."""
    nominal = run_trial(SHORT, 21)
    assert effective_config(SHORT, 21) == (SHORT, None)
    same = run_trial(apply_perturbation(SHORT, _identity(SHORT)), 21)
    for a, b in ((nominal.imu, same.imu), (nominal.ground_truth, same.ground_truth)):
        for name in ("accel", "gyro", "angles") if a is nominal.imu else ("pos", "quat"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert nominal.parameters["perturbation"] is None and nominal.summary.perturbation == ""


@pytest.mark.sim
def test_perturbed_trial_records_its_draws_and_keeps_the_nominal_draws(tmp_path: Path) -> None:
    path = tmp_path / "p.mcap"
    summary = simulate_to_file(PERTURBED, 21, path)
    assert summary.status == "ok", summary.error
    drawn = draw_perturbation(PerturbationRanges(), 21).to_dict()
    assert json.loads(summary.perturbation) == drawn
    meta = read_trial_metadata(path)
    params = meta["parameters"]
    assert params["perturbation"] == drawn
    assert params["scene"]["water"]["depth"] == drawn["water_depth_m"]
    # the seed's nominal draws (ridge scale, pose, IMU noise stream) did not shift
    nominal = run_trial(SHORT, 21)
    assert params["ridge_scale"] == nominal.parameters["ridge_scale"]
    perturbed = run_trial(PERTURBED, 21)
    assert not np.array_equal(perturbed.imu.accel, nominal.imu.accel)
    again = run_trial(PERTURBED, 21)
    np.testing.assert_array_equal(perturbed.imu.accel, again.imu.accel)


@pytest.mark.sim
def test_perturbed_sweep_writes_the_draws_into_the_manifest(tmp_path: Path) -> None:
    spec = SweepSpec(trials_per_height={0.0: 2}, seed=3, duration_s=1.0, perturb=True)
    result = run_sweep(spec, tmp_path / "s", workers=1, progress=False)
    assert result.failed == 0, [r.summary.error for r in result.rows]
    rows = read_manifest(tmp_path / "s" / "manifest.csv")
    for row, plan in zip(rows, spec.plans(), strict=True):
        assert json.loads(row.summary.perturbation) == (
            draw_perturbation(PerturbationRanges(), plan.seed).to_dict()
        )
    record = json.loads((tmp_path / "s" / "sweep.json").read_text())
    assert record["perturb"] is True
