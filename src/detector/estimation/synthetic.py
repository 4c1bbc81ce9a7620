"""Synthetic IMU traces from the estimator's own model, for the detector's tests and
benchmarks (not the simulator).

Two generators, both driven by an explicit seeded ``numpy.random.Generator``:

* :func:`simulate_model` draws a trajectory from the estimator's own stochastic model
  (``detector.estimation.model``) with known noise, for filter-consistency tests (NEES).
* :func:`collision_trace` builds the paper's scenario: motor on from 2 s to 14 s of an
  18 s trace at 20 Hz, pitching forced by the star-wheel lobes at 1.33 Hz while the
  robot rolls, and a viscous soft collision (a step in the true beta at t_c).

Both integrate at a fine substep h = dt / n_sub: the linear part exactly (matrix
exponential and Van Loan's noise covariance, computed once), the bilinear collision
term -beta v / tau and the lobe forcing by an explicit Euler term of order h.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg

from detector.estimation.model import (
    IAX,
    IBETA,
    IOMEGA,
    ITHETA,
    IV,
    N_STATE,
    ModelParams,
    dynamics_jacobian,
    input_jacobian,
    process_noise,
)
from detector.trace import ImuTrace

DT = 0.05  # s, paper's sample interval
DURATION = 18.0  # s, suggested trial length (design notes section 1)
MOTOR_ON = (2.0, 14.0)  # s, motor start and stop (design notes section 1)
PITCH_HZ = 1.33  # Hz, lobe frequency at full speed (paper section 2.2)


@dataclass(frozen=True, kw_only=True)
class SyntheticTrace:
    """A synthetic recording with its ground truth.

    Attributes:
        trace: the IMU trace (accel, gyro, fused angles, motor).
        z: true state at the samples, shape (N, 6) (or (R, N, 6) for batches).
        t_c: true collision time, s, or None without a collision.
    """

    trace: ImuTrace
    z: np.ndarray
    t_c: float | None = None


def motor_profile(n: int, dt: float = DT, on: tuple[float, float] = MOTOR_ON) -> np.ndarray:
    """u_m per sample: 1 for on[0] <= t < on[1], else 0, shape (n,)."""
    t = dt * np.arange(n)
    return ((t >= on[0]) & (t < on[1])).astype(float)


def _discretise(params: ModelParams, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Phi = expm(A h), Gamma = int expm(A s) ds G, Q_h (Van Loan) at v = beta = 0."""
    A = dynamics_jacobian(np.zeros(N_STATE), params)
    G = input_jacobian(params)
    n = N_STATE
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = A
    aug[:n, n] = G
    E = scipy.linalg.expm(aug * h)
    Phi, Gamma = E[:n, :n], E[:n, n]
    Qc = process_noise(params)
    vl = np.zeros((2 * n, 2 * n))  # Van Loan (1978): [[-A, Qc], [0, A^T]] h
    vl[:n, :n] = -A
    vl[:n, n:] = Qc
    vl[n:, n:] = A.T
    V = scipy.linalg.expm(vl * h)
    Qh = V[n:, n:].T @ V[:n, n:]
    return Phi, Gamma, 0.5 * (Qh + Qh.T)


def _sqrt_psd(Q: np.ndarray) -> np.ndarray:
    """A matrix L with L L^T = Q for a positive semi-definite Q (eigen-decomposition)."""
    w, V = np.linalg.eigh(Q)
    return V * np.sqrt(np.clip(w, 0.0, None))


def _measure(
    z: np.ndarray, params: ModelParams, rng: np.random.Generator, gyro_std: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Accel (N,3), gyro (N,3), angles (N,3) with white noise from the true states."""
    n = z.shape[0]
    a_x, a_z, th = z[:, IAX], z[:, 2], z[:, ITHETA]
    gz = a_z + params.g
    accel = np.zeros((n, 3))
    accel[:, 0] = a_x * np.cos(th) - gz * np.sin(th)
    accel[:, 2] = a_x * np.sin(th) + gz * np.cos(th)
    accel += params.r_accel * rng.standard_normal((n, 3))
    gyro = gyro_std * rng.standard_normal((n, 3))
    gyro[:, 1] += z[:, IOMEGA]
    angles = params.r_angle * rng.standard_normal((n, 3))
    angles[:, 1] += th
    return accel, gyro, angles


def simulate_model(
    params: ModelParams,
    rng: np.random.Generator,
    *,
    u: np.ndarray,
    dt: float = DT,
    n_sub: int = 10,
    n_runs: int = 1,
) -> list[SyntheticTrace]:
    """Draw ``n_runs`` trajectories of the estimator's own model with known noise.

    The initial state is drawn from N(x0, diag(p0_diag)); the process noise from
    Q_c (``model.process_noise``), the measurement noise from r_accel, r_gyro, r_angle.

    Args:
        params: the model (truth and filter share it).
        rng: seeded generator.
        u: motor command per sample, held over each sample interval, shape (N,).
        dt: sample interval, s.
        n_sub: integration substeps per sample.
        n_runs: independent runs, integrated side by side.
    """
    n = u.shape[0]
    h = dt / n_sub
    Phi, Gamma, Qh = _discretise(params, h)
    L = _sqrt_psd(Qh)
    z = np.array(params.x0) + np.sqrt(np.array(params.p0_diag)) * rng.standard_normal(
        (n_runs, N_STATE)
    )
    zs = np.empty((n_runs, n, N_STATE))
    zs[:, 0] = z
    for k in range(1, n):
        for _ in range(n_sub):
            bilinear = -h * z[:, IBETA] * z[:, IV] / params.tau  # -beta v / tau, Euler
            z = z @ Phi.T + Gamma * u[k - 1] + rng.standard_normal((n_runs, N_STATE)) @ L.T
            z[:, IAX] += bilinear
        zs[:, k] = z
    out = []
    t = dt * np.arange(n)
    for r in range(n_runs):
        accel, gyro, angles = _measure(zs[r], params, rng, params.r_gyro)
        trace = ImuTrace(t=t, accel=accel, gyro=gyro, angles=angles, motor=u.copy(), source="model")
        out.append(SyntheticTrace(trace=trace, z=zs[r]))
    return out


def collision_trace(
    rng: np.random.Generator,
    *,
    t_c: float | None = 8.0,
    beta_step: float = 3.0,
    params: ModelParams | None = None,
    duration: float = DURATION,
    dt: float = DT,
    motor_on: tuple[float, float] = MOTOR_ON,
    pitch_amplitude: float = 0.01,
    surge_amplitude: float = 0.05,
    drive_noise_scale: float = 0.1,
    pitch_noise_scale: float = 1.0,
    n_sub: int = 10,
) -> SyntheticTrace:
    """The paper's scenario: drive, lobe pitching, and a soft collision at ``t_c``.

    The truth uses the model's drive, heave and pitch dynamics and noise (the drive
    noise q_a scaled by ``drive_noise_scale``: a geared motor holds its speed), with
    the beta random walk switched off; beta is 0 before ``t_c`` and ``beta_step``
    (1/s) after it (None: no collision). The star-wheel lobes force the pitch and the
    surge at PITCH_HZ * v / v_nom with amplitudes proportional to v / v_nom, so the
    1.33 Hz oscillation fades when the obstacle slows the robot (paper Fig. 4, 7).

    Args:
        rng: seeded generator.
        t_c: collision time, s, or None.
        beta_step: collision-force magnitude after t_c, 1/s.
        params: model (default ``ModelParams()``).
        duration: trace length, s.
        dt: sample interval, s.
        motor_on: motor start and stop times, s.
        pitch_amplitude: pitch amplitude at full speed, rad.
        surge_amplitude: lobe surge acceleration amplitude at full speed, m/s^2.
        drive_noise_scale: truth q_a / model q_a, 1.
        pitch_noise_scale: truth q_theta / model q_theta, 1 (the random, not lobe-forced,
            part of the pitching).
        n_sub: integration substeps per sample.
    """
    p = params if params is not None else ModelParams()
    truth = replace(
        p, q_beta=0.0, q_a=p.q_a * drive_noise_scale, q_theta=p.q_theta * pitch_noise_scale
    )
    n = round(duration / dt)
    u = motor_profile(n, dt, motor_on)
    h = dt / n_sub
    Phi, Gamma, Qh = _discretise(truth, h)
    L = _sqrt_psd(Qh)
    v_nom = p.b / p.c  # m/s, steady speed at u_m = 1 without obstacle
    # forcing amplitude (rad/s^2) giving pitch_amplitude at resonance: A / (2 zeta w^2)
    force = pitch_amplitude * 2.0 * max(p.zeta_p, 0.05) * p.omega_p**2
    # surge force (m/s^3) through the a_x lag: amplitude ~ surge_amplitude at resonance
    surge_force = surge_amplitude * math.hypot(1.0, p.omega_p * p.tau) / p.tau
    z = np.zeros(N_STATE)
    phase = rng.uniform(0.0, 2.0 * math.pi)
    # every substep's noise in one draw (the generator's stream and final state are those
    # of one draw per substep), mapped by L in a stack of matrix-vector products: numpy
    # computes each as it computes L @ w (a batched matrix product would sum in another
    # order, and the trace would not be bit-identical)
    noise = rng.standard_normal(((n - 1) * n_sub, N_STATE))
    drive_noise = np.matmul(L, noise[:, :, np.newaxis])[:, :, 0]
    zs = np.empty((n, N_STATE))
    zs[0] = z
    # the scalar terms in Python floats: the same IEEE operations in the same order as on
    # numpy scalars, at a fraction of the cost
    tau = p.tau
    beta_on = float(beta_step)
    phase_gain = h * 2.0 * math.pi * PITCH_HZ
    j = 0
    for k in range(1, n):
        drive = Gamma * u[k - 1]
        for i in range(n_sub):
            t = (k - 1) * dt + i * h
            beta = beta_on if (t_c is not None and t >= t_c) else 0.0
            z[IBETA] = beta
            v = z.item(IV)
            speed = max(v, 0.0) / v_nom
            bilinear = -h * beta * v / tau
            s = math.sin(phase)
            lobes = h * force * speed * s
            surge = h * surge_force * speed * s
            phase += phase_gain * speed
            z = Phi.dot(z)  # Phi @ z + Gamma u + L w, added in that order
            z += drive
            z += drive_noise[j]
            j += 1
            z[IAX] = z.item(IAX) + bilinear + surge
            z[IOMEGA] = z.item(IOMEGA) + lobes
        zs[k] = z
    accel, gyro, angles = _measure(zs, p, rng, p.r_gyro)
    trace = ImuTrace(
        t=dt * np.arange(n), accel=accel, gyro=gyro, angles=angles, motor=u, source="synthetic"
    )
    return SyntheticTrace(trace=trace, z=zs, t_c=t_c)
