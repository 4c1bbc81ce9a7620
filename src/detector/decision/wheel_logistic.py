"""The wheel-aware online collision detector (method ``"wheel-logistic"``).

It fuses the IMU and the wheel channels: at every sample the
:class:`~detector.decision.wheel_features.WheelFeatures` (pitch, X', Z', gyro rate, motor
effort and wheel speed, each minus its lobe-phase baseline learnt from the run's own free
driving) are combined by a logistic regression into the probability that a ridge contact
began within the last second, and the same alarm logic as method ``logistic``
(:class:`~detector.decision.logistic.AlarmLogic`: ``p_on`` for ``n_confirm`` samples, the
estimate ``lag_s`` before the alarm, re-armed after ``rearm_s`` below ``p_off``) turns it
into detections.  The weights are fitted on simulated training trials and the alarm
logic chosen on validation trials (:mod:`paddysim.studies.tuning.wheel`); the shipped
values live in the detector profile's ``wheel_logistic`` and ``wheel_features`` sections.

It needs the wheel channels: ``push(..., wheels=(speed_left, speed_right, effort_left,
effort_right))`` (rad/s, rad/s, N m, N m); a sample without them raises ValueError.
Recordings without wheel channels keep method ``logistic``
(:func:`detector.pipeline.default_method`).  Strictly causal.
"""

from __future__ import annotations

from detector.decision import Detection, DetectionResult, run_online
from detector.decision.logistic import LogisticDecision, LogisticDetector, LogisticParams
from detector.decision.wheel_features import (
    WheelFeatureParams,
    WheelFeatures,
    wheel_feature_names,
)
from detector.estimation.model import FloatArray
from detector.trace import ImuTrace

WHEEL_METHOD = "wheel-logistic"
#: The one-line error for a recording (or a sample) without the wheel channels.
NO_WHEELS = (
    f"method {WHEEL_METHOD} needs the wheel channels (encoder speeds and motor currents); "
    "this recording has none: use method logistic"
)


class OnlineWheelLogistic(LogisticDecision):
    """The causal wheel-aware detector (one IMU sample and its wheel channels per push)."""

    def __init__(self, dt: float, params: LogisticParams, features: WheelFeatureParams) -> None:
        super().__init__(
            dt,
            params,
            wheel_feature_names(features),
            "the wheel_logistic weights were fitted on other features than "
            "wheel_features make: re-tune the profile (paddysim.studies.tuning.wheel)",
        )
        self._features = WheelFeatures(dt, features)

    def push(
        self,
        t: float,
        accel: FloatArray,
        gyro: FloatArray,
        u_m: float,
        wheels: tuple[float, float, float, float] | None = None,
    ) -> list[Detection]:
        """Add one sample (t s; accel m/s^2, gyro rad/s, sensor frame, (3,); wheels
        ``(speed_left, speed_right, effort_left, effort_right)``, rad/s and N m)."""
        if wheels is None:
            raise ValueError(NO_WHEELS)
        return self.decide(t, self._features.push(accel, gyro, u_m, wheels), u_m)


class WheelLogisticDetector(LogisticDetector):
    """Detector protocol wrapper (offline = the online detector over the whole trace;
    ``features``: :class:`WheelFeatureParams`)."""

    name = WHEEL_METHOD
    feature_params = WheelFeatureParams
    online_type = OnlineWheelLogistic

    def detect(self, trace: ImuTrace) -> DetectionResult:
        """The online detector over the whole trace (ValueError without wheel channels)."""
        if trace.wheels is None:
            raise ValueError(NO_WHEELS)
        return super().detect(trace)


__all__ = ["WHEEL_METHOD", "OnlineWheelLogistic", "WheelLogisticDetector", "run_online"]
