"""Simulated wheel sensors: a quadrature encoder and a motor-current sensor per wheel.

Sampled with the IMU (20 Hz, the same time stamps): the simulator keeps the wheels' true
state at every IMU sample and :func:`measure_wheels` turns it into the readings, per
sample and wheel:

* **encoder**: an incremental quadrature encoder on the motor shaft behind the gearbox
  (``counts_per_rev`` counts per motor revolution, ``gear_ratio`` motor revolutions per
  wheel revolution).  The count is the number of encoder edges the shaft has crossed
  since the first sample: ``floor(theta / r) - floor(theta_0 / r)`` with the wheel
  angle ``theta`` (rad, MuJoCo's joint angle) and the resolution at the wheel
  ``r = 2 pi / (counts_per_rev * gear_ratio)``.  Position = count x r (rad); speed =
  count difference x r / sample interval (rad/s; 0 at the first sample).
* **current**: the motor current that carries the wheel's load torque (MuJoCo's actuator
  torque at the wheel, which includes the gearbox's friction and damping):
  ``i = gain * tau / k_t + offset * i_stall + noise`` with ``k_t = stall_torque /
  stall_current`` (N m/A at the wheel) and white Gaussian noise of ``current_noise *
  i_stall`` standard deviation.  The effort reported is ``i * k_t`` (N m): what a driver
  that knows the nominal torque constant computes.  ``gain`` and ``offset`` are 1 and 0
  in the nominal physics; the perturbed physics draws them per trial and wheel
  (:func:`draw_current_errors`).

Seeds: the sensors' random quantities come from streams of their own, beside the scene
(spawn key 0), IMU (1), perturbation (2) and run-up (3) streams:
``SeedSequence(seed, spawn_key=(WHEEL_SENSOR_STREAM, 0))`` for the per-trial offset and
gain errors, ``(WHEEL_SENSOR_STREAM, 1)`` for the per-sample current noise.  The IMU
traces and the ground truth of a trial do not depend on them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from detector.wheels import WHEEL_JOINT_NAMES, WheelChannels
from paddysim.physics.params import MotorParams
from paddysim.physics.wheel_sensor_params import WheelSensorParams

FloatArray = NDArray[np.float64]

#: Spawn key of the wheel-sensor streams (scene 0, IMU 1, perturbation 2, run-up 3).
WHEEL_SENSOR_STREAM = 4
#: Sub-keys: the per-trial calibration errors and the per-sample noise.
_CALIBRATION, _NOISE = 0, 1


def _sensor_rng(seed: int, which: int) -> np.random.Generator:
    seq = np.random.SeedSequence(seed, spawn_key=(WHEEL_SENSOR_STREAM, which))
    return np.random.default_rng(seq)


def noise_rng(seed: int) -> np.random.Generator:
    """The per-sample current-noise generator of a trial seed (its own stream)."""
    return _sensor_rng(seed, _NOISE)


def draw_current_errors(
    offset_range: float, gain_range: float, seed: int
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Per-trial current-sensor errors of ``seed``: ((offset_left, offset_right),
    (gain_left, gain_right)); offsets uniform in +-``offset_range`` (fraction of the
    stall current), gains uniform in 1 +- ``gain_range``; from the calibration stream."""
    rng = _sensor_rng(seed, _CALIBRATION)
    offset = rng.uniform(-offset_range, offset_range, size=2)
    gain = 1.0 + rng.uniform(-gain_range, gain_range, size=2)
    return (float(offset[0]), float(offset[1])), (float(gain[0]), float(gain[1]))


def measure_wheels(
    params: WheelSensorParams,
    motor: MotorParams,
    dt: float,
    angle: FloatArray,
    torque: FloatArray,
    rng: np.random.Generator,
) -> WheelChannels:
    """What the encoders and current sensors read, from the true state at each sample.

    Args:
        params: the sensors.
        motor: the motors (their stall torque sets the torque constant).
        dt: sample interval, s (the IMU's).
        angle: true wheel angles, rad, (N, 2) left and right (MuJoCo's joint angles).
        torque: true motor torques at the wheels, N m, (N, 2).
        rng: a fresh noise generator (:func:`noise_rng` of the trial seed); its draws go
            to the samples in order, so the first k samples read the same whatever N is.

    Returns the channels (position rad, velocity rad/s, effort N m; see the module
    docstring), vectorised over the samples.
    """
    angle = np.asarray(angle, dtype=float).reshape(-1, 2)
    torque = np.asarray(torque, dtype=float).reshape(-1, 2)
    res = params.resolution
    edges = np.floor(angle / res)
    counts = edges - edges[:1] if edges.shape[0] else edges
    step = np.zeros_like(counts)
    step[1:] = np.diff(counts, axis=0)
    i_stall = params.stall_current
    k_t = motor.stall_torque / i_stall  # N m / A at the wheel
    gain = np.asarray(params.current_gain, dtype=float)
    offset = np.asarray(params.current_offset, dtype=float) * i_stall
    noise = rng.normal(0.0, params.current_noise * i_stall, size=counts.shape)
    current = gain * torque / k_t + offset + noise  # A
    return WheelChannels(
        position=counts * res,
        velocity=step * (res / dt),
        effort=current * k_t,
        names=WHEEL_JOINT_NAMES,
    )


class WheelSensorStream:
    """:func:`measure_wheels` one sample at a time (the env's proprioception).

    Fed the wheels' true angle and motor torque at each IMU sample in order, it returns
    the same encoder speed and current, bit for bit, as :func:`measure_wheels` over the
    whole trial (the noise generator's draws go to the samples in the same order; a test
    checks it).

    Args:
        params: the sensors.
        motor: the motors (their stall torque sets the torque constant).
        dt: sample interval, s (the IMU's).
        seed: the trial's (simulator's) seed; the noise comes from :func:`noise_rng`.
    """

    def __init__(self, params: WheelSensorParams, motor: MotorParams, dt: float, seed: int) -> None:
        self.params = params
        self._res = params.resolution
        self._speed_per_count = params.resolution / dt
        self._k_t = motor.stall_torque / params.stall_current  # N m / A at the wheel
        self._gain = np.asarray(params.current_gain, dtype=float)
        self._offset = np.asarray(params.current_offset, dtype=float) * params.stall_current
        self._sigma = params.current_noise * params.stall_current
        self._rng = noise_rng(seed)
        self._edges0: FloatArray | None = None
        self._counts = np.zeros(2)

    @property
    def torque_constant(self) -> float:
        """k_t, N m per A at the wheel."""
        return self._k_t

    def push(self, angle: FloatArray, torque: FloatArray) -> tuple[FloatArray, FloatArray]:
        """One sample: true wheel angles (rad) and motor torques (N m), left and right.

        Returns ``(speed, current)``: encoder speed, rad/s (0 at the first sample), and the
        measured motor current, A, each shape (2,)."""
        edges = np.floor(np.asarray(angle, dtype=float) / self._res)
        if self._edges0 is None:
            self._edges0 = edges
        counts = edges - self._edges0
        speed = (counts - self._counts) * self._speed_per_count
        self._counts = counts
        noise = self._rng.normal(0.0, self._sigma, size=2)
        current = self._gain * np.asarray(torque, dtype=float) / self._k_t + self._offset + noise
        return speed, current
