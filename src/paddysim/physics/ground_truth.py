"""The simulator's ground truth of a trial, sampled on the IMU's time base.

Frames: world frame W (REP-103: X along the tank's travel direction, Y left, Z up,
origin on the bed surface at the robot's start line). Units SI.
"""

from __future__ import annotations

from dataclasses import dataclass

from detector.trace import FloatArray


@dataclass(frozen=True, kw_only=True)
class GroundTruthSeries:
    """Ground truth sampled at ``t`` (the ground-truth rate, a multiple of the IMU rate).

    Attributes:
        t: times, s, shape (M,), same time base as the IMU trace (0 = trial start).
        pos: base-link position in W, m, (M, 3).
        quat: base-link orientation, unit quaternion (w, x, y, z) W <- body, (M, 4).
        linvel: base-link linear velocity in W, m/s, (M, 3).
        angvel: base-link angular velocity in the body frame, rad/s, (M, 3).
        ridge_force: net force of the ridge on the robot in W, N, (M, 3).
        ridge_normal: sum of robot-ridge contact normal forces, N, (M,).
        buoyancy: net buoyancy force on the robot in W, N, (M, 3).
        drag: net water-drag force on the robot in W, N, (M, 3).
        wheel_load: normal load on the left and right wheel (bed + ridge), N, (M, 2).
        motor: motor command u_m applied (mean of both wheels, 0..1), (M,).
    """

    t: FloatArray
    pos: FloatArray
    quat: FloatArray
    linvel: FloatArray
    angvel: FloatArray
    ridge_force: FloatArray
    ridge_normal: FloatArray
    buoyancy: FloatArray
    drag: FloatArray
    wheel_load: FloatArray
    motor: FloatArray
