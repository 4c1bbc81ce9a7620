"""The env's optional detector features: online detectors fed sample by sample.

:class:`DetectorFeatures` wraps one :class:`detector.decision.paper_rule.OnlineDetector`
(the paper's rule) and turns its state after each sample into observation rows 0-4 of the
features (EKF a_x_hat and beta_hat, the detector's own newest band powers, the latched
detection flag).  The band powers are the ones the detector computed for its rule
(``OnlineDetector.latest_powers``): no second wavelet transform.

Row 5 is the stranding risk (docs/risk.md): the newest ``p_stranded`` of the profile's
:class:`detector.assessment.step.OnlineAssessment`: :class:`detector.assessment.risk.OnlineRisk`
fed the detections of the profile's default online method
(``detector.pipeline.DEFAULT_ONLINE_METHOD``, which decides within about a second of
contact, where the paper's rule takes 3.5-4.5 s), or -1 before the first estimate and
when the profile has no risk model.  Units SI; times in s since the simulator's reset.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from detector.assessment.step import OnlineAssessment, Sample, WheelSample, risk_model_for
from detector.decision.paper_rule import OnlineDetector
from detector.estimation.model import IAX, IBETA
from detector.profiles import Profile

FloatArray = NDArray[np.float64]

N_FEATURES = 6
NO_RISK = -1.0  # row 5 before the first risk estimate (or without a risk model)
#: Detector profile the risk model and its detector come from (detector.profiles).
RISK_PROFILE = "paddysim"
#: Clipping ranges of the detector features (the observation space's bounds).
BETA_LIMIT = 1.0e3  # 1/s, |beta_hat| beyond this is clipped (EKF values are O(10))
BAND_DB_RANGE = (-60.0, 40.0)  # dB re the series variance; low end also = "not yet available"


def feature_bounds(accel_full_scale: float) -> tuple[FloatArray, FloatArray]:
    """Bounds of the 6 features (a_x_hat m/s^2, beta_hat 1/s, 2 band powers dB, flag,
    p_stranded)."""
    db_lo, db_hi = BAND_DB_RANGE
    lo = np.array([-accel_full_scale, -BETA_LIMIT, db_lo, db_lo, 0.0, NO_RISK])
    hi = np.array([accel_full_scale, BETA_LIMIT, db_hi, db_hi, 1.0, 1.0])
    return lo, hi


def idle_features() -> FloatArray:
    """Features before any estimate: zeros, band powers at the floor, no flag, no risk."""
    f = np.zeros(N_FEATURES)
    f[2:4] = BAND_DB_RANGE[0]
    f[5] = NO_RISK
    return f


class RiskFeature:
    """The stranding-risk estimate of the newest online detection (docs/risk.md): the
    profile's :class:`detector.assessment.step.OnlineAssessment` (its default online method's
    detector and its risk model; no stranded-now rule).

    Args:
        dt: IMU sample interval, s.
        t0: time (s since the reset) of the episode's t = 0.
        profile: a :class:`detector.profiles.Profile` (its risk models and the default
            online method's parameters).
        wheels: the samples will carry the wheel channels (``proprioception=True``): the
            profile's wheel risk model (``risk_wheels``) when it has one, else its
            IMU-only ``risk`` (:meth:`detector.profiles.Profile.risk_model`).
    """

    def __init__(self, dt: float, t0: float, profile: Profile, *, wheels: bool = False) -> None:
        self.model = risk_model_for(profile, has_wheels=wheels)
        self._t0 = t0
        self.assessment = OnlineAssessment.for_profile(
            profile, dt, wheels=wheels, judge_stranded=False
        )

    @property
    def uses_wheels(self) -> bool:
        """True when the risk model uses wheel features (the row then depends on them)."""
        return bool(getattr(self.model, "uses_wheels", False))

    def push(
        self,
        t: float,
        accel: FloatArray,
        gyro: FloatArray,
        u_m: float,
        wheels: WheelSample | None = None,
    ) -> None:
        """Feed one sample (t s since reset) to the detector and the risk estimator.

        ``wheels``: ``(speed_left, speed_right, effort_left, effort_right)`` (rad/s, N m,
        the plug-in convention of :meth:`detector.wheels.WheelChannels.sample`), or None
        without proprioception; passed on to whichever of the two declares a ``wheels``
        parameter (:func:`detector.decision.accepts_wheels`; an IMU-only estimator gets
        the old call).
        """
        if self.assessment.risk is None:
            return
        self.assessment.push(Sample(t=t, accel=accel, gyro=gyro, u_m=u_m, wheels=wheels))

    @property
    def p_stranded(self) -> float | None:
        """Newest estimate's probability of stranding, or None before the first one."""
        latest = self.assessment.latest_risk
        return None if latest is None else float(latest.p_stranded)

    @property
    def t_risk(self) -> float | None:
        """When the newest estimate was made, s of control, or None."""
        latest = self.assessment.latest_risk
        return None if latest is None else float(latest.t_risk_s) - self._t0


class DetectorFeatures:
    """One online detector and the features of its latest sample.

    Args:
        dt: IMU sample interval, s.
        wavelet: the detector's mother wavelet.
        accel_full_scale: the IMU's accelerometer full scale, m/s^2 (a_x_hat's bound).
        t0: time (s since the reset) that counts as the episode's t = 0 (after the settle).
        risk_profile: detector profile for the risk row (None: the row stays -1).
        wheels: the samples carry the wheel channels (the risk row's model uses them).
    """

    def __init__(
        self,
        dt: float,
        wavelet: str,
        accel_full_scale: float,
        t0: float,
        risk_profile: Profile | None = None,
        *,
        wheels: bool = False,
    ) -> None:
        self.detector = OnlineDetector(dt, wavelet=wavelet)
        self.risk = (
            RiskFeature(dt, t0, risk_profile, wheels=wheels) if risk_profile is not None else None
        )
        self._lo, self._hi = feature_bounds(accel_full_scale)
        self._t0 = t0
        self.values = idle_features()
        self.t_detection: float | None = None  # s of control, decision time of the first one
        self.t_collision_estimate: float | None = None  # s of control, its collision estimate

    def push(
        self,
        t: float,
        accel: FloatArray,
        gyro: FloatArray,
        u_m: float,
        wheels: WheelSample | None = None,
    ) -> None:
        """Feed one sample (t s since reset; sensor-frame accel m/s^2, gyro rad/s; u_m;
        ``wheels`` as :meth:`RiskFeature.push`, None without proprioception)."""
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
        if self.risk is not None:
            self.risk.push(t, accel, gyro, u_m, wheels)
            p = self.risk.p_stranded
            f[5] = NO_RISK if p is None else p
        f = np.nan_to_num(f, nan=0.0)  # a failed EKF must not leave the space
        self.values = np.clip(f, self._lo, self._hi)
