"""Speed-aided EKF: the paper's filter with the wheel encoders as a velocity measurement.

The paper's ``beta`` is a collision force only when the velocity is known (``m beta v``,
N): from accelerometers alone ``v`` is unobservable (docs/detector.md).  This option adds
one measurement row to the gyro-aided filter of :mod:`detector.ekf` (same model, same
process noise, same RK4 prediction):

    y_v = r_eff * (omega_left + omega_right) / 2     forward speed from the encoders, m/s

with ``h(z) = v`` (H = e_v).  The wheels slip when the robot pushes against a ridge or is
high-centred, so the row's noise is inflated with the load the motors carry (a slip model
in the measurement noise):

    std_v = r_speed + slip_gain * max(0, effort_mean - effort_free)      m/s

``effort_mean`` is the mean of both wheels' effort (N m); ``effort_free`` the free-running
effort on flat ground and ``r_eff`` the effective rolling radius (ground speed over wheel
speed on flat ground).  The drive model's gain is re-based on the free-running ground speed
``v_free`` (``b = c v_free``), so that ``beta = 0`` while the robot drives freely and
``m beta v = m (b u - c v - a_x tau)``-like excess drag shows as a force; all three
calibrated on training trials
(``experiments/score_speed_ekf.py``); with the motor off the row is left out.  The
default paper filter is not changed: this is a separate estimator, selected with the
profile's optional ``speed_aid`` section (:func:`estimate_speed_aided`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from detector.ekf import EkfConfig, Estimates, _propagate, accel_observation, initial_state
from detector.model import IBETA, IOMEGA, IV, N_STATE, FloatArray, ModelParams
from detector.trace import MOTOR_ON_LEVEL, ImuTrace


@dataclass(frozen=True, kw_only=True)
class SpeedAidParams:
    """The wheel-speed measurement row of the speed-aided EKF (module docstring)."""

    wheel_radius_m: float = 0.085  # m, effective rolling radius [cal: train trials]
    r_speed: float = 0.01  # m/s, speed noise std without slip [design: ~10 % of cruise]
    effort_free: float = 0.45  # N m, free-running effort on flat ground [cal]
    slip_gain: float = 0.5  # m/s per N m of effort above effort_free [design]
    # m/s, free-running ground speed at u_m = 1; the drive gain becomes b = c x this, so
    # that beta = 0 while the robot drives freely (0: keep the model's b) [cal]
    free_speed_mps: float = 0.0
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("wheel_radius_m", "r_speed"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"SpeedAidParams.{name} must be finite and > 0, got {value}")
        for name in ("effort_free", "slip_gain", "free_speed_mps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"SpeedAidParams.{name} must be finite and >= 0, got {value}")

    def to_dict(self) -> dict[str, Any]:
        """JSON form (the profile's ``speed_aid`` section)."""
        return asdict(self)


def _update(
    x: FloatArray,
    P: FloatArray,
    y: FloatArray,
    r_diag: FloatArray,
    params: ModelParams,
    use_gyro: bool,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, float]:
    """Discrete update with rows [X', Z', (gyro), (v)] (the last only when len(y) says so)."""
    m = y.size
    H, hx = accel_observation(x, params.g, m)
    row = 2
    if use_gyro:
        H[row, IOMEGA] = 1.0
        hx.append(float(x[IOMEGA]))
        row += 1
    if row < m:
        H[row, IV] = 1.0
        hx.append(float(x[IV]))
    innovation = y - np.array(hx)
    S = H @ P @ H.T + np.diag(r_diag)
    K = np.linalg.solve(S, H @ P).T
    nis = float(innovation @ np.linalg.solve(S, innovation))
    x_post = x + K @ innovation
    if params.beta_nonnegative and x_post[IBETA] < 0.0:
        x_post[IBETA] = 0.0
    IKH = np.eye(N_STATE) - K @ H
    P_post = IKH @ P @ IKH.T + (K * r_diag) @ K.T
    return x_post, 0.5 * (P_post + P_post.T), innovation, S, nis


def speed_measurement(trace: ImuTrace, aid: SpeedAidParams) -> tuple[FloatArray, FloatArray] | None:
    """Forward speed from the encoders (m/s) and its noise std (m/s) per sample; None
    without wheel channels."""
    if trace.wheels is None:
        return None
    w = np.asarray(trace.wheels.velocity, dtype=float).mean(axis=1)
    e = np.asarray(trace.wheels.effort, dtype=float).mean(axis=1)
    std = aid.r_speed + aid.slip_gain * np.maximum(0.0, e - aid.effort_free)
    return aid.wheel_radius_m * w, std


def estimate_speed_aided(
    trace: ImuTrace,
    params: ModelParams,
    aid: SpeedAidParams,
    *,
    use_gyro: bool = True,
) -> Estimates:
    """Run the speed-aided filter over a trace (its wheel channels and motor command).

    Without wheel channels (or with the motor off at a sample) the speed row is left out
    there and the filter is the gyro-aided EKF of :mod:`detector.ekf`.

    Args:
        trace: the recording (accel m/s^2, gyro rad/s, wheels rad/s and N m).
        params: the robot model (the profile's ``model``).
        aid: the speed row.
        use_gyro: add the gyro's pitch-rate row.

    Returns:
        Estimates (states, posterior variances, innovations padded with NaN to 4 rows).
    """
    dt = trace.dt
    if aid.free_speed_mps > 0.0 and trace.wheels is not None:
        params = replace(params, b=params.c * aid.free_speed_mps)
    config = EkfConfig(params=params, dt=dt, use_gyro=use_gyro)
    u = np.zeros(trace.n) if trace.motor is None else np.asarray(trace.motor, dtype=float)
    cols = [trace.accel[:, 0], trace.accel[:, 2]]
    if use_gyro:
        cols.append(trace.gyro[:, 1])
    y_imu = np.column_stack(cols)
    speed = speed_measurement(trace, aid)
    r_imu = np.diagonal(config.R).copy()
    n, m_max = trace.n, y_imu.shape[1] + 1
    xs = np.empty((n, N_STATE))
    pd = np.empty((n, N_STATE))
    innov = np.full((n, m_max), np.nan)
    Ss = np.full((n, m_max, m_max), np.nan)
    nis = np.empty(n)
    state = initial_state(config, t0=float(trace.t[0]))
    x, P = state.x, state.P
    for k in range(n):
        if k > 0:
            x, P = _propagate(x, P, float(u[k - 1]), config)
        if speed is not None and u[k] > MOTOR_ON_LEVEL:
            y = np.append(y_imu[k], speed[0][k])
            r = np.append(r_imu, speed[1][k] ** 2)
        else:
            y, r = y_imu[k], r_imu
        x, P, iv, S, nis[k] = _update(x, P, y, r, params, use_gyro)
        innov[k, : iv.size] = iv
        Ss[k, : iv.size, : iv.size] = S
        xs[k] = x
        pd[k] = np.diagonal(P)
    return Estimates(
        t=np.asarray(trace.t, dtype=float),
        x=xs,
        P_diag=pd,
        innovations=innov,
        S=Ss,
        nis=nis,
        use_gyro=use_gyro,
    )


def force_estimate(est: Estimates, mass_kg: float) -> FloatArray:
    """``m * beta * v`` along the estimates, N (the collision force of the model)."""
    return mass_kg * est.x[:, IBETA] * est.x[:, IV]
