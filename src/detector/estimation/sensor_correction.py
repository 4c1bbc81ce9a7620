"""A fitted correction of the IMU (a profile's optional ``sensor`` section).

``paddysim fit-profile`` measures it on a stationary stretch of a user's recordings:

- ``rotation``: the rotation R (row-major 3x3) that turns the mean specific force at rest
  onto +Z' (the smallest such rotation: no yaw), i.e. levels a sensor mounted with a
  tilt on a robot resting level; applied as ``v = R @ v_sensor`` to accel and gyro;
- ``gyro_bias``: the mean angular rate at rest after the rotation, rad/s, subtracted.

The estimator's gravity (the profile models' ``g``) takes the measured magnitude, so the
accelerometer's scale error along gravity is absorbed there.  A profile without the
section leaves traces as they are.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from detector.trace import FloatArray, ImuTrace

_IDENTITY = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
#: Largest deviation of R^T R from the identity accepted, 1.
_ORTHO_TOL = 1e-6


@dataclass(frozen=True, kw_only=True)
class SensorCorrection:
    """Levelling rotation and gyro bias of a sensor (see the module docstring)."""

    rotation: tuple[float, float, float, float, float, float, float, float, float] = _IDENTITY
    gyro_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)  # rad/s, after the rotation
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        r = self.matrix
        if not (
            np.all(np.isfinite(r))
            and np.allclose(r.T @ r, np.eye(3), atol=_ORTHO_TOL)
            and np.linalg.det(r) > 0
        ):
            raise ValueError("sensor.rotation must be a proper rotation matrix (row-major 3x3)")
        if not np.all(np.isfinite(self.gyro_bias)):
            raise ValueError("sensor.gyro_bias must be finite")

    @property
    def matrix(self) -> FloatArray:
        """R as a (3, 3) array."""
        return np.asarray(self.rotation, dtype=float).reshape(3, 3)

    def apply(self, trace: ImuTrace) -> ImuTrace:
        """``trace`` with accel and gyro rotated by R and the gyro bias removed (the fused
        angles, the motor and wheel channels unchanged)."""
        r = self.matrix
        gyro = trace.gyro @ r.T - np.asarray(self.gyro_bias, dtype=float)
        meta = {**trace.meta, "sensor_correction": True}
        return replace(trace, accel=trace.accel @ r.T, gyro=gyro, meta=meta)

    def to_dict(self) -> dict[str, Any]:
        """The JSON form of the section."""
        return {
            "rotation": list(self.rotation),
            "gyro_bias": list(self.gyro_bias),
            "provenance": self.provenance,
        }


def levelling_rotation(mean_accel: FloatArray) -> FloatArray:
    """The smallest rotation R with R @ mean_accel along +Z (Rodrigues' formula), (3, 3)."""
    a = np.asarray(mean_accel, dtype=float)
    u = a / np.linalg.norm(a)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(u, z)
    s, c = float(np.linalg.norm(axis)), float(u @ z)
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        return np.diag([1.0, -1.0, -1.0])  # upside down: half a turn about X
    k = axis / s
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + s * kx + (1.0 - c) * (kx @ kx)


def corrected(trace: ImuTrace, profile: Any) -> ImuTrace:
    """``trace`` with the profile's sensor correction applied (unchanged without one)."""
    correction = getattr(profile, "sensor", None)
    return trace if correction is None else correction.apply(trace)
