"""The tuning's scores: a detector's detections on tuning trials, aggregated by the scorer
(:mod:`paddysim.evaluation.metrics`, its default hit window), and the objectives the
tuning maximises."""

from __future__ import annotations

from collections.abc import Sequence

from detector.decision import Detection
from detector.pipeline import detect
from detector.profiles import Profile
from paddysim.evaluation.metrics import MethodScore, ScoringParams, aggregate, score_trial
from paddysim.trial.record import TrialRecord


def score(
    trials: Sequence[TrialRecord],
    dets: Sequence[Sequence[Detection]],
    method: str,
    wavelet: str,
    mode: str,
) -> MethodScore:
    """Aggregate scores (the scorer's default hit window) of detections per trial."""
    params = ScoringParams()
    scores = [
        score_trial(tr.label, tr.height_mm, tr.t_contact_s, d, params, drive_s=tr.drive_s)
        for tr, d in zip(trials, dets, strict=True)
    ]
    return aggregate(method, wavelet, mode, scores)


#: (method, trial label) pairs whose detector raised (a diverged EKF: non-finite estimates)
FAILURES: list[tuple[str, str]] = []


def run_method(
    trials: Sequence[TrialRecord], profile: Profile, method: str, wavelet: str, mode: str
) -> list[Sequence[Detection]]:
    """Detections of ``method`` on every trial (none where the detector fails: the trial
    is recorded in :data:`FAILURES` and scored as a miss)."""
    out = []
    for tr in trials:
        try:
            dets = detect(tr.imu, method=method, wavelet=wavelet, mode=mode, profile=profile)
            out.append(dets.detections)
        except ValueError:
            FAILURES.append((f"{method}/{wavelet}/{mode}", tr.label))
            out.append(())
    return out


def objective(agg: MethodScore) -> float:
    """Detection rate - false alarms per trial - 0.5 x mean |timing error| (s)."""
    err = agg.timing_error_mean_abs_s if agg.timing_error_mean_abs_s is not None else 1.0
    return (agg.detection_rate or 0.0) - (agg.false_alarms_per_trial or 0.0) - 0.5 * err


def latency_objective(
    agg: MethodScore, *, fa_weight: float, median_s: float, p95_s: float
) -> float:
    """An online detector's targets as one number: rate - ``fa_weight`` x FA/trial -
    latency excess over ``median_s`` (median) and ``p95_s`` (p95) - 0.05 x median latency
    (s; prefers the faster of equals; a missing latency counts as 2 s)."""
    med = agg.latency_median_s if agg.latency_median_s is not None else 2.0
    p95 = agg.latency_p95_s if agg.latency_p95_s is not None else 2.0
    return (
        (agg.detection_rate or 0.0)
        - fa_weight * (agg.false_alarms_per_trial or 0.0)
        - max(0.0, med - median_s)
        - max(0.0, p95 - p95_s)
        - 0.05 * med
    )


def target_objective(agg: MethodScore) -> float:
    """The fast detector's targets as one number: rate - 3 x FA/trial - latency excess over 0.5 s
    (median) and 1.0 s (p95) - 0.05 x median latency (s)."""
    return latency_objective(agg, fa_weight=3.0, median_s=0.5, p95_s=1.0)
