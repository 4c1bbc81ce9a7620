"""Live online detection: feed a sample stream to a causal detector, with motor gating.

:func:`run_stream` is the loop of ``paddysim detect --serial``: each
:class:`detector.io.serial_stream.StreamSample` gets its motor command from the given
start/stop times (:func:`detector.io.checks.motor_from_times`, the readers' rule) and goes
to an :class:`detector.assessment.step.OnlineAssessment` (the detector and, optionally, a
stranding-risk estimator); every decision is handed to a callback as it is made.  The
samples are kept so that the session can be written out afterwards
(:meth:`LiveRecord.trace`).  Ctrl-C (KeyboardInterrupt) ends a
session normally.  Times in s from the first sample; accel m/s^2, gyro rad/s, robot axes.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from detector.assessment.risk import RiskEstimate
from detector.assessment.step import OnlineAssessment, OnlineRiskEstimating, Sample
from detector.decision import Detection, OnlineDetecting
from detector.io.checks import motor_from_times
from detector.trace import FloatArray, ImuTrace


def motor_command(t: float, on_s: float | None, off_s: float | None) -> float:
    """u_m at time ``t`` (s): 1 for ``on_s <= t < off_s``, else 0 (None: open-ended)."""
    return float(motor_from_times(np.array([t]), on_s, off_s)[0])


@dataclass(kw_only=True)
class LiveRecord:
    """What a live session saw: samples, detections and risk estimates, in order."""

    t: list[float] = field(default_factory=list)
    accel: list[FloatArray] = field(default_factory=list)
    gyro: list[FloatArray] = field(default_factory=list)
    motor: list[float] = field(default_factory=list)
    detections: list[Detection] = field(default_factory=list)
    risks: list[RiskEstimate] = field(default_factory=list)
    interrupted: bool = False

    @property
    def n(self) -> int:
        """Samples received."""
        return len(self.t)

    def trace(self, *, t0_stamp_s: float, source: str) -> ImuTrace | None:
        """The session as an :class:`ImuTrace` (None without samples)."""
        if not self.t:
            return None
        return ImuTrace(
            t=np.asarray(self.t),
            accel=np.asarray(self.accel),
            gyro=np.asarray(self.gyro),
            motor=np.asarray(self.motor),
            t0_stamp_s=t0_stamp_s,
            source=source,
        )


def run_stream(
    samples: Iterable[Any],
    detector: OnlineDetecting | OnlineAssessment,
    *,
    motor_on_s: float | None = None,
    motor_off_s: float | None = None,
    risk: OnlineRiskEstimating | None = None,
    on_detection: Callable[[Detection], None] | None = None,
    on_risk: Callable[[RiskEstimate], None] | None = None,
) -> LiveRecord:
    """Run ``detector`` over ``samples`` (objects with ``t``, ``accel``, ``gyro``).

    Args:
        samples: the stream, in time order.
        detector: a causal detector (``push(t, accel, gyro, u_m) -> list[Detection]``),
            or a whole :class:`detector.assessment.step.OnlineAssessment` (then ``risk`` must
            be None).
        motor_on_s, motor_off_s: motor start and stop, s (None: on from the start / to
            the end).
        risk: an online stranding-risk estimator (``push(t, accel, gyro, u_m,
            detections) -> list of estimates``,
            :class:`detector.assessment.risk.OnlineRisk`), or None.
        on_detection, on_risk: called with each detection / estimate as it is made.

    Returns the :class:`LiveRecord`; a KeyboardInterrupt ends the loop (``interrupted``).
    """
    if isinstance(detector, OnlineAssessment):
        if risk is not None:
            raise ValueError("run_stream: give the risk estimator in the OnlineAssessment")
        assessment = detector
    else:
        assessment = OnlineAssessment(detector, risk=risk)
    record = LiveRecord()
    try:
        for sample in samples:
            u_m = motor_command(sample.t, motor_on_s, motor_off_s)
            record.t.append(sample.t)
            record.accel.append(sample.accel)
            record.gyro.append(sample.gyro)
            record.motor.append(u_m)
            step = assessment.push(
                Sample(t=sample.t, accel=sample.accel, gyro=sample.gyro, u_m=u_m)
            )
            for det in step.detections:
                record.detections.append(det)
                if on_detection is not None:
                    on_detection(det)
            for est in step.risks:
                record.risks.append(est)
                if on_risk is not None:
                    on_risk(est)
    except KeyboardInterrupt:
        record.interrupted = True
    return record
