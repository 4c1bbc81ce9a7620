"""The one IMU trace type shared by readers, the simulator and the detector.

Frames: the sensor frame X'-Y'-Z' (REP-103 axes on the robot: X' forward, Y' left,
Z' up; REP-145 signs: a level sensor at rest reads +g on Z').
Units: SI throughout (s, m/s^2, rad/s, rad).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from detector.sensor import STANDARD_GRAVITY  # noqa: F401 (re-exported)
from detector.wheels import WheelChannels

FloatArray = NDArray[np.float64]

#: Motor command above which the motor counts as on (``ImuTrace.motor``, u_m is 0 or 1).
MOTOR_ON_LEVEL = 0.5


@dataclass(frozen=True, kw_only=True)
class ImuTrace:
    """A sampled IMU recording.

    Attributes:
        t: sample times, s, shape (N,), relative to the first sample (t[0] == 0).
        accel: specific force in the sensor frame, m/s^2, shape (N, 3) (X', Y', Z').
        gyro: angular rate in the sensor frame, rad/s, shape (N, 3).
        angles: fused roll, pitch, yaw, rad, shape (N, 3), or None when not recorded.
        motor: motor command u_m (0 = off, 1 = on), shape (N,), or None when unknown.
        t0_stamp_s: absolute stamp of the first sample, s (epoch for real bags,
            0.0 for simulated trials).
        motor_inferred: True when ``motor`` was inferred rather than recorded or given.
        source: a short description of where the trace came from (file name, "sim").
        meta: free-form metadata (units found in headers, topic name, ...).
        wheels: the wheel encoder and current channels at the same times
            (:class:`detector.wheels.WheelChannels`), or None when not recorded.
    """

    t: FloatArray
    accel: FloatArray
    gyro: FloatArray
    angles: FloatArray | None = None
    motor: FloatArray | None = None
    t0_stamp_s: float = 0.0
    motor_inferred: bool = False
    source: str = ""
    meta: dict[str, Any] = field(default_factory=dict)
    wheels: WheelChannels | None = None

    def __post_init__(self) -> None:
        n = np.shape(self.t)[0] if np.ndim(self.t) == 1 else -1
        if n < 0:
            raise ValueError(f"ImuTrace.t must be 1-D, got shape {np.shape(self.t)}")
        for name in ("accel", "gyro", "angles"):
            arr = getattr(self, name)
            if arr is not None and np.shape(arr) != (n, 3):
                raise ValueError(f"ImuTrace.{name} must have shape ({n}, 3), got {np.shape(arr)}")
        if self.motor is not None and np.shape(self.motor) != (n,):
            raise ValueError(f"ImuTrace.motor must have shape ({n},), got {np.shape(self.motor)}")
        if self.wheels is not None and self.wheels.n != n:
            raise ValueError(f"ImuTrace.wheels must have {n} samples, got {self.wheels.n}")

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.shape[0])

    @property
    def dt(self) -> float:
        """Median sample interval, s (NaN for fewer than two samples)."""
        if self.n < 2:
            return float("nan")
        return float(np.median(np.diff(self.t)))

    def head(self, n: int) -> ImuTrace:
        """The first ``n`` samples (all of them when ``n`` >= N), same stamps and metadata.

        What a causal detector had seen by sample ``n - 1``: truncation tests compare its
        detections on ``head(n)`` with those it decided by then on the whole trace.
        """
        if n < 0:
            raise ValueError(f"ImuTrace.head needs n >= 0, got {n}")
        return replace(
            self,
            t=self.t[:n],
            accel=self.accel[:n],
            gyro=self.gyro[:n],
            angles=None if self.angles is None else self.angles[:n],
            motor=None if self.motor is None else self.motor[:n],
            wheels=None if self.wheels is None else self.wheels.head(n),
        )
