"""Tests of the continuous-discrete EKF (detector.estimation.ekf)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.stats import chi2

from _synthetic import collision_trace
from detector.estimation.ekf import EkfConfig, estimate, initial_state, predict, step, update
from detector.estimation.model import IBETA, ModelParams, measurements_from_arrays
from detector.estimation.synthetic import motor_profile, simulate_model

DT = 0.05


def _square_wave_motor(n: int, period_s: float = 6.0) -> np.ndarray:
    """Motor on for the second half of every period: persistently exciting drive input."""
    t = DT * np.arange(n)
    return ((t // (period_s / 2.0)) % 2 == 1).astype(float)


@pytest.mark.parametrize("use_gyro", [False, True])
def test_nees_within_95_percent_band(use_gyro: bool) -> None:
    # Data from the filter's own model (q_beta = 0.01 1/s^3 keeps the true beta's
    # random walk small, so c + beta stays positive; q_a = 5e-3 m^2/s^5: with a much
    # quieter drive the EKF's linearisation along the weakly observable (v, beta)
    # direction shows, see docs/detector.md). NEES averaged over 20 Monte Carlo
    # runs; its 95 % band is chi2(6 M) / M. Requirement: >= 90 % of samples.
    params = ModelParams(q_beta=0.01, q_a=5e-3)
    n, runs = 360, 20
    u = _square_wave_motor(n)
    sims = simulate_model(params, np.random.default_rng(7), u=u, n_runs=runs)
    config = EkfConfig(params=params, dt=DT, use_gyro=use_gyro)
    nees = np.empty((runs, n))
    for r, sim in enumerate(sims):
        y = measurements_from_arrays(sim.trace.accel, sim.trace.gyro, use_gyro=use_gyro)
        state = initial_state(config)
        for k in range(n):
            state = step(state, y[k], u[k])
            err = sim.z[k] - state.x
            nees[r, k] = err @ np.linalg.solve(state.P, err)
    lo, hi = chi2.ppf([0.025, 0.975], 6 * runs) / runs
    mean_nees = nees.mean(axis=0)
    inside = np.mean((mean_nees > lo) & (mean_nees < hi))
    assert inside >= 0.90, f"averaged NEES inside its 95 % band for only {inside:.1%}"


def test_nis_matches_measurement_dimension() -> None:
    params = ModelParams(q_beta=0.01)
    u = _square_wave_motor(400)
    sims = simulate_model(params, np.random.default_rng(3), u=u, n_runs=5)
    nis = []
    for sim in sims:
        y = measurements_from_arrays(sim.trace.accel, sim.trace.gyro)
        nis.append(estimate(y, u, DT, params).nis)
    assert np.mean(nis) == pytest.approx(2.0, rel=0.1)


def test_beta_step_is_tracked() -> None:
    # Truth and filter share the model (drive noise q_a = 5e-4, pitch noise 1e-3);
    # the true beta steps from 0 to 3 1/s at 8 s while driving. The mean estimate over
    # [t_c + 2 s, t_c + 4 s], averaged over 8 runs, must be within 20 % of the step.
    # (Single runs scatter by about 25 %: v and beta are only separated by the drive
    # transients; see docs/detector.md, observability.)
    params = replace(ModelParams(), q_a=5e-4, q_theta=1e-3, q_beta=1.0)
    step_size, t_c = 3.0, 8.0
    means = []
    for seed in range(8):
        sim = collision_trace(
            np.random.default_rng(seed),
            t_c=t_c,
            beta_step=step_size,
            params=params,
            pitch_amplitude=0.0,
            surge_amplitude=0.0,
            drive_noise_scale=1.0,
        )
        tr = sim.trace
        y = measurements_from_arrays(tr.accel, tr.gyro, use_gyro=True)
        est = estimate(y, tr.motor, tr.dt, params, use_gyro=True)
        window = (tr.t >= t_c + 2.0) & (tr.t < t_c + 4.0)
        means.append(est.beta[window].mean())
        before = (tr.t >= 4.0) & (tr.t < t_c)
        assert est.beta[window].mean() > est.beta[before].mean()
    assert np.mean(means) == pytest.approx(step_size, rel=0.2)


@pytest.mark.heavy
def test_one_hour_keeps_covariance_symmetric_positive_definite() -> None:
    params = ModelParams()
    n = 72_000
    u = _square_wave_motor(n, period_s=20.0)
    (sim,) = simulate_model(replace(params, q_beta=0.0), np.random.default_rng(11), u=u, n_sub=1)
    config = EkfConfig(params=params, dt=DT)
    y = measurements_from_arrays(sim.trace.accel, sim.trace.gyro)
    state = initial_state(config)
    min_eig = np.inf
    for k in range(n):
        state = step(state, y[k], u[k])
        if k % 1000 == 999:
            assert np.array_equal(state.P, state.P.T)
            min_eig = min(min_eig, np.linalg.eigvalsh(state.P).min())
            np.linalg.cholesky(state.P)  # raises if not positive definite
    assert min_eig > 0.0
    assert np.all(np.isfinite(state.x))


@pytest.mark.parametrize("use_gyro,use_angle", [(False, False), (True, False), (True, True)])
def test_batch_and_sample_by_sample_are_identical(use_gyro: bool, use_angle: bool) -> None:
    sim = collision_trace(np.random.default_rng(5))
    tr = sim.trace
    kw = {"use_gyro": use_gyro, "use_angle": use_angle}
    y = measurements_from_arrays(tr.accel, tr.gyro, tr.angles, **kw)
    params = ModelParams(beta_nonnegative=True)
    batch = estimate(y, tr.motor, tr.dt, params, **kw)
    config = EkfConfig(params=params, dt=tr.dt, **kw)
    state = initial_state(config)
    xs, pd, innov, nis = [], [], [], []
    for k in range(tr.n):
        state = step(state, y[k], float(tr.motor[k]))
        xs.append(state.x)
        pd.append(np.diagonal(state.P))
        innov.append(state.innovation)
        nis.append(state.nis)
    assert np.array_equal(batch.x, np.array(xs))
    assert np.array_equal(batch.P_diag, np.array(pd))
    assert np.array_equal(batch.innovations, np.array(innov))
    assert np.array_equal(batch.nis, np.array(nis))


def test_predict_then_update_equals_step_and_does_not_mutate() -> None:
    config = EkfConfig(params=ModelParams(), dt=DT)
    s0 = update(initial_state(config), np.array([0.01, 9.8]), u=1.0)
    x_before, P_before = s0.x.copy(), s0.P.copy()
    prior = predict(s0)
    assert prior.is_prior and prior.t == pytest.approx(DT)
    a = update(prior, np.array([0.02, 9.81]), u=1.0)
    b = step(s0, np.array([0.02, 9.81]), 1.0)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.P, b.P)
    assert np.array_equal(s0.x, x_before) and np.array_equal(s0.P, P_before)


def test_beta_projection_keeps_beta_nonnegative() -> None:
    sim = collision_trace(np.random.default_rng(2), t_c=None)
    tr = sim.trace
    y = measurements_from_arrays(tr.accel, tr.gyro)
    free = estimate(y, tr.motor, tr.dt, ModelParams())
    projected = estimate(y, tr.motor, tr.dt, ModelParams(beta_nonnegative=True))
    assert free.x[:, IBETA].min() < 0.0  # the unconstrained estimate does dip below 0
    assert projected.x[:, IBETA].min() >= 0.0


def test_bad_input_is_rejected() -> None:
    params = ModelParams()
    u = motor_profile(10)
    with pytest.raises(ValueError, match="shape"):
        estimate(np.zeros((10, 3)), u, DT, params)
    y = np.zeros((10, 2))
    y[3, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        estimate(y, u, DT, params)
    with pytest.raises(ValueError, match="dt"):
        EkfConfig(params=params, dt=0.0)


def test_stiff_drive_gets_more_rk4_substeps() -> None:
    # 1/tau = 50 1/s at 20 Hz: one RK4 step would have |lambda| h = 2.5 (near RK4's
    # stability limit 2.8); the automatic choice keeps |lambda| h <= 0.5.
    stiff = ModelParams(tau=0.02)
    assert EkfConfig(params=ModelParams(), dt=DT).steps == 1
    assert EkfConfig(params=stiff, dt=DT).steps == 5
    sim = collision_trace(np.random.default_rng(4), params=stiff)
    tr = sim.trace
    est = estimate(measurements_from_arrays(tr.accel, tr.gyro), tr.motor, tr.dt, stiff)
    assert np.all(np.isfinite(est.x)) and np.all(np.isfinite(est.nis))


@pytest.mark.parametrize("use_gyro", [False, True])
def test_inlined_equations_match_the_model(use_gyro: bool) -> None:
    """ekf.py inlines f, F, h and H for speed: one predict and one update must equal a
    textbook RK4 of model.dynamics / dynamics_jacobian and the update built from
    model.observe / observe_jacobian / measurement_noise."""
    from detector.estimation.model import (
        dynamics,
        dynamics_jacobian,
        measurement_noise,
        observe,
        observe_jacobian,
        process_noise,
    )

    p = ModelParams(tau=0.3, c=0.8, zeta_p=0.15)
    config = EkfConfig(params=p, dt=0.05, use_gyro=use_gyro, n_substeps=2)
    rng = np.random.default_rng(11)
    x0 = np.array([0.08, -0.2, 0.1, 0.05, -0.3, 1.5])
    A = rng.standard_normal((6, 6))
    P0 = A @ A.T * 1e-3 + np.eye(6) * 1e-4
    state = replace(initial_state(config), x=x0, P=P0, u=1.0, is_prior=False)

    def rates(x, P):
        F = dynamics_jacobian(x, p)
        return dynamics(x, 1.0, p), F @ P + P @ F.T + process_noise(p)

    x, P = x0.copy(), P0.copy()
    h = 0.05 / 2
    for _ in range(2):
        k1 = rates(x, P)
        k2 = rates(x + 0.5 * h * k1[0], P + 0.5 * h * k1[1])
        k3 = rates(x + 0.5 * h * k2[0], P + 0.5 * h * k2[1])
        k4 = rates(x + h * k3[0], P + h * k3[1])
        x = x + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        P = P + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    prior = predict(state)
    np.testing.assert_allclose(prior.x, x, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(prior.P, 0.5 * (P + P.T), rtol=1e-10, atol=1e-14)

    y = observe(x, p, use_gyro=use_gyro) + rng.normal(0.0, 0.05, config.m)
    H = observe_jacobian(x, p, use_gyro=use_gyro)
    S = H @ prior.P @ H.T + measurement_noise(p, use_gyro=use_gyro)
    K = prior.P @ H.T @ np.linalg.inv(S)
    e = y - observe(x, p, use_gyro=use_gyro)
    post = update(prior, y)
    np.testing.assert_allclose(post.innovation, e, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(post.S, S, rtol=1e-10)
    np.testing.assert_allclose(post.x, prior.x + K @ e, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(post.P, (np.eye(6) - K @ H) @ prior.P, rtol=1e-6, atol=1e-10)
