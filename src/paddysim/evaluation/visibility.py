"""How visible a collision is in each IMU axis: the level change around the contact time
on a per-sensor scale ("the collision is visible most in X'", the paper's Figs. 4 and 5;
the calibration's check, docs/calibration.md)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from detector.trace import MOTOR_ON_LEVEL, ImuTrace


@dataclass(frozen=True, kw_only=True)
class VisibilityParams:
    """Windows of :func:`collision_visibility`."""

    # s, length of the windows before and after t_c [design, docs/calibration.md "The X'
    # visibility measure"]
    window: float = 2.0
    gap: float = 0.25  # s, the 'before' window ends this long before t_c [est]


@dataclass(frozen=True, kw_only=True)
class Visibility:
    """How much each IMU axis changes around the collision, on a per-sensor scale.

    ``ratios[k]`` = |mean of axis k in [t_c, t_c + window] - its mean in
    [t_c - gap - window, t_c - gap]| divided by the sensor's scale: the largest standard
    deviation over the motor-on time among that sensor's axes (accelerometer: X', Z';
    gyro: X', Y', Z').  So the two accelerometer axes share one scale (m/s^2) and the three
    gyro axes another (rad/s), as when each sensor's axes are plotted on one common y
    range (the paper's Figs. 4 and 5).  Axes: accel X', accel Z', gyro X', gyro Y', gyro Z'.
    """

    axes: tuple[str, ...]
    ratios: tuple[float, ...]

    @property
    def x_dominant(self) -> bool:
        """True when the X' acceleration changes more than every other axis."""
        return all(self.ratios[0] > r for r in self.ratios[1:])


AXES = ("accel_x", "accel_z", "gyro_x", "gyro_y", "gyro_z")


def collision_visibility(
    trace: ImuTrace, t_contact: float | None, params: VisibilityParams | None = None
) -> Visibility | None:
    """Per-axis level change around ``t_contact`` (s), in units of the sensor's scale.

    Accelerations in m/s^2 and rates in rad/s in the sensor frame; the ratios are
    unitless (see :class:`Visibility`).  Returns None without a contact, without a
    recorded motor command, or when either window leaves the trace.
    """
    p = params if params is not None else VisibilityParams()
    if t_contact is None or trace.motor is None:
        return None
    t = trace.t
    if t_contact - p.gap - p.window < t[0] or t_contact + p.window > t[-1]:
        return None
    before = (t >= t_contact - p.gap - p.window) & (t < t_contact - p.gap)
    after = (t >= t_contact) & (t < t_contact + p.window)
    driving = trace.motor > MOTOR_ON_LEVEL
    accel = trace.accel[:, [0, 2]]
    gyro = trace.gyro
    shift_a = np.abs(accel[after].mean(axis=0) - accel[before].mean(axis=0))
    shift_g = np.abs(gyro[after].mean(axis=0) - gyro[before].mean(axis=0))
    tiny = np.finfo(float).tiny
    scale_a = max(float(accel[driving].std(axis=0).max()), tiny)
    scale_g = max(float(gyro[driving].std(axis=0).max()), tiny)
    ratios = np.concatenate([shift_a / scale_a, shift_g / scale_g])
    return Visibility(axes=AXES, ratios=tuple(float(r) for r in ratios))
