"""Model of the WitMotion HWT905-TTL (MPU-9250) IMU: noiseless readings in, 20 Hz samples out.

The simulator (:mod:`paddysim.physics.simulator`) gives it noiseless inputs at the
sensor site, in the sensor frame X'-Y'-Z', at the input rate ``rate_hz * oversample``:
the block-mean specific force (REP-145 sign: +g on Z' at rest; from the change of the
site's velocity over the block) and the gyro rate, and the sensor's true orientation in
the world frame W (REP-103).  :class:`ImuModel` turns them into what the HWT905 reports:

1. band-limit: a causal digital Butterworth low-pass at the input rate, run with
   state across calls (the sensor's configurable bandwidth, default 20 Hz);
2. sample: the last filtered value of each block of ``oversample`` inputs;
3. error terms: turn-on bias + bias random walk + white noise;
4. saturate at full scale and quantise to the 16-bit output registers;
5. fused angles: roll/pitch from the true orientation plus white noise, yaw plus a
   turn-on offset and a random walk (the sensor's own fusion is not re-implemented).

White noise at the output (a derivation, checked by ``tests/test_imu.py``): a sensor
white-noise density N (one-sided, units/sqrt(Hz)) seen through a low-pass filter
H of unit DC gain has variance ``N^2 * B_n`` with the equivalent noise bandwidth
``B_n = (f_in / 2) * sum_k h[k]^2`` (one-sided, Hz; h the filter's impulse response at
the input rate f_in, Parseval).  Taking every ``oversample``-th value does not change
the variance (it only aliases the spectrum), so the per-axis output std before
quantisation is ``N * sqrt(B_n)``; ``sum h^2`` is computed exactly from the filter's
state-space form with a discrete Lyapunov equation.  The noise is added after the
filter, one independent draw per output sample: the band-limited noise's correlation
time (about 1 / (2 pi B) = 8 ms at 20 Hz) is far below the 50 ms output interval, so
the neglected sample-to-sample correlation is small.

Quantisation: the accelerometer's LSB is 16 g / 32768 = 0.49 mg = 4.8e-3 m/s^2, the
20 Hz white noise 300 ug/sqrt(Hz) * sqrt(22 Hz) = 1.4 mg, about 3 LSB; the gyro's LSB is
0.061 deg/s and its noise about 0.047 deg/s = 0.77 LSB.  For Gaussian noise of at
least about half an LSB the rounding error is uniform and independent of the signal
to within 1e-5 (Widrow's quantisation theorem), so it adds ``LSB^2 / 12`` variance;
:meth:`ImuModel.expected_noise_std` declares that total (or the noise before
quantisation with ``include_quantisation=False``, or with ``ImuParams.quantise=False``).

Units: SI throughout (m/s^2, rad/s, rad, s); datasheet units only in the comments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy import linalg, signal

from detector.trace import FloatArray
from paddysim.physics import kernels
from paddysim.physics.imu_params import (  # noqa: F401 (re-exported: the model's parameters)
    ADC_HALF_RANGE,
    MAX_FILTER_ORDER,
    STANDARD_GRAVITY_MPS2,
    ImuParams,
)

# Output channels: accel X'Y'Z' (0-2), gyro X'Y'Z' (3-5), roll, pitch, yaw (6-8).  The
# error on each channel is white noise plus a random walk (bias), so each output sample
# draws 2 x 9 standard normals, white then walk steps, in both the streaming and the
# batch path; channels without a term get a zero std.
_N_CHANNELS = 9
_ROLL, _PITCH, _YAW = 6, 7, 8
# Turn-on draws (once, in the constructor): accel bias (3), gyro bias (3), yaw offset (1).
_N_TURN_ON = 7


@dataclass(frozen=True, kw_only=True)
class ImuSample:
    """One output sample of the IMU.

    Attributes:
        t_s: sample time, s: ``index * dt`` (index 0 is the first sample after the
            first input block; the caller adds its own time origin).
        accel: specific force in the sensor frame X'-Y'-Z', m/s^2, shape (3,).
        gyro: angular rate in the sensor frame, rad/s, shape (3,).
        angles: fused roll, pitch, yaw, rad, shape (3,) (ZYX Euler, REP-103; roll and
            yaw in [-pi, pi), pitch in [-pi/2, pi/2]).
    """

    t_s: float
    accel: FloatArray
    gyro: FloatArray
    angles: FloatArray


@dataclass(frozen=True, kw_only=True)
class ImuBatch:
    """Many output samples (the batch form of :class:`ImuSample`).

    Attributes:
        t: sample times, s, shape (N,).
        accel: specific force in the sensor frame, m/s^2, (N, 3).
        gyro: angular rate in the sensor frame, rad/s, (N, 3).
        angles: fused roll, pitch, yaw, rad, (N, 3).
    """

    t: FloatArray
    accel: FloatArray
    gyro: FloatArray
    angles: FloatArray


@dataclass(frozen=True, kw_only=True)
class NoiseStd:
    """Per-axis white-noise standard deviation at the output (bias excluded).

    Attributes:
        accel: accelerometer, m/s^2.
        gyro: gyro, rad/s.
    """

    accel: float
    gyro: float


def quat_to_rpy(q: ArrayLike) -> FloatArray:
    """Roll, pitch, yaw of unit quaternions (ZYX Euler angles, REP-103).

    Args:
        q: quaternions (w, x, y, z), shape (..., 4), rotating the body frame into the
            world frame (W <- body); normalised here.

    Returns:
        Array of shape (..., 3): roll about X, pitch about Y, yaw about Z, rad, with
        R = Rz(yaw) Ry(pitch) Rx(roll).  Pitch > 0 is nose down (a positive rotation
        about +Y, the robot's left, turns +X towards -Z).  Roll and yaw in [-pi, pi],
        pitch in [-pi/2, pi/2].
    """
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise ValueError(f"quaternions must have shape (..., 4), got {q.shape}")
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    ww, xx, yy, zz = w * w, x * x, y * y, z * z
    rpy = np.empty((*q.shape[:-1], 3))
    # Rotation-matrix entries of q / |q| (arctan2 is scale-free; only pitch needs |q|^2).
    rpy[..., 0] = np.arctan2(2.0 * (w * x + y * z), ww - xx - yy + zz)
    sin_pitch = 2.0 * (w * y - z * x) / (ww + xx + yy + zz)
    rpy[..., 1] = np.arcsin(np.minimum(np.maximum(sin_pitch, -1.0), 1.0))
    rpy[..., 2] = np.arctan2(2.0 * (w * z + x * y), ww + xx - yy - zz)
    return rpy


def noise_bandwidth_hz(b: FloatArray, a: FloatArray, fs_hz: float) -> float:
    """Equivalent noise bandwidth of a digital filter relative to its DC gain, Hz.

    ``B_n = (fs / 2) * sum_k h[k]^2 / H(1)^2`` (one-sided), with ``sum h^2`` from the
    steady-state covariance P of the filter's state-space form (A, B, C, D) driven by
    unit white noise: ``P = A P A^T + B B^T`` and ``sum h^2 = C P C^T + D^2``.

    Args:
        b, a: numerator and denominator of the transfer function in z^-1.
        fs_hz: the rate the filter runs at, Hz.
    """
    A, B, C, D = signal.tf2ss(b, a)
    P = linalg.solve_discrete_lyapunov(A, B @ B.T)
    energy = float((C @ P @ C.T).item() + D.item() ** 2)
    dc_gain = float(np.sum(b) / np.sum(a))
    return 0.5 * fs_hz * energy / dc_gain**2


def _wrap_pi(angle: FloatArray) -> FloatArray:
    """Wrap angles to [-pi, pi), rad."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


class ImuModel:
    """Stateful, causal model of the HWT905-TTL (see the module docstring).

    Streaming: call :meth:`push_block` once per output sample with the ``oversample``
    noiseless readings taken since the previous sample.  Batch: :meth:`process` does
    the same for many samples at once and gives bit-identical output for the same
    generator seed (the two can be mixed: both continue the same state).

    Args:
        params: the model's parameters.
        rng: the only source of randomness (turn-on bias and yaw offset are drawn here,
            noise at every sample).
        compiled: run :meth:`push_inputs` with the numba kernel of
            :mod:`paddysim.physics.kernels` (bit-identical samples); None = when available.
    """

    def __init__(
        self, params: ImuParams, rng: np.random.Generator, *, compiled: bool | None = None
    ) -> None:
        if compiled is None:
            compiled = kernels.AVAILABLE
        elif compiled and not kernels.AVAILABLE:
            raise ValueError("the compiled IMU model needs numba (pip install paddysim[fast])")
        self.compiled = compiled
        self.params = params
        self._rng = rng
        p = params
        # Transfer-function form run by lfilter: a quarter of sosfilt's per-call cost at
        # 10 samples per call, and well conditioned at the low orders allowed (<= 4).
        self._b, self._a = signal.butter(
            p.filter_order, p.bandwidth_hz, btype="low", fs=p.input_rate_hz, output="ba"
        )
        self._zi_unit = signal.lfilter_zi(self._b, self._a)  # (order,), unit-step state
        self._zi: FloatArray | None = None  # filter state, (order, 6)
        self._noise_bw_hz = noise_bandwidth_hz(self._b, self._a, p.input_rate_hz)
        sqrt_bw = math.sqrt(self._noise_bw_hz)
        sqrt_dt = math.sqrt(p.dt_s)
        three = np.ones(3)
        self._lsb = np.concatenate((p.accel_lsb * three, p.gyro_lsb * three, p.angle_lsb * three))
        self._full_scale = self._lsb * ADC_HALF_RANGE  # (9,)
        white_std = np.concatenate(
            (
                p.accel_noise_density * sqrt_bw * three,
                p.gyro_noise_density * sqrt_bw * three,
                [p.roll_pitch_noise_std, p.roll_pitch_noise_std, 0.0],
            )
        )
        walk_step_std = np.concatenate(
            (
                p.accel_bias_rw * sqrt_dt * three,
                p.gyro_bias_rw * sqrt_dt * three,
                [0.0, 0.0, p.yaw_rw * sqrt_dt],
            )
        )
        self._draw_std = np.concatenate((white_std, walk_step_std))  # (18,)
        # Random-walk state (the bias of each channel): accel and gyro turn-on bias,
        # roll 0, pitch 0, yaw turn-on offset.
        turn_on = rng.standard_normal(_N_TURN_ON)
        self._walk = np.zeros(_N_CHANNELS)
        self._walk[0:3] = turn_on[0:3] * p.accel_bias_std
        self._walk[3:6] = turn_on[3:6] * p.gyro_bias_std
        self._walk[_YAW] = turn_on[6] * p.yaw_offset_std
        self._index = 0  # index of the next output sample

    @property
    def noise_bandwidth_hz(self) -> float:
        """Equivalent noise bandwidth of the band-limit filter, Hz (one-sided)."""
        return self._noise_bw_hz

    @property
    def bias(self) -> FloatArray:
        """Current accelerometer (m/s^2) and gyro (rad/s) bias, shape (6,) (a copy)."""
        return self._walk[:6].copy()

    def expected_noise_std(self, *, include_quantisation: bool = True) -> NoiseStd:
        """Per-axis white-noise std at the output that this model promises.

        ``N * sqrt(B_n)`` (module docstring), plus ``LSB^2 / 12`` in variance when the
        model quantises and ``include_quantisation`` is True.  Bias and bias random walk
        are not included.
        """
        p = self.params
        accel = p.accel_noise_density * math.sqrt(self._noise_bw_hz)
        gyro = p.gyro_noise_density * math.sqrt(self._noise_bw_hz)
        if p.quantise and include_quantisation:
            accel = math.sqrt(accel**2 + p.accel_lsb**2 / 12.0)
            gyro = math.sqrt(gyro**2 + p.gyro_lsb**2 / 12.0)
        return NoiseStd(accel=accel, gyro=gyro)

    def push_block(
        self, accel_true: ArrayLike, gyro_true: ArrayLike, quat_world_sensor: ArrayLike
    ) -> ImuSample:
        """Produce the next output sample from one block of noiseless readings.

        Args:
            accel_true: specific force at the sensor site in the sensor frame, m/s^2,
                shape (oversample, 3), oldest first.
            gyro_true: angular rate in the sensor frame, rad/s, (oversample, 3).
            quat_world_sensor: the sensor's orientation (w, x, y, z), W <- sensor, at the
                output sample time (the last input reading), shape (4,).
        """
        k = self.params.oversample
        x = self._stack_inputs(accel_true, gyro_true, k)
        quat = np.asarray(quat_world_sensor, dtype=np.float64)
        if quat.shape != (4,):
            raise ValueError(f"quat_world_sensor must have shape (4,), got {quat.shape}")
        return self.push_inputs(x, quat)

    def push_inputs(self, inputs: FloatArray, quat_world_sensor: FloatArray) -> ImuSample:
        """:meth:`push_block` without the input checks (the simulator's per-sample call).

        Args:
            inputs: (oversample, 6) float64 [accel m/s^2, gyro rad/s], sensor frame.
            quat_world_sensor: (4,) float64 (w, x, y, z), W <- sensor.
        """
        if not self.compiled:
            out = self._emit(self._filter(inputs)[-1:], quat_world_sensor[None, :])
            return ImuSample(
                t_s=float(out.t[0]), accel=out.accel[0], gyro=out.gyro[0], angles=out.angles[0]
            )
        if self._zi is None:  # as _filter: start in steady state at the first reading
            self._zi = self._zi_unit[:, None] * inputs[0]
        draws = self._rng.standard_normal((1, 2 * _N_CHANNELS))
        meas = np.empty(_N_CHANNELS)
        kernels.imu_sample(
            inputs,
            self._zi,
            self._b,
            self._a,
            draws[0],
            self._draw_std,
            self._walk,
            quat_world_sensor,
            self._lsb,
            self._full_scale,
            self.params.quantise,
            float(ADC_HALF_RANGE),
            meas,
        )
        t_s = float(self._index * self.params.dt_s)
        self._index += 1
        return ImuSample(t_s=t_s, accel=meas[0:3], gyro=meas[3:6], angles=meas[6:9])

    def process(self, accel_hi: ArrayLike, gyro_hi: ArrayLike, quat_samples: ArrayLike) -> ImuBatch:
        """Batch form of :meth:`push_block`: N output samples from N blocks at once.

        Args:
            accel_hi: specific force in the sensor frame, m/s^2, (N * oversample, 3).
            gyro_hi: angular rate in the sensor frame, rad/s, (N * oversample, 3).
            quat_samples: sensor orientation (w, x, y, z), W <- sensor, at each output
                sample time, (N, 4).
        """
        quat = np.asarray(quat_samples, dtype=np.float64)
        if quat.ndim != 2 or quat.shape[1] != 4:
            raise ValueError(f"quat_samples must have shape (N, 4), got {quat.shape}")
        n = quat.shape[0]
        k = self.params.oversample
        x = self._stack_inputs(accel_hi, gyro_hi, n * k)
        return self._emit(self._filter(x)[k - 1 :: k], quat)

    # -- internals -------------------------------------------------------------------

    @staticmethod
    def _stack_inputs(accel: ArrayLike, gyro: ArrayLike, rows: int) -> FloatArray:
        """Check shapes and return the (rows, 6) input array [accel, gyro]."""
        a = np.asarray(accel, dtype=np.float64)
        g = np.asarray(gyro, dtype=np.float64)
        if a.shape != (rows, 3):
            raise ValueError(f"accelerometer input must have shape ({rows}, 3), got {a.shape}")
        if g.shape != (rows, 3):
            raise ValueError(f"gyro input must have shape ({rows}, 3), got {g.shape}")
        return np.concatenate((a, g), axis=1)

    def _filter(self, x: FloatArray) -> FloatArray:
        """Run the band-limit filter over (M, 6) inputs, carrying its state."""
        if self._zi is None:  # start in steady state at the first reading: no start-up step
            self._zi = self._zi_unit[:, None] * x[0]
        y, self._zi = signal.lfilter(self._b, self._a, x, axis=0, zi=self._zi)
        return y

    def _emit(self, y: FloatArray, quat: FloatArray) -> ImuBatch:
        """Add error terms, saturate and quantise n filtered samples; advance the clock.

        Args:
            y: filtered readings at the sample times, (n, 6) [accel m/s^2, gyro rad/s].
            quat: true sensor orientation at the sample times, (n, 4).
        """
        p = self.params
        n = y.shape[0]
        scaled = self._rng.standard_normal((n, 2 * _N_CHANNELS)) * self._draw_std
        # Bias random walk: b_i = b_{i-1} + sigma_rw sqrt(dt) w_i; the running sum adds in order,
        # so one sample at a time and many at once give bit-identical sums.
        walk = np.add.accumulate(
            np.concatenate((self._walk[None, :], scaled[:, _N_CHANNELS:])), axis=0
        )
        self._walk = walk[-1]
        meas = walk[1:] + scaled[:, :_N_CHANNELS]  # (n, 9) errors, then add the truth
        meas[:, :6] += y
        meas[:, 6:] += quat_to_rpy(quat)
        meas[:, _ROLL :: _YAW - _ROLL] = _wrap_pi(meas[:, _ROLL :: _YAW - _ROLL])  # roll, yaw
        meas[:, _PITCH] = np.minimum(np.maximum(meas[:, _PITCH], -0.5 * np.pi), 0.5 * np.pi)
        if p.quantise:  # saturating 16-bit registers
            counts = np.rint(meas / self._lsb)
            meas = np.minimum(np.maximum(counts, -ADC_HALF_RANGE), ADC_HALF_RANGE - 1) * self._lsb
        else:
            meas = np.minimum(np.maximum(meas, -self._full_scale), self._full_scale)
        t = (self._index + np.arange(n)) * p.dt_s
        self._index += n
        return ImuBatch(t=t, accel=meas[:, 0:3], gyro=meas[:, 3:6], angles=meas[:, 6:9])
