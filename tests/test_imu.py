"""Tests of the HWT905 IMU model (paddysim.physics.imu)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import signal
from scipy.spatial.transform import Rotation

from paddysim.physics.imu import (
    ADC_HALF_RANGE,
    STANDARD_GRAVITY_MPS2,
    ImuModel,
    ImuParams,
    noise_bandwidth_hz,
    quat_to_rpy,
)

G = STANDARD_GRAVITY_MPS2
LEVEL = np.array([1.0, 0.0, 0.0, 0.0])

#: A model with every random term off and no quantisation (a deterministic filter).
NOISELESS = ImuParams(
    accel_noise_density=0.0,
    gyro_noise_density=0.0,
    accel_bias_std=0.0,
    gyro_bias_std=0.0,
    accel_bias_rw=0.0,
    gyro_bias_rw=0.0,
    roll_pitch_noise_std=0.0,
    yaw_offset_std=0.0,
    yaw_rw=0.0,
    quantise=False,
)


def _at_rest(n_samples: int, params: ImuParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Noiseless readings of a level sensor at rest: (accel_hi, gyro_hi, quats)."""
    m = n_samples * params.oversample
    accel = np.tile([0.0, 0.0, G], (m, 1))
    gyro = np.zeros((m, 3))
    quats = np.tile(LEVEL, (n_samples, 1))
    return accel, gyro, quats


def _wobbly(n_samples: int, params: ImuParams, rng: np.random.Generator):
    """Readings that change every input sample, and random orientations."""
    m = n_samples * params.oversample
    accel = np.array([0.0, 0.0, G]) + 2.0 * rng.standard_normal((m, 3))
    gyro = 0.5 * rng.standard_normal((m, 3))
    quats = rng.standard_normal((n_samples, 4))
    return accel, gyro, quats


def _stream(model: ImuModel, accel, gyro, quats):
    k = model.params.oversample
    return [
        model.push_block(accel[i * k : (i + 1) * k], gyro[i * k : (i + 1) * k], quats[i])
        for i in range(quats.shape[0])
    ]


def test_design_rate_gives_exact_50_ms_interval() -> None:
    params = ImuParams()
    assert params.dt_s == 0.05
    assert params.input_rate_hz == 20.0 * params.oversample
    accel, gyro, quats = _at_rest(200, params)
    batch = ImuModel(params, np.random.default_rng(1)).process(accel, gyro, quats)
    assert batch.t.shape == (200,)
    np.testing.assert_allclose(np.diff(batch.t), 0.05, rtol=0.0, atol=1e-12)
    samples = _stream(ImuModel(params, np.random.default_rng(1)), accel, gyro, quats)
    t = np.array([s.t_s for s in samples])
    assert t[0] == 0.0
    np.testing.assert_allclose(np.diff(t), 0.05, rtol=0.0, atol=1e-12)


def test_at_rest_reads_plus_g_on_z(rng: np.random.Generator) -> None:
    params = ImuParams()
    accel, gyro, quats = _at_rest(2000, params)
    batch = ImuModel(params, rng).process(accel, gyro, quats)
    mean = batch.accel.mean(axis=0)
    assert abs(mean[2] - G) < 0.05
    assert np.all(np.abs(mean[:2]) < 0.05)
    assert np.all(np.abs(batch.gyro.mean(axis=0)) < math.radians(0.5))
    assert np.all(np.abs(batch.angles[:, :2].mean(axis=0)) < math.radians(0.2))


def test_noise_bandwidth_matches_impulse_response() -> None:
    params = ImuParams()
    b, a = signal.butter(2, params.bandwidth_hz, fs=params.input_rate_hz)
    impulse = np.zeros(4000)
    impulse[0] = 1.0
    h = signal.lfilter(b, a, impulse)
    expected = 0.5 * params.input_rate_hz * np.sum(h**2) / (np.sum(b) / np.sum(a)) ** 2
    assert noise_bandwidth_hz(b, a, params.input_rate_hz) == pytest.approx(expected, rel=1e-9)
    model = ImuModel(params, np.random.default_rng(0))
    assert model.noise_bandwidth_hz == pytest.approx(expected, rel=1e-9)
    # The analog 2nd-order Butterworth's noise bandwidth is pi / (2 sqrt 2) = 1.11 x its
    # cut-off; the digital filter approaches it when the input rate is far above the cut-off
    # (at the simulator's 60 Hz the bilinear warping lowers it to 0.98 x, checked exactly above).
    fast = ImuParams(oversample=50)  # 1 kHz input, the MPU-9250's own DLPF rate
    b, a = signal.butter(2, fast.bandwidth_hz, fs=fast.input_rate_hz)
    ratio = noise_bandwidth_hz(b, a, fast.input_rate_hz) / fast.bandwidth_hz
    assert ratio == pytest.approx(math.pi / (2.0 * math.sqrt(2.0)), rel=0.01)


@pytest.mark.parametrize("quantise", [True, False])
def test_white_noise_std_matches_declared(quantise: bool, rng: np.random.Generator) -> None:
    # Bias random walk off: the series' own mean is then the (constant) bias.
    params = dataclasses.replace(
        ImuParams(), accel_bias_rw=0.0, gyro_bias_rw=0.0, quantise=quantise
    )
    accel, gyro, quats = _at_rest(40_000, params)
    model = ImuModel(params, rng)
    batch = model.process(accel, gyro, quats)
    declared = model.expected_noise_std()
    # The datasheet densities through the filter's noise bandwidth, computed here.
    bw = model.noise_bandwidth_hz
    accel_white = 300e-6 * G * math.sqrt(bw)
    gyro_white = math.radians(0.01) * math.sqrt(bw)
    if quantise:
        accel_white = math.hypot(accel_white, params.accel_lsb / math.sqrt(12.0))
        gyro_white = math.hypot(gyro_white, params.gyro_lsb / math.sqrt(12.0))
    assert declared.accel == pytest.approx(accel_white, rel=1e-12)
    assert declared.gyro == pytest.approx(gyro_white, rel=1e-12)
    # Noise well above one LSB on the accelerometer: visible through the quantiser.
    assert declared.accel > 2.0 * params.accel_lsb
    np.testing.assert_allclose(batch.accel.std(axis=0), declared.accel, rtol=0.03)
    np.testing.assert_allclose(batch.gyro.std(axis=0), declared.gyro, rtol=0.03)
    if quantise:
        assert np.all(
            np.abs(np.rint(batch.accel / params.accel_lsb) * params.accel_lsb - batch.accel) < 1e-12
        )
    else:
        unquantised = model.expected_noise_std(include_quantisation=False)
        assert unquantised.accel == declared.accel


def test_bias_random_walk_step_size(rng: np.random.Generator) -> None:
    params = dataclasses.replace(NOISELESS, accel_bias_rw=1e-3, gyro_bias_rw=1e-4, yaw_rw=1e-3)
    accel, gyro, quats = _at_rest(20_000, params)
    batch = ImuModel(params, rng).process(accel, gyro, quats)
    sqrt_dt = math.sqrt(params.dt_s)
    np.testing.assert_allclose(np.diff(batch.accel, axis=0).std(axis=0), 1e-3 * sqrt_dt, rtol=0.03)
    np.testing.assert_allclose(np.diff(batch.gyro, axis=0).std(axis=0), 1e-4 * sqrt_dt, rtol=0.03)
    assert np.diff(batch.angles[:, 2]).std() == pytest.approx(1e-3 * sqrt_dt, rel=0.03)
    assert np.all(batch.angles[:, :2] == 0.0)


def test_same_seed_same_output_different_seed_differs() -> None:
    params = ImuParams()
    data = _wobbly(300, params, np.random.default_rng(7))
    a = ImuModel(params, np.random.default_rng(11)).process(*data)
    b = ImuModel(params, np.random.default_rng(11)).process(*data)
    c = ImuModel(params, np.random.default_rng(12)).process(*data)
    for name in ("accel", "gyro", "angles"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
        assert not np.array_equal(getattr(a, name), getattr(c, name))


@pytest.mark.parametrize("quantise", [True, False])
def test_batch_equals_streaming(quantise: bool) -> None:
    params = dataclasses.replace(ImuParams(), quantise=quantise)
    accel, gyro, quats = _wobbly(400, params, np.random.default_rng(3))
    batch = ImuModel(params, np.random.default_rng(5)).process(accel, gyro, quats)
    samples = _stream(ImuModel(params, np.random.default_rng(5)), accel, gyro, quats)
    assert np.array_equal(batch.accel, np.array([s.accel for s in samples]))
    assert np.array_equal(batch.gyro, np.array([s.gyro for s in samples]))
    assert np.array_equal(batch.angles, np.array([s.angles for s in samples]))
    assert np.array_equal(batch.t, np.array([s.t_s for s in samples]))
    # Mixed: a batch, then streaming, continues the same state.
    mixed = ImuModel(params, np.random.default_rng(5))
    k = params.oversample
    first = mixed.process(accel[: 150 * k], gyro[: 150 * k], quats[:150])
    rest = _stream(mixed, accel[150 * k :], gyro[150 * k :], quats[150:])
    assert np.array_equal(np.vstack((first.accel, [s.accel for s in rest])), batch.accel)
    assert np.array_equal(np.concatenate((first.t, [s.t_s for s in rest])), batch.t)


def test_saturation_at_full_scale(rng: np.random.Generator) -> None:
    params = ImuParams()
    n = 20
    m = n * params.oversample
    accel = np.tile([20.0 * G, -20.0 * G, G], (m, 1))
    gyro = np.tile([math.radians(3000.0), math.radians(-3000.0), 0.0], (m, 1))
    batch = ImuModel(params, rng).process(accel, gyro, np.tile(LEVEL, (n, 1)))
    top = (ADC_HALF_RANGE - 1) * params.accel_lsb
    assert np.all(batch.accel[:, 0] == top)
    assert np.all(batch.accel[:, 1] == -16.0 * G)
    assert np.all(batch.gyro[:, 0] == (ADC_HALF_RANGE - 1) * params.gyro_lsb)
    assert np.all(batch.gyro[:, 1] == -math.radians(2000.0))
    unq = ImuModel(dataclasses.replace(params, quantise=False), rng).process(
        accel, gyro, np.tile(LEVEL, (n, 1))
    )
    assert np.all(unq.accel[:, 0] == 16.0 * G)
    assert np.all(unq.gyro[:, 1] == -math.radians(2000.0))


def test_band_limit_passes_slow_and_attenuates_fast_motion() -> None:
    params = NOISELESS
    n = 400
    t_in = np.arange(n * params.oversample) / params.input_rate_hz
    quats = np.tile(LEVEL, (n, 1))
    # Slow motion passes; motion near the input Nyquist rate (above the 20 Hz band) not.
    fast_hz = 0.45 * params.input_rate_hz
    for freq_hz, low, high in ((0.5, 0.98, 1.001), (fast_hz, 0.0, 0.2)):
        accel = np.zeros((t_in.size, 3))
        accel[:, 0] = np.sin(2.0 * np.pi * freq_hz * t_in)
        out = ImuModel(params, np.random.default_rng(0)).process(accel, accel, quats)
        peak = np.abs(out.accel[n // 2 :, 0]).max()
        assert low < peak < high, (freq_hz, peak)


def test_angles_follow_true_orientation(rng: np.random.Generator) -> None:
    params = ImuParams()
    accel, gyro, _ = _at_rest(2000, params)
    roll, pitch, yaw = 0.1, -0.2, 2.0
    xyzw = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat()
    quats = np.tile(np.roll(xyzw, 1), (2000, 1))
    batch = ImuModel(params, rng).process(accel, gyro, quats)
    mean = batch.angles.mean(axis=0)
    assert mean[0] == pytest.approx(roll, abs=math.radians(0.01))
    assert mean[1] == pytest.approx(pitch, abs=math.radians(0.01))
    assert mean[2] == pytest.approx(yaw, abs=math.radians(5.0))
    assert batch.angles[:, :2].std(axis=0) == pytest.approx(
        [params.roll_pitch_noise_std] * 2, rel=0.1
    )


def test_quat_to_rpy_known_rotations() -> None:
    assert np.allclose(quat_to_rpy(LEVEL), 0.0)
    half = 0.15
    about_x = [math.cos(half), math.sin(half), 0.0, 0.0]
    about_y = [math.cos(half), 0.0, math.sin(half), 0.0]
    about_z = [math.cos(-half), 0.0, 0.0, math.sin(-half)]
    np.testing.assert_allclose(quat_to_rpy(about_x), [0.3, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(quat_to_rpy(about_y), [0.0, 0.3, 0.0], atol=1e-12)
    np.testing.assert_allclose(quat_to_rpy(about_z), [0.0, 0.0, -0.3], atol=1e-12)
    # Pitch > 0 about +Y (left) is nose down: the body's X axis points below horizontal.
    nose = Rotation.from_quat(np.roll(about_y, -1)).apply([1.0, 0.0, 0.0])
    assert nose[2] < 0.0
    # Not normalised: same angles.
    np.testing.assert_allclose(quat_to_rpy(3.0 * np.array(about_y)), [0.0, 0.3, 0.0], atol=1e-12)


def test_quat_to_rpy_matches_scipy_vectorised(rng: np.random.Generator) -> None:
    ypr = np.column_stack(
        (
            rng.uniform(-np.pi, np.pi, 60),
            rng.uniform(-1.5, 1.5, 60),
            rng.uniform(-np.pi, np.pi, 60),
        )
    )
    xyzw = Rotation.from_euler("ZYX", ypr).as_quat()
    q = np.roll(xyzw, 1, axis=1).reshape(5, 12, 4)
    rpy = quat_to_rpy(q)
    assert rpy.shape == (5, 12, 3)
    np.testing.assert_allclose(rpy.reshape(60, 3), ypr[:, ::-1], atol=1e-9)


def test_bad_inputs_raise_clear_errors(rng: np.random.Generator) -> None:
    params = ImuParams()
    model = ImuModel(params, rng)
    k = params.oversample
    with pytest.raises(ValueError, match=rf"accelerometer input must have shape \({k}, 3\)"):
        model.push_block(np.zeros((k - 1, 3)), np.zeros((k, 3)), LEVEL)
    with pytest.raises(ValueError, match="quat_world_sensor"):
        model.push_block(np.zeros((k, 3)), np.zeros((k, 3)), LEVEL[:3])
    with pytest.raises(ValueError, match=rf"gyro input must have shape \({2 * k}, 3\)"):
        model.process(np.zeros((2 * k, 3)), np.zeros((k, 3)), np.tile(LEVEL, (2, 1)))
    with pytest.raises(ValueError, match="bandwidth_hz"):
        ImuParams(bandwidth_hz=0.6 * params.input_rate_hz)
    with pytest.raises(ValueError, match="oversample"):
        ImuParams(oversample=0)
    with pytest.raises(ValueError, match="accel_noise_density"):
        ImuParams(accel_noise_density=-1.0)
