"""The robot model of the collision-force estimator: dynamics f, observation h, Jacobians.

Reconstruction of the paper's sections 3.1-3.2 (Kameyama & Iizuka; see
``docs/detector.md``). Frames (REP-103): X forward, Y left, Z up; X-Z is the robot's
level frame and the sensor frame X'-Z' is pitched by theta about Y' (theta > 0 is
nose down). The accelerometer measures specific force (REP-145): at rest and level
the Z' reading is +g.

State ``z = [v, a_x, a_z, theta, omega, beta]`` (indices ``IV .. IBETA``):
    v      forward velocity in the level frame, m/s
    a_x    forward acceleration, m/s^2
    a_z    vertical acceleration, m/s^2
    theta  pitch angle, rad (nose down positive)
    omega  pitch rate d(theta)/dt, rad/s
    beta   viscous collision-force magnitude (per unit mass, like ``c``), 1/s

Measurements ``y`` (rows in this order, optional rows only when selected):
    y1  X' specific force, m/s^2
    y2  Z' specific force, m/s^2
    y3  gyro pitch rate (sensor Y' axis), rad/s          (``use_gyro``)
    y4  fused pitch angle of the sensor, rad              (``use_angle``)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from detector.trace import STANDARD_GRAVITY  # m/s^2, CGPM 1901 standard gravity

FloatArray = NDArray[np.float64]

N_STATE = 6
IV, IAX, IAZ, ITHETA, IOMEGA, IBETA = range(N_STATE)
STATE_NAMES = ("v", "a_x", "a_z", "theta", "omega", "beta")
STATE_UNITS = ("m/s", "m/s^2", "m/s^2", "rad", "rad/s", "1/s")

PITCH_HZ_PAPER = 1.33  # Hz, paper section 2.2 (8 lobes x 10 rpm / 60)


@dataclass(frozen=True, kw_only=True)
class ModelParams:
    """Parameters of the estimator's robot model (the paper's lost Table 2).

    The defaults are physically reasonable placeholders chosen from the paper's text
    (about 0.1 m/s at u_m = 1, pitching at 1.33 Hz) and the MPU-9250 datasheet; the
    integrator re-identifies them with :func:`detector.estimation.identify.identify` on simulated
    no-obstacle runs. Process-noise entries are continuous-time white-noise
    intensities (power spectral densities); measurement entries are per-sample
    standard deviations.
    """

    tau: float = 0.25  # s, drive lag of a_x; placeholder (brief: 0.2-0.5 s)
    b: float = 0.1  # m/s^2 per unit u_m, drive gain; placeholder: b/c = 0.1 m/s (paper 2.1)
    c: float = 1.0  # 1/s, velocity damping rate; placeholder: critically damped with tau
    alpha_z: float = 5.0  # 1/s, decay rate of a_z; placeholder (heave settles in ~0.2 s)
    omega_p: float = 2.0 * math.pi * PITCH_HZ_PAPER  # rad/s, pitch frequency; paper 2.2
    zeta_p: float = 0.1  # 1, pitch damping ratio; placeholder (lightly damped rocking)
    g: float = STANDARD_GRAVITY  # m/s^2, gravity; CGPM standard value
    q_v: float = 1e-8  # (m/s)^2/s, intensity on dv/dt; regularisation only (keeps P > 0)
    q_a: float = 5e-4  # m^2/s^5, intensity on da_x/dt; placeholder (a_x std ~0.008 m/s^2)
    q_z: float = 0.025  # m^2/s^5, intensity on da_z/dt; placeholder (a_z std ~0.05 m/s^2)
    q_theta: float = 0.0234  # rad^2/s^3, intensity on d(omega)/dt; placeholder (pitch ~0.01 rad)
    q_beta: float = 1.0  # 1/s^3, random-walk intensity of beta; tuned (step tracked in 2 s)
    r_accel: float = 0.05  # m/s^2, accelerometer noise std per sample; datasheet 0.01 + vibration
    r_gyro: float = 0.005  # rad/s, gyro noise std per sample; datasheet 5e-4 + vibration
    r_angle: float = 0.01  # rad, fused-angle noise std; placeholder (WitMotion fusion)
    x0: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    # ^ initial state [m/s, m/s^2, m/s^2, rad, rad/s, 1/s]: robot at rest, level, no contact
    p0_diag: tuple[float, float, float, float, float, float] = (
        0.05**2,  # (m/s)^2
        0.1**2,  # (m/s^2)^2
        0.1**2,  # (m/s^2)^2
        0.05**2,  # rad^2
        0.1**2,  # (rad/s)^2
        0.1**2,  # (1/s)^2: the robot starts free of obstacles
    )  # initial covariance diagonal; placeholder (loose around the rest state)
    beta_nonnegative: bool = False  # 1, clip the posterior beta at 0 after each update

    def __post_init__(self) -> None:
        positive = ("tau", "c", "alpha_z", "omega_p", "g", "r_accel", "r_gyro", "r_angle")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"ModelParams.{name} must be finite and > 0, got {value}")
        nonnegative = ("zeta_p", "q_v", "q_a", "q_z", "q_theta", "q_beta")
        for name in nonnegative:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"ModelParams.{name} must be finite and >= 0, got {value}")
        if not math.isfinite(self.b):
            raise ValueError(f"ModelParams.b must be finite, got {self.b}")
        if len(self.x0) != N_STATE or len(self.p0_diag) != N_STATE:
            raise ValueError("ModelParams.x0 and p0_diag must have 6 entries")
        if not all(math.isfinite(p) and p > 0.0 for p in self.p0_diag):
            raise ValueError(f"ModelParams.p0_diag entries must be > 0, got {self.p0_diag}")


def measurement_dim(*, use_gyro: bool = False, use_angle: bool = False) -> int:
    """Number of measurement rows: 2 accelerations plus the optional gyro and angle rows."""
    return 2 + int(use_gyro) + int(use_angle)


def dynamics(z: FloatArray, u: float, params: ModelParams) -> FloatArray:
    """Deterministic part of dz/dt = f(z, u) (design notes section 3), shape (6,).

    Args:
        z: state [v m/s, a_x m/s^2, a_z m/s^2, theta rad, omega rad/s, beta 1/s].
        u: motor command u_m, 1 (0 = off, 1 = on).
        params: model parameters.

    Returns:
        dz/dt in the state's units per second.
    """
    v, a_x, a_z, theta, omega, beta = (float(e) for e in z)
    p = params
    return np.array(
        [
            a_x,  # dv/dt = a_x
            (p.b * u - p.c * v - beta * v - a_x) / p.tau,  # drive model with -beta v
            -p.alpha_z * a_z,  # da_z/dt = -alpha_z a_z
            omega,  # d theta/dt = omega
            -(p.omega_p**2) * theta - 2.0 * p.zeta_p * p.omega_p * omega,  # pitch oscillator
            0.0,  # d beta/dt = w_beta (random walk)
        ]
    )


def dynamics_jacobian(z: FloatArray, params: ModelParams) -> FloatArray:
    """F = df/dz at ``z`` (paper Appendix A.1), shape (6, 6), units of 1/s per state ratio."""
    v, beta = float(z[IV]), float(z[IBETA])
    p = params
    F = np.zeros((N_STATE, N_STATE))
    F[IV, IAX] = 1.0
    F[IAX, IV] = -(p.c + beta) / p.tau
    F[IAX, IAX] = -1.0 / p.tau
    F[IAX, IBETA] = -v / p.tau
    F[IAZ, IAZ] = -p.alpha_z
    F[ITHETA, IOMEGA] = 1.0
    F[IOMEGA, ITHETA] = -(p.omega_p**2)
    F[IOMEGA, IOMEGA] = -2.0 * p.zeta_p * p.omega_p
    return F


def input_jacobian(params: ModelParams) -> FloatArray:
    """G = df/du, shape (6,): only a_x responds to u_m (b / tau, m/s^3 per unit u_m)."""
    G = np.zeros(N_STATE)
    G[IAX] = params.b / params.tau
    return G


def observe(
    z: FloatArray, params: ModelParams, *, use_gyro: bool = False, use_angle: bool = False
) -> FloatArray:
    """Predicted measurement h(z) (design notes section 3), shape (m,).

    y1 = a_x cos(theta) - (a_z + g) sin(theta)   X' specific force, m/s^2
    y2 = a_x sin(theta) + (a_z + g) cos(theta)   Z' specific force, m/s^2
    y3 = omega                                   gyro Y' rate, rad/s (use_gyro)
    y4 = theta                                   fused pitch, rad (use_angle)
    """
    a_x, a_z, theta = float(z[IAX]), float(z[IAZ]), float(z[ITHETA])
    ct, st = math.cos(theta), math.sin(theta)
    gz = a_z + params.g
    rows = [a_x * ct - gz * st, a_x * st + gz * ct]
    if use_gyro:
        rows.append(float(z[IOMEGA]))
    if use_angle:
        rows.append(theta)
    return np.array(rows)


def observe_jacobian(
    z: FloatArray, params: ModelParams, *, use_gyro: bool = False, use_angle: bool = False
) -> FloatArray:
    """H = dh/dz at ``z`` (paper Appendix A.2), shape (m, 6)."""
    a_x, a_z, theta = float(z[IAX]), float(z[IAZ]), float(z[ITHETA])
    ct, st = math.cos(theta), math.sin(theta)
    gz = a_z + params.g
    H = np.zeros((measurement_dim(use_gyro=use_gyro, use_angle=use_angle), N_STATE))
    H[0, IAX], H[0, IAZ], H[0, ITHETA] = ct, -st, -a_x * st - gz * ct
    H[1, IAX], H[1, IAZ], H[1, ITHETA] = st, ct, a_x * ct - gz * st
    row = 2
    if use_gyro:
        H[row, IOMEGA] = 1.0
        row += 1
    if use_angle:
        H[row, ITHETA] = 1.0
    return H


def process_noise(params: ModelParams) -> FloatArray:
    """Continuous-time process-noise intensity Q_c, shape (6, 6), diagonal."""
    p = params
    return np.diag([p.q_v, p.q_a, p.q_z, 0.0, p.q_theta, p.q_beta])


def measurement_noise(
    params: ModelParams, *, use_gyro: bool = False, use_angle: bool = False
) -> FloatArray:
    """Discrete measurement covariance R, shape (m, m), diagonal."""
    diag = [params.r_accel**2, params.r_accel**2]
    if use_gyro:
        diag.append(params.r_gyro**2)
    if use_angle:
        diag.append(params.r_angle**2)
    return np.diag(diag)


def measurements_from_arrays(
    accel: FloatArray,
    gyro: FloatArray,
    angles: FloatArray | None = None,
    *,
    use_gyro: bool = False,
    use_angle: bool = False,
) -> FloatArray:
    """Stack the measurement rows from sensor-frame arrays, shape (N, m).

    Args:
        accel: specific force (X', Y', Z'), m/s^2, shape (N, 3).
        gyro: angular rate (X', Y', Z'), rad/s, shape (N, 3); column 1 is the pitch rate.
        angles: fused roll, pitch, yaw, rad, shape (N, 3); needed when ``use_angle``.
    """
    accel = np.asarray(accel, dtype=float)
    cols = [accel[:, 0], accel[:, 2]]
    if use_gyro:
        cols.append(np.asarray(gyro, dtype=float)[:, 1])
    if use_angle:
        if angles is None:
            raise ValueError("use_angle=True needs fused angles, but the trace has none")
        cols.append(np.asarray(angles, dtype=float)[:, 1])
    return np.column_stack(cols)


def measurement_of_sample(
    accel: FloatArray, gyro: FloatArray, *, use_gyro: bool = False
) -> FloatArray:
    """The measurement row of one IMU sample, shape (m,) (:func:`measurements_from_arrays`
    on a one-row trace).

    Args:
        accel: specific force (X', Y', Z'), m/s^2, sensor frame, shape (3,).
        gyro: angular rate (X', Y', Z'), rad/s, sensor frame, shape (3,).
    """
    return measurements_from_arrays(
        np.asarray(accel, dtype=float)[None, :],
        np.asarray(gyro, dtype=float)[None, :],
        use_gyro=use_gyro,
    )[0]


@dataclass(frozen=True, kw_only=True)
class ObservabilityReport:
    """Local observability along a trajectory (states scaled by sqrt(p0_diag),
    measurement rows by 1/noise std, so the numbers are dimensionless).

    Attributes:
        t: times of the evaluated samples, s, shape (K,).
        rank: numerical rank of the local observability matrix
            O = [H; H F; ...; H F^5] at each sample, shape (K,).
        cond: its condition number (largest / smallest singular value), shape (K,).
        gramian_cond: condition number of the discrete observability Gramian
            W = sum_i Phi_i^T H_i^T R^-1 H_i Phi_i over ``window_s`` from each
            evaluated sample, shape (K,) (inf when singular).
        gramian_eigs: eigenvalues of W in ascending order, shape (K, 6): the
            information (in units of the prior variance) on each principal direction.
        weakest: the scaled state directions W observes least at each sample (unit
            eigenvectors of the two smallest eigenvalues), shape (K, 2, 6).
    """

    t: FloatArray
    rank: NDArray[np.int64]
    cond: FloatArray
    gramian_cond: FloatArray
    gramian_eigs: FloatArray
    weakest: FloatArray


def observability(
    x: FloatArray,
    dt: float,
    params: ModelParams,
    *,
    use_gyro: bool = False,
    use_angle: bool = False,
    window_s: float = 2.0,
    stride: int = 5,
) -> ObservabilityReport:
    """Local observability matrix and windowed Gramian along an (estimated) trajectory.

    Args:
        x: states along the trajectory, shape (N, 6) (e.g. ``Estimates.x``).
        dt: sample interval, s.
        params: the model.
        use_gyro, use_angle: which optional measurement rows to include.
        window_s: Gramian window, s.
        stride: evaluate every ``stride``-th sample.
    """
    import scipy.linalg  # local: only this analysis needs the matrix exponential

    x = np.asarray(x, dtype=float)
    n = x.shape[0]
    kw = {"use_gyro": use_gyro, "use_angle": use_angle}
    s = np.sqrt(np.array(params.p0_diag))  # state scaling (prior std)
    r_inv = 1.0 / np.sqrt(np.diag(measurement_noise(params, **kw)))
    w = max(1, round(window_s / dt))
    Hs = [r_inv[:, None] * observe_jacobian(x[k], params, **kw) * s[None, :] for k in range(n)]
    # scaled transition over one sample: S^-1 expm(F dt) S
    Phis = [
        scipy.linalg.expm(dynamics_jacobian(x[k], params) * dt) * s[None, :] / s[:, None]
        for k in range(n)
    ]
    idx = np.arange(0, n, stride)
    rank = np.empty(idx.size, dtype=np.int64)
    cond = np.empty(idx.size)
    gcond = np.empty(idx.size)
    eigs = np.empty((idx.size, N_STATE))
    weakest = np.empty((idx.size, 2, N_STATE))
    for j, k in enumerate(idx):
        F = dynamics_jacobian(x[k], params) * s[None, :] / s[:, None]
        blocks = [Hs[k]]
        for _ in range(N_STATE - 1):
            blocks.append(blocks[-1] @ F)
        sv = np.linalg.svd(np.vstack(blocks), compute_uv=False)
        rank[j] = int(np.sum(sv > sv[0] * 1e-9))
        cond[j] = sv[0] / sv[-1] if sv[-1] > 0.0 else math.inf
        W = np.zeros((N_STATE, N_STATE))
        Phi = np.eye(N_STATE)
        for i in range(k, min(n, k + w)):
            HP = Hs[i] @ Phi
            W += HP.T @ HP
            Phi = Phis[i] @ Phi
        ev, vec = np.linalg.eigh(W)
        gcond[j] = ev[-1] / ev[0] if ev[0] > 0.0 else math.inf
        eigs[j] = ev
        weakest[j] = vec[:, :2].T
    return ObservabilityReport(
        t=dt * idx, rank=rank, cond=cond, gramian_cond=gcond, gramian_eigs=eigs, weakest=weakest
    )
