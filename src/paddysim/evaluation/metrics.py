"""Score detections against the simulator's ground truth: matching, per-trial scores and
their aggregates.

For each trial the detections are matched to the true contact time t_c (from the trial's
``paddysim.trial`` metadata record):

* a detection whose estimated collision time lies in
  ``[t_c - early_tolerance_s, t_c + late_tolerance_s]`` is a hit (the closest one if several);
* every other detection is a false alarm (all of them in a trial without contact);
* timing error = estimated collision time - t_c; latency = decision time - t_c (online mode:
  when the detector said so; offline: when the rule had the data it needed).

Aggregates (:class:`MethodScore`, overall and per height): detection rate (hits / trials
with contact), false alarms per trial and per minute of motor-on time, median and p95 of
the absolute timing error, median, p95 and maximum latency of the hits.  Percentiles are
numpy's default (linear interpolation between order statistics); a metric without data
is None.

Margin over the clock (:func:`with_clock_margin`): each trial score carries its hit and
false alarms minus the clock's on that trial (the clock baseline,
``detector.decision.baselines.ClockDetector``: one alarm a fixed delay after motor start, sensing
nothing), so each aggregate carries its detection rate and false alarms per trial minus
the clock's on the same trials.

Times in s from the first IMU sample.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from detector.decision import Detection
from detector.stats import wilson_interval
from paddysim.evaluation.risk_scoring import brier_score, roc_auc

SECONDS_PER_MINUTE = 60.0
#: Percentile of the "p95" metrics, %.
P95 = 95.0


@dataclass(frozen=True, kw_only=True)
class ScoringParams:
    """Matching tolerances around the true contact time, s.

    [design, docs/scoring.md "What a score is"]: an estimate more than 0.25 s before
    contact is not a detection of
    it, and a robot that reverses within 1.0 s of contact escapes (docs/env.md), so a
    collision estimated more than 1.0 s late is of no use.
    """

    early_tolerance_s: float = 0.25  # s, a collision estimate this much before t_c still hits
    late_tolerance_s: float = 1.0  # s, ... and this much after

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{f.name} must be a time >= 0 s, got {v!r}")


@dataclass(frozen=True, kw_only=True)
class TrialScore:
    """One detector on one trial (times in s from the first IMU sample; None: not defined)."""

    trial: str
    height_mm: float
    t_contact_s: float | None
    hit: bool
    t_collision_s: float | None
    t_decision_s: float | None
    timing_error_s: float | None
    latency_s: float | None
    false_alarms: int
    drive_s: float | None = None  # s, the trial's motor-on duration (None: unknown)
    stranded: bool | None = None  # the trial's ground-truth outcome (None: unknown)
    p_stranded: float | None = None  # the hit's stranding-risk estimate, in [0, 1]
    t_risk_s: float | None = None  # when that estimate was made, s
    t_strand_s: float | None = None  # when the ground-truth stranding rule first fires, s
    risk_lead_s: float | None = None  # t_strand_s - t_risk_s, s (positive: risk known first)
    t_stranded_now_s: float | None = (
        None  # the stranded-now output (detector.assessment.stranded), s
    )
    # stranded trial: stranded-now within STRANDED_NOW_TOLERANCE_S of t_strand_s (1/0);
    # crossing trial: 1 = a stranded-now false alarm; None: no stranded-now rule / wheels
    stranded_now_hit: int | None = None
    hit_over_clock: int | None = None  # hit (1/0) - the clock's hit (None: no contact / clock)
    false_alarms_over_clock: int | None = None  # false_alarms - the clock's on this trial
    latency_samples: float | None = None  # latency_s in sample intervals of the trace
    # the sustained-push onset (paddysim.evaluation.push_onset), s, and the decision's
    # latency from it, s (negative: decided before the push was sustained)
    t_push_s: float | None = None
    latency_from_push_s: float | None = None


#: The metrics of a :class:`MethodScore` that limits refer to (None where undefined).
METRICS = (
    "n_trials",
    "contact_trials",
    "detection_rate",
    "false_alarms",
    "false_alarm_trials",
    "false_alarms_per_trial",
    "false_alarms_per_min",
    "motor_on_min",
    "abs_error_median_s",
    "abs_error_p95_s",
    "timing_error_median_s",
    "timing_error_mean_abs_s",
    "latency_median_s",
    "latency_p90_s",
    "latency_p95_s",
    "latency_max_s",
    "risk_trials",
    "risk_auc",
    "risk_brier",
    "risk_lead_median_s",
    "risk_lead_min_s",
    "detection_rate_over_clock",
    "false_alarms_per_trial_over_clock",
    "stranded_now_trials",
    "stranded_now_detection_rate",
    "stranded_now_false_alarms_per_crossing",
)


@dataclass(frozen=True, kw_only=True)
class MethodScore:
    """Aggregate over trials for one (method, wavelet, mode); ``heights`` holds the same
    aggregate per ridge height (mm), without further nesting."""

    method: str
    wavelet: str
    mode: str
    n_trials: int
    contact_trials: int
    detection_rate: float | None  # hits / trials with contact
    false_alarms: int  # detections that match no contact
    false_alarm_trials: int  # trials with at least one false alarm
    false_alarms_per_trial: float | None
    false_alarms_per_min: float | None  # per minute of motor-on time
    motor_on_min: float | None  # min, total motor-on time of the scored trials
    abs_error_median_s: float | None
    abs_error_p95_s: float | None
    timing_error_median_s: float | None  # signed
    timing_error_mean_abs_s: float | None
    latency_median_s: float | None
    latency_p90_s: float | None
    latency_p95_s: float | None
    latency_max_s: float | None
    risk_trials: int  # hits with a stranding-risk estimate (online methods)
    risk_auc: float | None  # ROC AUC of p_stranded against the stranded outcome
    risk_brier: float | None  # Brier score of p_stranded
    risk_lead_median_s: float | None  # stranding rule fires - risk estimated, stranded trials
    risk_lead_min_s: float | None
    # margins over the clock baseline on the same trials (None: the clock was not scored)
    detection_rate_over_clock: float | None = None  # detection_rate - the clock's
    false_alarms_per_trial_over_clock: float | None = None  # false_alarms_per_trial - clock's
    # the stranded-now output (detector.assessment.stranded; trials with wheel channels and a rule)
    stranded_now_trials: int = 0  # trials judged
    stranded_now_detection_rate: float | None = None  # stranded trials detected within 4 s
    stranded_now_false_alarms_per_crossing: float | None = None  # outputs / crossing trials
    # counts and 95 % Wilson intervals (detector.stats.wilson_interval) behind each rate
    # (docs/scoring.md "Counts, intervals and empty cells"); an interval is None where its
    # rate is
    hits: int = 0  # trials with contact whose collision was detected
    detection_rate_ci: tuple[float, float] | None = None
    false_alarm_trial_fraction: float | None = None  # false_alarm_trials / n_trials
    false_alarm_trial_fraction_ci: tuple[float, float] | None = None
    stranded_now_stranded_trials: int = 0  # stranded trials judged
    stranded_now_hits: int = 0  # ... of them detected within 4 s
    stranded_now_detection_rate_ci: tuple[float, float] | None = None
    stranded_now_crossing_trials: int = 0  # crossing trials judged
    stranded_now_false_alarm_trials: int = 0  # ... of them with a stranded-now output
    stranded_now_false_alarms_per_crossing_ci: tuple[float, float] | None = None
    # why the latency metrics are None although there are hits (an offline method decides
    # once the recording has ended), else None
    no_latency_reason: str | None = None
    # latency in sample intervals (one is 50 ms at 20 Hz) and from the sustained-push
    # onset (docs/scoring.md "Latency in samples and from the push")
    latency_median_samples: float | None = None
    latency_p95_samples: float | None = None
    latency_from_push_median_s: float | None = None
    latency_from_push_p95_s: float | None = None
    heights: dict[float, MethodScore] = field(default_factory=dict)

    @property
    def trials(self) -> int:
        """Scored trials (same as ``n_trials``)."""
        return self.n_trials

    def metric(self, name: str) -> float | None:
        """The value of metric ``name`` (one of :data:`METRICS`)."""
        value = getattr(self, name)
        return None if value is None else float(value)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict; ``heights`` keyed by the height in mm as text ("50")."""
        out = {f.name: _plain(getattr(self, f.name)) for f in fields(self) if f.name != "heights"}
        out["heights"] = {
            f"{h:g}": {m: _plain(getattr(s, m)) for m in (*METRICS, *COUNT_KEYS, *LATENCY_KEYS)}
            for h, s in sorted(self.heights.items())
        }
        return out


def _plain(value: Any) -> Any:
    """A JSON-ready value: an interval as a [low, high] list."""
    return list(value) if isinstance(value, tuple) else value


#: The counts and intervals behind the rates (docs/scoring.md "Counts, intervals and empty
#: cells"), in ``to_dict``'s per-height
#: tables too.
COUNT_KEYS = (
    "hits",
    "detection_rate_ci",
    "false_alarm_trial_fraction",
    "false_alarm_trial_fraction_ci",
    "stranded_now_stranded_trials",
    "stranded_now_hits",
    "stranded_now_detection_rate_ci",
    "stranded_now_crossing_trials",
    "stranded_now_false_alarm_trials",
    "stranded_now_false_alarms_per_crossing_ci",
    "no_latency_reason",
)

#: The latency in samples and from the push onset, in ``to_dict``'s per-height tables too.
LATENCY_KEYS = (
    "latency_median_samples",
    "latency_p95_samples",
    "latency_from_push_median_s",
    "latency_from_push_p95_s",
)

#: Why an offline method has no latency.
OFFLINE_NO_LATENCY = (
    "offline: decided once the recording has ended, so no latency (score it online for one)"
)


def rate_interval(k: int, n: int) -> tuple[float, float] | None:
    """The 95 % Wilson interval of the rate k/n, or None when n is 0."""
    return None if n == 0 else wilson_interval(k, n)


def match_detections(
    detections: Sequence[Detection], t_contact: float | None, params: ScoringParams
) -> tuple[Detection | None, int]:
    """The hit (or None) and the number of false alarms among ``detections``."""
    if t_contact is None:
        return None, len(detections)
    lo, hi = t_contact - params.early_tolerance_s, t_contact + params.late_tolerance_s
    inside = [d for d in detections if lo <= d.t_collision_s <= hi]
    if not inside:
        return None, len(detections)
    hit = min(inside, key=lambda d: abs(d.t_collision_s - t_contact))
    return hit, len(detections) - 1


#: s, a stranded-now output counts as detected within this of the ground-truth stranding
#: time (docs/risk.md "Stranded now")
STRANDED_NOW_TOLERANCE_S = 4.0


def stranded_now_hit(
    stranded: bool | None, t_stranded_now: float | None, t_strand: float | None
) -> int | None:
    """Stranded trial: 1 when the stranded-now output is within STRANDED_NOW_TOLERANCE_S
    of the ground-truth stranding time, else 0; crossing trial: 1 when there was an
    output (a false alarm), else 0; None when the outcome is unknown."""
    if stranded is None:
        return None
    if not stranded:
        return int(t_stranded_now is not None)
    ok = t_stranded_now is not None and t_strand is not None
    return int(ok and abs(t_stranded_now - t_strand) <= STRANDED_NOW_TOLERANCE_S)  # type: ignore[operator]


def score_trial(
    trial: str,
    height_mm: float,
    t_contact: float | None,
    detections: Sequence[Detection],
    params: ScoringParams,
    *,
    drive_s: float | None = None,
    stranded: bool | None = None,
    t_strand_s: float | None = None,
    risk: Callable[[Detection], Any] | None = None,
    dt_s: float | None = None,
    t_push_s: float | None = None,
) -> TrialScore:
    """Score one detector's detections on one trial.

    ``drive_s``: the trial's motor-on duration, s; ``stranded`` and ``t_strand_s``: its
    outcome and when the stranding rule fired (s); ``risk``: gives the stranding-risk
    estimate (``p_stranded``, ``t_risk_s``) of the hit, or None; ``dt_s``: the trace's
    sample interval, s (the latency in samples); ``t_push_s``: the sustained-push onset,
    s (:mod:`paddysim.evaluation.push_onset`; the latency from it).
    """
    hit, false = match_detections(detections, t_contact, params)
    est = None if hit is None or risk is None else risk(hit)
    t_risk = None if est is None else float(est.t_risk_s)
    decided = hit is not None and not math.isnan(hit.t_decision_s)
    latency = hit.t_decision_s - t_contact if decided else None  # type: ignore[union-attr,operator]
    from_push = hit.t_decision_s - t_push_s if decided and t_push_s is not None else None  # type: ignore[union-attr]
    return TrialScore(
        trial=trial,
        height_mm=height_mm,
        t_contact_s=t_contact,
        hit=hit is not None,
        t_collision_s=None if hit is None else hit.t_collision_s,
        t_decision_s=None if hit is None or math.isnan(hit.t_decision_s) else hit.t_decision_s,
        timing_error_s=None if hit is None else hit.t_collision_s - t_contact,  # type: ignore[operator]
        # no latency for a decision time of NaN (a method that decides at the end)
        latency_s=(
            None if hit is None or math.isnan(hit.t_decision_s) else hit.t_decision_s - t_contact  # type: ignore[operator]
        ),
        false_alarms=false,
        drive_s=drive_s,
        stranded=stranded,
        p_stranded=None if est is None else float(est.p_stranded),
        t_risk_s=t_risk,
        t_strand_s=t_strand_s,
        risk_lead_s=None if t_risk is None or t_strand_s is None else t_strand_s - t_risk,
        latency_samples=None if latency is None or not dt_s else latency / dt_s,
        t_push_s=t_push_s,
        latency_from_push_s=from_push,
    )


def with_clock_margin(score: TrialScore, clock: TrialScore) -> TrialScore:
    """``score`` with its margin over the clock's score ``clock`` on the same trial: hit
    minus the clock's hit (trials with contact only) and false alarms minus the clock's."""
    if (score.trial, score.t_contact_s) != (clock.trial, clock.t_contact_s):
        raise ValueError(f"clock margin of trial {score.trial} from trial {clock.trial}")
    hit = None if score.t_contact_s is None else int(score.hit) - int(clock.hit)
    return replace(
        score,
        hit_over_clock=hit,
        false_alarms_over_clock=score.false_alarms - clock.false_alarms,
    )


def _margins(scores: Sequence[TrialScore]) -> dict[str, float | None]:
    """Mean margins over the clock: detection rate and false alarms per trial (None if a
    trial has no clock score)."""
    contact = [s.hit_over_clock for s in scores if s.t_contact_s is not None]
    false = [s.false_alarms_over_clock for s in scores]
    ok_hit = bool(contact) and all(h is not None for h in contact)
    ok_false = bool(false) and all(f is not None for f in false)
    return {
        "detection_rate_over_clock": sum(contact) / len(contact) if ok_hit else None,  # type: ignore[arg-type]
        "false_alarms_per_trial_over_clock": sum(false) / len(false) if ok_false else None,  # type: ignore[arg-type]
    }


def _stat(x: list[float], fn: Callable[[np.ndarray], Any]) -> float | None:
    return float(fn(np.asarray(x, dtype=float))) if x else None


def _aggregate_one(method: str, wavelet: str, mode: str, scores: Sequence[TrialScore]):
    contact = [s for s in scores if s.t_contact_s is not None]
    hits = [s for s in contact if s.hit]
    errors = [s.timing_error_s for s in hits if s.timing_error_s is not None]
    abs_errors = [abs(e) for e in errors]
    latencies = [s.latency_s for s in hits if s.latency_s is not None]
    in_samples = [s.latency_samples for s in hits if s.latency_samples is not None]
    from_push = [s.latency_from_push_s for s in hits if s.latency_from_push_s is not None]
    false = sum(s.false_alarms for s in scores)
    motor = [s.drive_s for s in scores]
    motor_min = (
        None if not scores or any(m is None for m in motor) else sum(motor) / SECONDS_PER_MINUTE  # type: ignore[arg-type]
    )
    fa_trials = sum(1 for s in scores if s.false_alarms > 0)
    no_latency = OFFLINE_NO_LATENCY if mode == "offline" and hits and not latencies else None
    return MethodScore(
        method=method,
        wavelet=wavelet,
        mode=mode,
        n_trials=len(scores),
        contact_trials=len(contact),
        detection_rate=len(hits) / len(contact) if contact else None,
        hits=len(hits),
        detection_rate_ci=rate_interval(len(hits), len(contact)),
        false_alarm_trial_fraction=fa_trials / len(scores) if scores else None,
        false_alarm_trial_fraction_ci=rate_interval(fa_trials, len(scores)),
        no_latency_reason=no_latency,
        false_alarms=false,
        false_alarm_trials=fa_trials,
        false_alarms_per_trial=false / len(scores) if scores else None,
        false_alarms_per_min=false / motor_min if motor_min else None,
        motor_on_min=motor_min,
        abs_error_median_s=_stat(abs_errors, np.median),
        abs_error_p95_s=_stat(abs_errors, lambda a: np.percentile(a, P95)),
        timing_error_median_s=_stat(errors, np.median),
        timing_error_mean_abs_s=_stat(abs_errors, np.mean),
        latency_median_s=_stat(latencies, np.median),
        latency_p90_s=_stat(latencies, lambda a: np.percentile(a, 90.0)),
        latency_p95_s=_stat(latencies, lambda a: np.percentile(a, P95)),
        latency_max_s=_stat(latencies, np.max),
        latency_median_samples=_stat(in_samples, np.median),
        latency_p95_samples=_stat(in_samples, lambda a: np.percentile(a, P95)),
        latency_from_push_median_s=_stat(from_push, np.median),
        latency_from_push_p95_s=_stat(from_push, lambda a: np.percentile(a, P95)),
        **_risk_metrics(scores),
        **_margins(scores),
        **_stranded_now_metrics(scores),
    )


def _stranded_now_metrics(scores: Sequence[TrialScore]) -> dict[str, Any]:
    judged = [s for s in scores if s.stranded_now_hit is not None]
    stranded = [s.stranded_now_hit for s in judged if s.stranded]
    crossing = [s.stranded_now_hit for s in judged if not s.stranded]
    hits, false = int(sum(stranded)), int(sum(crossing))  # type: ignore[arg-type]
    return {
        "stranded_now_trials": len(judged),
        "stranded_now_detection_rate": float(np.mean(stranded)) if stranded else None,
        "stranded_now_false_alarms_per_crossing": float(np.mean(crossing)) if crossing else None,
        "stranded_now_stranded_trials": len(stranded),
        "stranded_now_hits": hits,
        "stranded_now_detection_rate_ci": rate_interval(hits, len(stranded)),
        "stranded_now_crossing_trials": len(crossing),
        "stranded_now_false_alarm_trials": false,
        "stranded_now_false_alarms_per_crossing_ci": rate_interval(false, len(crossing)),
    }


def _risk_metrics(scores: Sequence[TrialScore]) -> dict[str, Any]:
    rated = [s for s in scores if s.p_stranded is not None and s.stranded is not None]
    labels = [bool(s.stranded) for s in rated]
    probs = [float(s.p_stranded) for s in rated]  # type: ignore[arg-type]
    leads = [s.risk_lead_s for s in rated if s.stranded and s.risk_lead_s is not None]
    return {
        "risk_trials": len(rated),
        "risk_auc": roc_auc(labels, probs),
        "risk_brier": brier_score(labels, probs),
        "risk_lead_median_s": _stat(leads, np.median),  # type: ignore[arg-type]
        "risk_lead_min_s": _stat(leads, np.min),  # type: ignore[arg-type]
    }


def aggregate(method: str, wavelet: str, mode: str, scores: Sequence[TrialScore]) -> MethodScore:
    """Summary statistics of one detector's trial scores, overall and per height."""
    by_height: dict[float, list[TrialScore]] = {}
    for s in scores:
        by_height.setdefault(float(s.height_mm), []).append(s)
    overall = _aggregate_one(method, wavelet, mode, scores)
    per_height = {h: _aggregate_one(method, wavelet, mode, v) for h, v in sorted(by_height.items())}
    return MethodScore(**{**asdict_shallow(overall), "heights": per_height})


def asdict_shallow(obj: Any) -> dict[str, Any]:
    """A dataclass's fields as a dict, values not converted (unlike ``dataclasses.asdict``)."""
    return {f.name: getattr(obj, f.name) for f in fields(obj)}
