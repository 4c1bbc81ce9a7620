"""Tests of the estimator's robot model: signs, rest readings, analytic Jacobians."""

from __future__ import annotations

import math

import numpy as np
import pytest

from detector.estimation.model import (
    IAX,
    IBETA,
    IOMEGA,
    ITHETA,
    IV,
    ModelParams,
    dynamics,
    dynamics_jacobian,
    measurements_from_arrays,
    observe,
    observe_jacobian,
)


def _fd_jacobian(fun, z: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """Central finite differences of fun at z, shape (len(fun(z)), len(z))."""
    cols = []
    for i in range(z.size):
        step = eps * max(1.0, abs(z[i]))
        zp, zm = z.copy(), z.copy()
        zp[i] += step
        zm[i] -= step
        cols.append((fun(zp) - fun(zm)) / (2.0 * step))
    return np.column_stack(cols)


def _random_states(rng: np.random.Generator, n: int) -> np.ndarray:
    scale = np.array([0.15, 0.3, 0.3, 0.3, 1.0, 3.0])
    return scale * rng.standard_normal((n, 6))


def test_level_robot_at_rest_reads_plus_g_on_z() -> None:
    p = ModelParams()
    y = observe(np.zeros(6), p, use_gyro=True, use_angle=True)
    np.testing.assert_allclose(y, [0.0, p.g, 0.0, 0.0], atol=1e-15)


def test_nose_down_pitch_gives_negative_x_reading() -> None:
    # theta > 0 is nose down about Y (left): X' points below the horizon, so the
    # specific force (pointing up) has a negative X' component -g sin(theta).
    p = ModelParams()
    z = np.zeros(6)
    z[ITHETA] = 0.1
    y = observe(z, p)
    assert y[0] == pytest.approx(-p.g * math.sin(0.1), rel=1e-12)
    assert y[1] == pytest.approx(p.g * math.cos(0.1), rel=1e-12)


def test_forward_acceleration_reads_positive_on_x() -> None:
    p = ModelParams()
    z = np.zeros(6)
    z[IAX] = 0.5
    assert observe(z, p)[0] == pytest.approx(0.5)


def test_drive_steady_state_speed_is_b_over_c_plus_beta() -> None:
    p = ModelParams()
    for beta in (0.0, 2.0):
        z = np.zeros(6)
        z[IV] = p.b / (p.c + beta)
        z[IBETA] = beta
        np.testing.assert_allclose(dynamics(z, 1.0, p), np.zeros(6), atol=1e-15)


@pytest.mark.parametrize("use_gyro,use_angle", [(False, False), (True, False), (True, True)])
def test_observation_jacobian_matches_finite_differences(
    rng: np.random.Generator, use_gyro: bool, use_angle: bool
) -> None:
    p = ModelParams()
    for z in _random_states(rng, 20):
        H = observe_jacobian(z, p, use_gyro=use_gyro, use_angle=use_angle)
        H_fd = _fd_jacobian(lambda s: observe(s, p, use_gyro=use_gyro, use_angle=use_angle), z)
        scale = max(np.abs(H).max(), 1e-12)
        assert np.abs(H - H_fd).max() / scale < 1e-6


def test_dynamics_jacobian_matches_finite_differences(rng: np.random.Generator) -> None:
    p = ModelParams()
    for z in _random_states(rng, 20):
        for u in (0.0, 1.0):
            F = dynamics_jacobian(z, p)
            F_fd = _fd_jacobian(lambda s, u=u: dynamics(s, u, p), z)
            scale = np.abs(F).max()
            assert np.abs(F - F_fd).max() / scale < 1e-6


def test_pitch_oscillator_frequency_is_omega_p() -> None:
    p = ModelParams(zeta_p=0.0)
    F = dynamics_jacobian(np.zeros(6), p)
    block = F[np.ix_([ITHETA, IOMEGA], [ITHETA, IOMEGA])]
    eig = np.linalg.eigvals(block)
    np.testing.assert_allclose(np.sort(np.abs(eig.imag)), [p.omega_p, p.omega_p], rtol=1e-12)


def test_measurements_pick_x_z_and_pitch_rate_columns() -> None:
    accel = np.array([[1.0, 2.0, 3.0]])
    gyro = np.array([[4.0, 5.0, 6.0]])
    angles = np.array([[7.0, 8.0, 9.0]])
    y = measurements_from_arrays(accel, gyro, angles, use_gyro=True, use_angle=True)
    np.testing.assert_array_equal(y, [[1.0, 3.0, 5.0, 8.0]])
    with pytest.raises(ValueError, match="fused angles"):
        measurements_from_arrays(accel, gyro, None, use_angle=True)


@pytest.mark.parametrize("field", ["tau", "c", "omega_p", "r_accel"])
def test_params_reject_nonpositive_values(field: str) -> None:
    with pytest.raises(ValueError, match=field):
        ModelParams(**{field: 0.0})


def test_local_observability_misses_the_speed_beta_direction() -> None:
    # At any state the drive model sees only (c + beta) v: the direction
    # (dv, dbeta) = (v, -(c + beta)) leaves da_x/dt unchanged and stays constant,
    # so the local observability matrix has rank 5 (docs/detector.md).
    from detector.estimation.model import observability

    p = ModelParams()
    x = np.zeros((40, 6))
    x[:, IV] = 0.08
    x[:, IBETA] = 0.5
    rep = observability(x, 0.05, p)
    assert np.all(rep.rank == 5)
    # the Gramian's weakest direction is mostly beta (scaled by sqrt(p0_diag))
    assert np.all(np.abs(rep.weakest[:, 0, IBETA]) > 0.9)


def test_gyro_adds_information_on_the_weakest_direction() -> None:
    from detector.estimation.model import observability

    p = ModelParams()
    t = 0.05 * np.arange(80)
    x = np.zeros((80, 6))
    x[:, IV] = 0.05 + 0.05 * np.sin(t)  # a speed that changes: beta becomes observable
    x[:, IAX] = 0.05 * np.cos(t)
    x[:, ITHETA] = 0.01 * np.sin(8.0 * t)
    acc = observability(x, 0.05, p, stride=20)
    gyr = observability(x, 0.05, p, use_gyro=True, stride=20)
    assert np.all(acc.gramian_eigs[:, 0] > 0.0)
    assert np.all(gyr.gramian_eigs[:, 0] > acc.gramian_eigs[:, 0])
