"""Perturbed physics: per-trial model errors beyond the per-seed randomisation
(docs/sweeps.md "Perturbed physics").

A detector tuned on the nominal tank only is not worth shipping: real paddies differ in
ridge strength, mud stiffness and friction, water depth, how the IMU is mounted, the
motors' speed and the sensor's noise.  With ``Randomization.perturb`` set, every trial
draws one :class:`Perturbation` within :class:`~paddysim.physics.params.PerturbationRanges` and
simulates the trial with it applied to its :class:`~paddysim.physics.trial_config.TrialConfig`.

Seeds: the draws come from ``numpy.random.default_rng(SeedSequence(seed,
spawn_key=(PERTURBATION_STREAM,)))``, a stream of its own beside the simulator's scene
(spawn key 0) and IMU (1) streams, so the nominal draws of a seed (ridge scale, pose, wheel
phase, IMU noise) are the same with and without perturbation, and the same seed always
draws the same perturbation.

Units: SI; factors are dimensionless multipliers of the nominal value.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from paddysim.physics.params import PerturbationRanges
from paddysim.physics.trial_config import TrialConfig
from paddysim.physics.wheel_sensors import draw_current_errors

#: Spawn key of the perturbation stream (the simulator's reset uses 0 and 1).
PERTURBATION_STREAM = 2


@dataclass(frozen=True, kw_only=True)
class Perturbation:
    """The model errors drawn for one trial.

    Attributes:
        ridge_strength: factor on both ridge yields (vertical, horizontal).
        bed_timeconst: factor on the bed's contact time constant (``BedParams.solref[0]``).
        bed_friction: factor on the lobe-bed friction (bed and wheel friction).
        water_depth_m: water depth above the bed, m (replaces ``WaterParams.depth``).
        imu_roll_rad: IMU mounting roll on the deck, rad.
        imu_pitch_rad: IMU mounting pitch on the deck, rad.
        motor_speed: factor on the motors' no-load speed.
        imu_noise: factor on the IMU white noise (accel and gyro densities, roll/pitch std).
        gear_friction: factor on the gearbox's static friction (``MotorParams.gear_friction``).
        current_offset_left, current_offset_right: current-sensor offsets, fraction of
            the stall current (``WheelSensorParams.current_offset``).
        current_gain_left, current_gain_right: current-sensor gain factors
            (``WheelSensorParams.current_gain``).

    The last five default to "no change", so a record made before they existed still
    means the same perturbation.
    """

    ridge_strength: float
    bed_timeconst: float
    bed_friction: float
    water_depth_m: float
    imu_roll_rad: float
    imu_pitch_rad: float
    motor_speed: float
    imu_noise: float
    gear_friction: float = 1.0
    current_offset_left: float = 0.0
    current_offset_right: float = 0.0
    current_gain_left: float = 1.0
    current_gain_right: float = 1.0

    def to_dict(self) -> dict[str, float]:
        """Plain dict (for the trial metadata and the sweep manifest)."""
        return asdict(self)


def draw_perturbation(ranges: PerturbationRanges, seed: int) -> Perturbation:
    """Draw the perturbation of the trial with ``seed`` (uniform within each range; the
    IMU noise factor log-uniform, so x0.5 and x2 are equally likely).

    The gearbox friction is drawn after every other draw of the perturbation stream (the
    others keep the values they had before it existed); the current-sensor errors come
    from the wheel-sensor calibration stream
    (:func:`paddysim.physics.wheel_sensors.draw_current_errors`)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(PERTURBATION_STREAM,)))
    r = ranges
    noise_lo, noise_hi = (math.log(v) for v in r.imu_noise)
    offset, gain = draw_current_errors(r.current_offset, r.current_gain, seed)
    return Perturbation(
        ridge_strength=float(1.0 + rng.uniform(-r.ridge_strength, r.ridge_strength)),
        bed_timeconst=float(rng.uniform(*r.bed_timeconst)),
        bed_friction=float(rng.uniform(*r.bed_friction)),
        water_depth_m=float(rng.uniform(*r.water_depth)),
        imu_roll_rad=float(rng.uniform(-r.imu_tilt, r.imu_tilt)),
        imu_pitch_rad=float(rng.uniform(-r.imu_tilt, r.imu_tilt)),
        motor_speed=float(1.0 + rng.uniform(-r.motor_speed, r.motor_speed)),
        imu_noise=float(math.exp(rng.uniform(noise_lo, noise_hi))),
        gear_friction=float(rng.uniform(*r.gear_friction)),  # keep last: a later draw
        current_offset_left=offset[0],
        current_offset_right=offset[1],
        current_gain_left=gain[0],
        current_gain_right=gain[1],
    )


def apply_perturbation(config: TrialConfig, p: Perturbation) -> TrialConfig:
    """``config`` with the model errors ``p`` applied (perturbation switched off in it)."""
    scene = config.scene
    ridge = replace(
        scene.ridge,
        yield_vertical=scene.ridge.yield_vertical * p.ridge_strength,
        yield_horizontal=scene.ridge.yield_horizontal * p.ridge_strength,
    )
    bed = replace(
        scene.bed,
        solref=(scene.bed.solref[0] * p.bed_timeconst, scene.bed.solref[1]),
        friction=scene.bed.friction * p.bed_friction,
    )
    robot = replace(
        scene.robot,
        wheel_friction=scene.robot.wheel_friction * p.bed_friction,
        imu_tilt=(p.imu_roll_rad, p.imu_pitch_rad),
        motor=replace(
            scene.robot.motor,
            no_load_speed=scene.robot.motor.no_load_speed * p.motor_speed,
            gear_friction=scene.robot.motor.gear_friction * p.gear_friction,
        ),
    )
    water = replace(scene.water, depth=p.water_depth_m)
    imu = replace(
        config.imu,
        accel_noise_density=config.imu.accel_noise_density * p.imu_noise,
        gyro_noise_density=config.imu.gyro_noise_density * p.imu_noise,
        roll_pitch_noise_std=config.imu.roll_pitch_noise_std * p.imu_noise,
    )
    wheel_sensors = replace(
        config.wheel_sensors,
        current_offset=(p.current_offset_left, p.current_offset_right),
        current_gain=(p.current_gain_left, p.current_gain_right),
    )
    return replace(
        config,
        scene=replace(scene, ridge=ridge, bed=bed, robot=robot, water=water),
        imu=imu,
        wheel_sensors=wheel_sensors,
        randomization=replace(config.randomization, perturb=False),
    )


def effective_config(config: TrialConfig, seed: int) -> tuple[TrialConfig, Perturbation | None]:
    """The configuration a trial really simulates, and its perturbation (None when off)."""
    if not config.randomization.perturb:
        return config, None
    p = draw_perturbation(config.randomization.perturbation, seed)
    return apply_perturbation(config, p), p
