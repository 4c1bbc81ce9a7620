"""The env's optional detector features: the paper's online detector, fed sample by sample.

:class:`DetectorFeatures` wraps one :class:`detector.detect.OnlineDetector` and turns its
state after each sample into the 5 observation rows (EKF a_x_hat and beta_hat, the
detector's own newest band powers, the latched detection flag).  The band powers are the
ones the detector computed for its rule (``OnlineDetector.latest_powers``): no second
wavelet transform.  Units SI; times in s since the simulator's reset.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from detector.detect import OnlineDetector
from detector.model import IAX, IBETA

FloatArray = NDArray[np.float64]

N_FEATURES = 5
#: Clipping ranges of the detector features (the observation space's bounds).
BETA_LIMIT = 1.0e3  # 1/s, |beta_hat| beyond this is clipped (EKF values are O(10))
BAND_DB_RANGE = (-60.0, 40.0)  # dB re the series variance; low end also = "not yet available"


def feature_bounds(accel_full_scale: float) -> tuple[FloatArray, FloatArray]:
    """Bounds of the 5 features (a_x_hat m/s^2, beta_hat 1/s, 2 band powers dB, flag)."""
    db_lo, db_hi = BAND_DB_RANGE
    lo = np.array([-accel_full_scale, -BETA_LIMIT, db_lo, db_lo, 0.0])
    hi = np.array([accel_full_scale, BETA_LIMIT, db_hi, db_hi, 1.0])
    return lo, hi


def idle_features() -> FloatArray:
    """Features before any estimate: zeros, band powers at the floor, no flag."""
    f = np.zeros(N_FEATURES)
    f[2:4] = BAND_DB_RANGE[0]
    return f


class DetectorFeatures:
    """One online detector and the features of its latest sample.

    Args:
        dt: IMU sample interval, s.
        wavelet: the detector's mother wavelet.
        accel_full_scale: the IMU's accelerometer full scale, m/s^2 (a_x_hat's bound).
        t0: time (s since the reset) that counts as the episode's t = 0 (after the settle).
    """

    def __init__(self, dt: float, wavelet: str, accel_full_scale: float, t0: float) -> None:
        self.detector = OnlineDetector(dt, wavelet=wavelet)
        self._lo, self._hi = feature_bounds(accel_full_scale)
        self._t0 = t0
        self.values = idle_features()
        self.t_detection: float | None = None  # s of control, decision time of the first one
        self.t_collision_estimate: float | None = None  # s of control, its collision estimate

    def push(self, t: float, accel: FloatArray, gyro: FloatArray, u_m: float) -> None:
        """Feed one sample (t s since reset; sensor-frame accel m/s^2, gyro rad/s; u_m)."""
        det = self.detector
        found = det.push(t, accel, gyro, u_m)
        if found and self.t_detection is None:
            self.t_detection = t - self._t0
            self.t_collision_estimate = found[0].t_collision_s - self._t0
        x = det.state.x
        f = idle_features()
        f[0] = x[IAX]
        f[1] = x[IBETA]
        bp = det.latest_powers
        if bp is not None:
            f[2] = bp.accel_db[-1]
            f[3] = bp.beta_db[-1]
        f[4] = 1.0 if self.t_detection is not None else 0.0
        f = np.nan_to_num(f, nan=0.0)  # a failed EKF must not leave the space
        self.values = np.clip(f, self._lo, self._hi)
