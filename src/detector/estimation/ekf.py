"""Continuous-discrete extended Kalman filter (the paper's Appendix B).

Between samples the filter integrates the mean ``dx/dt = f(x, u)`` and the Riccati
equation ``dP/dt = F P + P F^T + Q_c`` with one classical Runge-Kutta (RK4) step per
substep, re-evaluating the Jacobian F at every stage (Gelb 1974, table 6.1-1; Simon
2006, section 13.2). At each sample it applies the discrete update with the
measurement Jacobian H: innovation ``y = y_k - h(x)``, ``S = H P H^T + R``,
``K = P H^T S^-1`` (by ``np.linalg.solve``), Joseph-form covariance and a
symmetrisation. See ``docs/detector.md`` for why RK4 and not Van Loan.

Two interfaces that give bit-identical results (the batch loop calls ``step``):
    * :func:`estimate` over a whole recording (:func:`run_filter` with a measurement
      model per sample, e.g. the speed-aided filter of :mod:`detector.estimation.speed_ekf`);
    * :func:`initial_state` then :func:`step` (or :func:`predict` + :func:`update`)
      one sample at a time, for online use.

The update takes its :class:`MeasurementModel`: the accelerometer's X' and Z' rows and any
directly measured state components (gyro pitch rate, fused pitch angle, encoder speed)
with their noise; a configuration's fixed rows are :attr:`EkfConfig.measurement`.

Input convention: the command ``u_k`` given with sample k is held (zero-order hold)
over the interval from t_k to t_{k+1}; the first sample is updated without a
prediction (the initial state is the prior at t_0).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from detector.estimation.model import (
    IAX,
    IAZ,
    IBETA,
    IOMEGA,
    ITHETA,
    IV,
    N_STATE,
    FloatArray,
    ModelParams,
    dynamics_jacobian,
    measurement_dim,
    measurement_noise,
    process_noise,
)


@dataclass(frozen=True, kw_only=True)
class MeasurementModel:
    """The measurement rows of one update and their noise: ``y = h(z) + noise``.

    Rows 0-1 are the accelerometer's X' and Z' specific force (m/s^2,
    :func:`accel_observation`); then one row per entry of ``direct``, a state component
    measured directly (``h = x[i]``, ``H = e_i``): the gyro's pitch rate (``IOMEGA``,
    rad/s), the fused pitch angle (``ITHETA``, rad), the encoders' forward speed (``IV``,
    m/s).

    Attributes:
        direct: state indices of the direct rows, in row order.
        r_diag: noise variance of every row, shape (m,), in the rows' units squared.
        R: the noise covariance diag(r_diag), (m, m) (derived).
        hp_first: form the innovation covariance as ``(H P) H^T + R`` and solve for K
            and S^-1 y separately (the speed-aided filter's arithmetic) instead of
            ``H (P H^T) + R`` with one solve; the same mathematics, rounded differently,
            kept so that each filter's numbers stay bit for bit what they were.
    """

    direct: tuple[int, ...] = ()
    r_diag: FloatArray
    hp_first: bool = False
    R: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if np.shape(self.r_diag) != (2 + len(self.direct),):
            raise ValueError(
                f"MeasurementModel: r_diag must have {2 + len(self.direct)} entries, "
                f"got shape {np.shape(self.r_diag)}"
            )
        object.__setattr__(self, "R", np.diag(self.r_diag))

    @property
    def m(self) -> int:
        """Number of measurement rows."""
        return 2 + len(self.direct)


#: Largest |lambda| h per RK4 step chosen automatically (1): RK4's local error is then
#: ~(0.5)^5 / 120 = 3e-4 relative, and far from its stability limit (2.8).
RK4_MAX_RATE_STEP = 0.5


@dataclass(frozen=True, kw_only=True)
class EkfConfig:
    """Everything the filter needs that does not change from sample to sample.

    Attributes:
        params: the robot model.
        dt: sample interval, s.
        use_gyro: add the gyro pitch rate (sensor Y') as a measurement row.
        use_angle: add the sensor's fused pitch angle as a measurement row.
        n_substeps: RK4 steps per sample interval, 1; None chooses the smallest number
            with h * rate <= RK4_MAX_RATE_STEP, where rate is the fastest linear rate of
            the model at beta = 0 (1/tau, alpha_z, omega_p, sqrt(c / tau)).
    """

    params: ModelParams
    dt: float  # s, sample interval (the trace's dt)
    use_gyro: bool = False  # 1, gyro pitch-rate row y3
    use_angle: bool = False  # 1, fused pitch-angle row y4
    n_substeps: int | None = None  # 1, RK4 steps per sample; None: automatic (1 at defaults)
    steps: int = field(init=False)  # 1, RK4 steps per sample actually used
    Qc: FloatArray = field(init=False, repr=False)  # continuous process noise, (6, 6)
    R: FloatArray = field(init=False, repr=False)  # measurement covariance, (m, m)
    F0: FloatArray = field(init=False, repr=False)  # Jacobian at v = 0, beta = 0, (6, 6)
    eye: FloatArray = field(init=False, repr=False)  # identity, (6, 6)
    r_diag: FloatArray = field(init=False, repr=False)  # diagonal of R, (m,)
    measurement: MeasurementModel = field(init=False, repr=False)  # the rows above and R

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and self.dt > 0.0):
            raise ValueError(f"EKF sample interval dt must be finite and > 0 s, got {self.dt}")
        if self.n_substeps is None:
            p = self.params
            rate = max(1.0 / p.tau, p.alpha_z, p.omega_p, math.sqrt(p.c / p.tau))  # 1/s
            steps = max(1, math.ceil(self.dt * rate / RK4_MAX_RATE_STEP))
        else:
            steps = self.n_substeps
        if steps < 1:
            raise ValueError(f"n_substeps must be >= 1, got {self.n_substeps}")
        object.__setattr__(self, "steps", steps)
        kw = {"use_gyro": self.use_gyro, "use_angle": self.use_angle}
        object.__setattr__(self, "Qc", process_noise(self.params))
        object.__setattr__(self, "R", measurement_noise(self.params, **kw))
        object.__setattr__(self, "F0", dynamics_jacobian(np.zeros(N_STATE), self.params))
        object.__setattr__(self, "eye", np.eye(N_STATE))
        object.__setattr__(self, "r_diag", np.diagonal(self.R).copy())
        direct = (IOMEGA,) * self.use_gyro + (ITHETA,) * self.use_angle
        object.__setattr__(self, "measurement", MeasurementModel(direct=direct, r_diag=self.r_diag))

    @property
    def m(self) -> int:
        """Number of measurement rows."""
        return measurement_dim(use_gyro=self.use_gyro, use_angle=self.use_angle)


@dataclass(frozen=True, kw_only=True)
class EkfState:
    """Filter state at time ``t`` (immutable; every operation returns a new one).

    Attributes:
        config: the filter configuration.
        t: time of the estimate, s.
        x: state estimate [v, a_x, a_z, theta, omega, beta], shape (6,).
        P: its covariance, shape (6, 6).
        u: motor command held from ``t`` until the next sample, 1.
        is_prior: True for a prediction (before the update at ``t``).
        innovation: y_k - h(x_prior) of the last update, shape (m,), or None.
        S: its covariance H P H^T + R, shape (m, m), or None.
        nis: normalised innovation squared y^T S^-1 y of the last update (NaN before).
    """

    config: EkfConfig
    t: float
    x: FloatArray
    P: FloatArray
    u: float = 0.0
    is_prior: bool = True
    innovation: FloatArray | None = None
    S: FloatArray | None = None
    nis: float = math.nan


@dataclass(frozen=True, kw_only=True)
class Estimates:
    """Output of a batch run.

    Attributes:
        t: sample times, s, shape (N,).
        x: posterior states, shape (N, 6) (see :mod:`detector.estimation.model` for the order).
        P_diag: posterior variances, shape (N, 6).
        innovations: y_k - h(x_prior), shape (N, m).
        S: innovation covariances, shape (N, m, m).
        nis: normalised innovation squared, shape (N,).
        use_gyro: the gyro row was used.
        use_angle: the fused-angle row was used.
    """

    t: FloatArray
    x: FloatArray
    P_diag: FloatArray
    innovations: FloatArray
    S: FloatArray
    nis: FloatArray
    use_gyro: bool = False
    use_angle: bool = False

    @property
    def a_x(self) -> FloatArray:
        """Estimated forward acceleration, m/s^2, shape (N,)."""
        return self.x[:, IAX]

    @property
    def beta(self) -> FloatArray:
        """Estimated collision-force magnitude, 1/s, shape (N,)."""
        return self.x[:, IBETA]


def initial_state(config: EkfConfig, *, t0: float = 0.0, u0: float = 0.0) -> EkfState:
    """The prior at ``t0`` from ``config.params.x0`` and ``p0_diag``."""
    p = config.params
    return EkfState(
        config=config,
        t=t0,
        x=np.array(p.x0, dtype=float),
        P=np.diag(np.array(p.p0_diag, dtype=float)),
        u=u0,
        is_prior=True,
    )


def _propagate(
    x: FloatArray, P: FloatArray, u: float, config: EkfConfig
) -> tuple[FloatArray, FloatArray]:
    """RK4 integration of the mean and the Riccati equation over one sample interval.

    The mean rates are those of :func:`detector.estimation.model.dynamics`, inlined as plain floats
    (beta is constant during a prediction, d beta/dt = 0); F is re-evaluated at every
    stage (only F[a_x, beta] = -v/tau changes within the interval).  ``dP1``-``dP4`` are
    the RK4 stage slopes of P (not Kalman gains).  One function on purpose: it is the
    filter's hot loop (plain floats, no calls; stages 2-4 share one loop body, which
    timed the same as four unrolled stages and gives the same bits),
    and ``tests/test_ekf.py`` checks it against :func:`detector.estimation.model.dynamics` and
    :func:`detector.estimation.model.dynamics_jacobian` integrated by a textbook RK4.
    """
    p = config.params
    Qc = config.Qc
    h = config.dt / config.steps
    hh = 0.5 * h
    inv_tau = 1.0 / p.tau
    v, a_x, a_z, th, om, beta = x.tolist()
    k = (p.c + beta) * inv_tau  # 1/s^2, velocity feedback incl. the collision term
    bu = p.b * u * inv_tau  # m/s^3, drive input
    al = p.alpha_z
    w2 = p.omega_p * p.omega_p
    zw = 2.0 * p.zeta_p * p.omega_p
    F = config.F0.copy()
    F[IAX, IV] = -k
    for _ in range(config.steps):
        # stage 1 (mean rates: dv = a_x, da_x = (b u - (c+beta) v - a_x)/tau, ...)
        d1 = (a_x, bu - k * v - a_x * inv_tau, -al * a_z, om, -w2 * th - zw * om)
        F[IAX, IBETA] = -v * inv_tau
        M = F @ P
        dP1 = M + M.T
        dP1 += Qc
        d, dP, slopes = d1, dP1, []
        for c in (hh, hh, h):  # stages 2-4: the state and P a step c along the last slope
            sc = (v + c * d[0], a_x + c * d[1], a_z + c * d[2], th + c * d[3], om + c * d[4])
            d = (
                sc[1],
                bu - k * sc[0] - sc[1] * inv_tau,
                -al * sc[2],
                sc[4],
                -w2 * sc[3] - zw * sc[4],
            )
            F[IAX, IBETA] = -sc[0] * inv_tau
            Pa = dP * c
            Pa += P
            M = F @ Pa
            dP = M + M.T
            dP += Qc
            slopes.append((d, dP))
        (d2, dP2), (d3, dP3), (d4, dP4) = slopes
        h6 = h / 6.0
        v += h6 * (d1[0] + 2.0 * (d2[0] + d3[0]) + d4[0])
        a_x += h6 * (d1[1] + 2.0 * (d2[1] + d3[1]) + d4[1])
        a_z += h6 * (d1[2] + 2.0 * (d2[2] + d3[2]) + d4[2])
        th += h6 * (d1[3] + 2.0 * (d2[3] + d3[3]) + d4[3])
        om += h6 * (d1[4] + 2.0 * (d2[4] + d3[4]) + d4[4])
        dP2 += dP3
        dP2 *= 2.0
        dP2 += dP1
        dP2 += dP4
        dP2 *= h6
        P = P + dP2
    P_sym = P + P.T
    P_sym *= 0.5
    return np.array([v, a_x, a_z, th, om, beta]), P_sym


def accel_observation(x: FloatArray, g: float, m: int) -> tuple[FloatArray, list[float]]:
    """The accelerometer rows of the measurement model at state ``x``: H = dh/dz, shape
    (m, 6), with its X' and Z' rows filled (the others zero, for the optional rows), and
    h(z) of those two rows, m/s^2 (``g`` in m/s^2; model.observe_jacobian / model.observe
    inlined; tests/test_ekf.py checks them against each other)."""
    a_x, a_z, theta = float(x[IAX]), float(x[IAZ]), float(x[ITHETA])
    ct, st = math.cos(theta), math.sin(theta)
    gz = a_z + g
    H = np.zeros((m, N_STATE))
    H[0, IAX], H[0, IAZ], H[0, ITHETA] = ct, -st, -a_x * st - gz * ct
    H[1, IAX], H[1, IAZ], H[1, ITHETA] = st, ct, a_x * ct - gz * st
    return H, [a_x * ct - gz * st, a_x * st + gz * ct]


def _update(
    x: FloatArray,
    P: FloatArray,
    y: FloatArray,
    config: EkfConfig,
    measurement: MeasurementModel | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, float]:
    """Discrete update with ``measurement`` (default: the configuration's rows); returns
    (x+, P+, innovation, S, NIS) for :func:`update`."""
    p = config.params
    meas = config.measurement if measurement is None else measurement
    m = meas.m
    H, hx = accel_observation(x, p.g, m)
    for row, i in enumerate(meas.direct, start=2):
        H[row, i] = 1.0
        hx.append(float(x[i]))
    innovation = y - np.array(hx)
    if meas.hp_first:
        S = H @ P @ H.T + meas.R
        K = np.linalg.solve(S, H @ P).T
        nis = float(innovation @ np.linalg.solve(S, innovation))
    else:
        PHt = P @ H.T
        S = H @ PHt
        S += meas.R
        rhs = np.empty((m, N_STATE + 1))
        rhs[:, :N_STATE] = PHt.T
        rhs[:, N_STATE] = innovation
        sol = np.linalg.solve(S, rhs)  # S^-1 [H P, y]: K^T and S^-1 y without an inverse
        K = sol[:, :N_STATE].T
        nis = float(innovation @ sol[:, N_STATE])
    x_post = x + K @ innovation
    if p.beta_nonnegative and x_post[IBETA] < 0.0:
        x_post[IBETA] = 0.0  # projection onto beta >= 0 (mean only)
    IKH = config.eye - K @ H
    P_post = IKH @ P @ IKH.T
    P_post += (K * meas.r_diag) @ K.T  # Joseph form: (I-KH) P (I-KH)^T + K R K^T
    P_sym = P_post + P_post.T
    P_sym *= 0.5
    return x_post, P_sym, innovation, S, nis


def predict(state: EkfState) -> EkfState:
    """Propagate a posterior (or prior) from ``state.t`` to ``state.t + dt`` with u held."""
    x, P = _propagate(state.x, state.P, state.u, state.config)
    return EkfState(
        config=state.config,
        t=state.t + state.config.dt,
        x=x,
        P=P,
        u=state.u,
        is_prior=True,
    )


def update(state: EkfState, y: FloatArray, *, u: float | None = None) -> EkfState:
    """Measurement update at ``state.t`` with ``y`` (shape (m,)); ``u`` replaces the held input.

    Implements K = P H^T S^-1 (solve, not inverse) and the Joseph form
    P+ = (I - K H) P (I - K H)^T + K R K^T, then symmetrises P+.
    """
    y = np.asarray(y, dtype=float)
    x, P, innovation, S, nis = _update(state.x, state.P, y, state.config)
    return EkfState(
        config=state.config,
        t=state.t,
        x=x,
        P=P,
        u=state.u if u is None else float(u),
        is_prior=False,
        innovation=innovation,
        S=S,
        nis=nis,
    )


def step(state: EkfState, y_k: FloatArray, u_k: float) -> EkfState:
    """One sample: predict from the last posterior (unless ``state`` is a prior), update.

    Args:
        state: the previous posterior, or the initial prior for the first sample.
        y_k: measurement at the new sample, shape (m,) (see :mod:`detector.estimation.model`).
        u_k: motor command at the new sample, held until the next one, 1.
    """
    prior = state if state.is_prior else predict(state)
    return update(prior, y_k, u=u_k)


def estimate(
    y: FloatArray,
    u: FloatArray,
    dt: float,
    params: ModelParams,
    *,
    use_gyro: bool = False,
    use_angle: bool = False,
    n_substeps: int | None = None,
    t0: float = 0.0,
) -> Estimates:
    """Run the filter over a whole recording.

    Args:
        y: measurements, shape (N, m) (columns as in :func:`detector.estimation.model.observe`).
        u: motor command per sample, shape (N,).
        dt: sample interval, s.
        params: the robot model.
        use_gyro, use_angle: which optional measurement rows ``y`` holds.
        n_substeps: RK4 steps per sample interval (None: automatic, see EkfConfig).
        t0: time of the first sample, s.
    """
    config = EkfConfig(
        params=params, dt=dt, use_gyro=use_gyro, use_angle=use_angle, n_substeps=n_substeps
    )
    y = np.asarray(y, dtype=float)
    u = np.asarray(u, dtype=float)
    n = y.shape[0]
    if y.ndim != 2 or y.shape[1] != config.m:
        raise ValueError(f"measurements must have shape (N, {config.m}), got {y.shape}")
    if u.shape != (n,):
        raise ValueError(f"motor command must have shape ({n},), got {u.shape}")
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(u))):
        raise ValueError("measurements and motor command must be finite (no NaN or inf)")
    meas = config.measurement
    return run_filter(
        config, u, lambda k: (y[k], meas), t=t0 + dt * np.arange(n), m_max=config.m, t0=t0
    )


#: One sample's measurement for :func:`run_filter`: y_k (shape (m,)) and its model.
SampleMeasurement = tuple[FloatArray, MeasurementModel]


def run_filter(
    config: EkfConfig,
    u: FloatArray,
    measurement: Callable[[int], SampleMeasurement],
    *,
    t: FloatArray,
    m_max: int,
    t0: float = 0.0,
) -> Estimates:
    """The batch filter loop: predict (not before the first sample), then update sample
    ``k`` with ``measurement(k)`` (its y_k and :class:`MeasurementModel`, which may change
    from sample to sample).

    Args:
        config: the filter (its rows say which optional rows the estimates record).
        u: motor command per sample, shape (N,).
        measurement: sample index -> (y_k, its model).
        t: sample times, s, shape (N,) (the estimates' ``t``).
        m_max: the most rows of any sample: innovations and S are padded with NaN to it.
        t0: time of the initial prior, s.
    """
    n = u.shape[0]
    xs = np.empty((n, N_STATE))
    pd = np.empty((n, N_STATE))
    innov = np.full((n, m_max), np.nan)
    Ss = np.full((n, m_max, m_max), np.nan)
    nis = np.empty(n)
    state = initial_state(config, t0=t0)
    x, P = state.x, state.P
    u_list = np.asarray(u, dtype=float).tolist()
    for k in range(n):
        # identical arithmetic to step(): predict (not before the first sample), update
        if k > 0:
            x, P = _propagate(x, P, u_list[k - 1], config)
        y_k, meas = measurement(k)
        x, P, iv, S, nis[k] = _update(x, P, y_k, config, meas)
        innov[k, : iv.size] = iv
        Ss[k, : iv.size, : iv.size] = S
        xs[k] = x
        pd[k] = np.diagonal(P)
    return Estimates(
        t=t,
        x=xs,
        P_diag=pd,
        innovations=innov,
        S=Ss,
        nis=nis,
        use_gyro=config.use_gyro,
        use_angle=config.use_angle,
    )
