"""What follows a detection: its stranding risk and the stranded-now output, in one place.

A detected collision is assessed twice (docs/risk.md): ``p_stranded``, the probability
that it strands the robot, from the profile's risk model (:mod:`detector.assessment.risk`: the wheel
model ``risk_wheels`` when the recording has wheel channels, else the IMU-only ``risk``),
and *stranded now*, the first time the robot is judged high-centred or blocked, from the
profile's ``stranded`` rule (:mod:`detector.assessment.stranded`; it needs the wheel channels).
Every user (``paddysim detect``, ``paddysim score``, the env's risk row, the live stream)
goes through this module:

* offline, on a whole recording: :func:`assess` (or a :class:`TraceAssessor`, which
  estimates the risk of one detection at a time, for the scorer);
* online, sample by sample: :class:`OnlineAssessment`, fed one :class:`Sample` per call,
  which runs the causal detector, the risk estimator and the stranded-now rule.

Both give the same numbers (the risk estimator's offline helper is identical to its online
form; the stranded-now rule is one causal pass).  Times in s from the first sample;
accel m/s^2 and gyro rad/s in the sensor frame; wheels rad/s and N m.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import detector.assessment.risk as risk_module
from detector.assessment.risk import RiskEstimate, RiskModel, risk_for_trace
from detector.assessment.stranded import OnlineStranded, StrandedParams, stranded_for_trace
from detector.decision import Detection, OnlineDetecting, accepts_wheels
from detector.profiles import Profile
from detector.trace import FloatArray, ImuTrace

#: One sample of the wheel channels: ``(speed_left, speed_right, effort_left,
#: effort_right)``, rad/s, rad/s, N m, N m (:meth:`detector.wheels.WheelChannels.sample`).
WheelSample = tuple[float, float, float, float]

#: Why a recording's stranded-now output was not judged (:attr:`StrandedNow.reason`).
NO_STRANDED_RULE = "the profile has no stranded-now rule"
NO_WHEEL_CHANNELS = "the recording has no wheel channels"


@dataclass(frozen=True, kw_only=True)
class Sample:
    """One sample of the assessment's input.

    Attributes:
        t: sample time, s.
        accel: specific force (X', Y', Z'), m/s^2, shape (3,).
        gyro: angular rate (X', Y', Z'), rad/s, shape (3,).
        u_m: motor command, 1 (0 off, 1 on).
        wheels: the wheel channels of this sample (:data:`WheelSample`), or None
            without them.
    """

    t: float
    accel: FloatArray
    gyro: FloatArray
    u_m: float
    wheels: WheelSample | None = None


@dataclass(frozen=True, kw_only=True)
class StrandedNow:
    """The stranded-now output of a recording.

    Attributes:
        judged: the rule ran (the profile has one and the recording has wheel channels).
        t_stranded_s: the first time the rule fired, s; None when it never fired or was
            not judged.
        reason: why it was not judged (:data:`NO_STRANDED_RULE`,
            :data:`NO_WHEEL_CHANNELS`); empty when judged.
    """

    judged: bool
    t_stranded_s: float | None = None
    reason: str = ""


@dataclass(frozen=True, kw_only=True)
class Assessment:
    """The offline assessment of a recording's detections (:func:`assess`).

    Attributes:
        detections: the detections assessed, in order.
        risks: one risk estimate per detection (same order); None for a detection whose
            estimate is due after the recording's end, and for all without a risk model.
        risk_model: the model that gave them, or None (the profile has no risk model).
        stranded: the stranded-now output.
    """

    detections: tuple[Detection, ...]
    risks: tuple[RiskEstimate | None, ...]
    risk_model: RiskModel | None
    stranded: StrandedNow


def risk_model_for(profile: Profile | None, *, has_wheels: bool) -> RiskModel | None:
    """The profile's risk model for a recording with (``has_wheels``) or without wheel
    channels (:meth:`detector.profiles.Profile.risk_model`); None without a profile or a
    risk model."""
    return None if profile is None else profile.risk_model(has_wheels)


def _stranded_rule(profile: Profile | None) -> StrandedParams | None:
    return None if profile is None else profile.stranded


class TraceAssessor:
    """The offline assessment of one recording under a profile (None: no risk model, no
    stranded-now rule).

    :meth:`risk` estimates one detection at a time (the scorer asks only for hits);
    :meth:`stranded_now` runs the rule once and keeps its output.
    """

    def __init__(self, trace: ImuTrace, profile: Profile | None) -> None:
        """trace: the recording (its wheel channels choose the risk model)."""
        self.trace = trace
        self.risk_model = risk_model_for(profile, has_wheels=trace.wheels is not None)
        self._rule = _stranded_rule(profile)
        self._stranded: StrandedNow | None = None

    @property
    def judged(self) -> bool:
        """Whether the stranded-now rule applies (a rule and the wheel channels)."""
        return self._rule is not None and self.trace.wheels is not None

    def risk(self, detection: Detection) -> RiskEstimate | None:
        """The risk estimate of ``detection`` (None: no risk model, or due after the
        recording's end)."""
        if self.risk_model is None:
            return None
        return risk_for_trace(self.trace, (detection,), self.risk_model)[0]

    def risks(self, detections: Sequence[Detection]) -> tuple[RiskEstimate | None, ...]:
        """One risk estimate per detection (:meth:`risk`), in order."""
        if self.risk_model is None or not detections:
            return tuple(None for _ in detections)
        return risk_for_trace(self.trace, tuple(detections), self.risk_model)

    def stranded_now(self) -> StrandedNow:
        """The stranded-now output of the recording (computed once)."""
        if self._stranded is None:
            if self._rule is None:
                self._stranded = StrandedNow(judged=False, reason=NO_STRANDED_RULE)
            elif self.trace.wheels is None:
                self._stranded = StrandedNow(judged=False, reason=NO_WHEEL_CHANNELS)
            else:
                t_now = stranded_for_trace(self.trace, self._rule)
                self._stranded = StrandedNow(judged=True, t_stranded_s=t_now)
        return self._stranded


def assess(trace: ImuTrace, detections: Sequence[Detection], profile: Profile | None) -> Assessment:
    """Assess ``detections`` of ``trace`` (s from its first sample) under ``profile``:
    each detection's risk estimate and the recording's stranded-now output."""
    assessor = TraceAssessor(trace, profile)
    return Assessment(
        detections=tuple(detections),
        risks=assessor.risks(detections),
        risk_model=assessor.risk_model,
        stranded=assessor.stranded_now(),
    )


class OnlineRiskEstimating(Protocol):
    """A causal risk estimator (:class:`detector.assessment.risk.OnlineRisk`): fed every sample with
    the detections decided at it, it returns the estimates made at this sample (a
    ``push`` may also declare ``wheels``, :func:`detector.decision.accepts_wheels`)."""

    def push(
        self, t: float, accel: FloatArray, gyro: FloatArray, u_m: float, detections: Any
    ) -> list[RiskEstimate]:
        """Add one sample and its detections; the estimates made now."""
        ...


@dataclass(frozen=True, kw_only=True)
class AssessmentStep:
    """What one sample of :class:`OnlineAssessment` produced.

    Attributes:
        detections: the detections decided at this sample.
        risks: the risk estimates made at this sample.
        t_stranded_s: this sample's time when the stranded-now rule fired first at it,
            s, else None.
    """

    detections: tuple[Detection, ...]
    risks: tuple[RiskEstimate, ...]
    t_stranded_s: float | None = None


class OnlineAssessment:
    """Causal detection, risk and stranded-now, one :class:`Sample` per :meth:`push`.

    Each part whose ``push`` declares ``wheels`` (:func:`detector.decision.accepts_wheels`)
    gets the sample's wheel channels (or None); the others keep their four-argument call.

    Args:
        detector: the causal detector.
        risk: the risk estimator fed its detections, or None (no risk estimates).
        stranded: the stranded-now rule, or None (not judged).
    """

    def __init__(
        self,
        detector: OnlineDetecting,
        *,
        risk: OnlineRiskEstimating | None = None,
        stranded: OnlineStranded | None = None,
    ) -> None:
        self.detector = detector
        self.risk = risk
        self.stranded = stranded
        self._detector_wheels = accepts_wheels(detector.push)
        self._risk_wheels = risk is not None and accepts_wheels(risk.push)
        self.latest_risk: RiskEstimate | None = None
        self.t_stranded_s: float | None = None

    @classmethod
    def for_profile(
        cls,
        profile: Profile,
        dt: float,
        *,
        detector: OnlineDetecting | None = None,
        wheels: bool = False,
        judge_stranded: bool = True,
    ) -> OnlineAssessment:
        """The profile's assessment for samples ``dt`` s apart.

        Args:
            profile: the risk models, the stranded-now rule and (without ``detector``)
                the default online method's parameters.
            dt: sample interval, s.
            detector: the causal detector (None: the profile's default online method
                for samples with or without the wheel channels,
                :func:`detector.pipeline.default_method`).
            wheels: the samples carry the wheel channels (the wheel risk model when the
                profile has one; the stranded-now rule needs them).
            judge_stranded: run the stranded-now rule (when the profile has one and
                ``wheels``).
        """
        if detector is None:
            from detector.pipeline import default_method, make_detector

            method = default_method("online", has_wheels=wheels, profile=profile)
            detector = make_detector(method, profile=profile).online(dt)
        model = risk_model_for(profile, has_wheels=wheels)
        rule = _stranded_rule(profile) if judge_stranded and wheels else None
        return cls(
            detector,
            risk=risk_module.OnlineRisk(dt, model) if model is not None else None,
            stranded=OnlineStranded(dt, rule) if rule is not None else None,
        )

    def push(self, sample: Sample) -> AssessmentStep:
        """Feed one sample; the detections, risk estimates and stranded-now time it gave."""
        s = sample
        if self._detector_wheels:
            found = self.detector.push(s.t, s.accel, s.gyro, s.u_m, wheels=s.wheels)  # type: ignore[call-arg]
        else:
            found = self.detector.push(s.t, s.accel, s.gyro, s.u_m)
        made: list[RiskEstimate] = []
        if self.risk is not None:
            if self._risk_wheels:
                made = self.risk.push(s.t, s.accel, s.gyro, s.u_m, found, wheels=s.wheels)  # type: ignore[call-arg]
            else:
                made = self.risk.push(s.t, s.accel, s.gyro, s.u_m, found)
            if made:
                self.latest_risk = made[-1]
        fired = None
        if self.stranded is not None:
            fired = self.stranded.push(s.t, s.accel, s.gyro, s.u_m, wheels=s.wheels)
            if fired is not None:
                self.t_stranded_s = fired
        return AssessmentStep(detections=tuple(found), risks=tuple(made), t_stranded_s=fired)
