"""Speed-aided EKF: the paper's filter with the wheel encoders as a velocity measurement.

The paper's ``beta`` is a collision force only when the velocity is known (``m beta v``,
N): from accelerometers alone ``v`` is unobservable (docs/detector.md).  This option adds
one measurement row to the gyro-aided filter of :mod:`detector.estimation.ekf` (same model, same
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
(``experiments/score_speed_ekf.py``); with the motor off the row is left out.  The filter
is :func:`detector.estimation.ekf.run_filter` with this row's
:class:`detector.estimation.ekf.MeasurementModel` (one per sample: the row and its noise
change with the motor and the load).  The
default paper filter is not changed: this is a separate estimator, selected with the
profile's optional ``speed_aid`` section (:func:`estimate_speed_aided`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from detector.estimation.ekf import (
    EkfConfig,
    Estimates,
    MeasurementModel,
    SampleMeasurement,
    run_filter,
)
from detector.estimation.model import IBETA, IV, FloatArray, ModelParams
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
    there and the filter is the gyro-aided EKF of :mod:`detector.estimation.ekf`.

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
    imu_rows = config.measurement.direct
    imu_only = MeasurementModel(direct=imu_rows, r_diag=r_imu, hp_first=True)

    def measurement(k: int) -> SampleMeasurement:
        if speed is not None and u[k] > MOTOR_ON_LEVEL:
            r = np.append(r_imu, speed[1][k] ** 2)
            aided = MeasurementModel(direct=(*imu_rows, IV), r_diag=r, hp_first=True)
            return np.append(y_imu[k], speed[0][k]), aided
        return y_imu[k], imu_only

    t = np.asarray(trace.t, dtype=float)
    return run_filter(config, u, measurement, t=t, m_max=y_imu.shape[1] + 1, t0=float(t[0]))


def force_estimate(est: Estimates, mass_kg: float) -> FloatArray:
    """``m * beta * v`` along the estimates, N (the collision force of the model)."""
    return mass_kg * est.x[:, IBETA] * est.x[:, IV]
