"""Score collision detectors against the simulator's ground truth, and judge the scores.

For each trial the detector runs on the recorded IMU trace (read back from the MCAP file,
exactly as a real recording would be) and its detections are matched to the true contact
time t_c (from the trial's ``paddysim.trial`` metadata record):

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

Margin over the clock (:func:`with_clock_margin`): :func:`score_files` also runs the clock
baseline (``detector.baselines.ClockDetector``: one alarm a fixed delay after motor start,
sensing nothing) on every trial; each trial score carries its hit and false alarms minus
the clock's on that trial, so each aggregate carries its detection rate and false alarms
per trial minus the clock's on the same trials.

Judging (:class:`Limits`, :func:`check_limits`, :func:`check_budget`): the pass/fail rule
of ``paddysim score`` (its threshold flags and ``--budget FILE.toml``): every limit that
does not hold, or cannot be measured (no data), is a :class:`Miss`.

Times in s from the first IMU sample.
"""

from __future__ import annotations

import contextlib
import functools
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from detector.detect import Detection, run_online
from detector.io import ReadOptions, read_trace
from detector.pipeline import CLOCK_METHOD, detect, make_detector
from detector.profiles import Profile
from detector.trace import MOTOR_ON_LEVEL
from detector.wavelets import DEFAULT_WAVELET
from paddysim.evaluation.force_quality import ForceQuality, force_quality, robot_mass_kg
from paddysim.evaluation.plugin import PluginError, cached_factory, run_plugin
from paddysim.evaluation.risk_scoring import brier_score, roc_auc, stranding_fire_time
from paddysim.trial.mcap_file import read_ground_truth, read_trial_metadata

SECONDS_PER_MINUTE = 60.0
#: Percentile of the "p95" metrics, %.
P95 = 95.0


@dataclass(frozen=True, kw_only=True)
class ScoringParams:
    """Matching tolerances around the true contact time, s.

    [design, issue 8]: an estimate more than 0.25 s before contact is not a detection of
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
    motor_on_s: float | None = None  # s of motor-on time in the trial (None: unknown)
    stranded: bool | None = None  # the trial's ground-truth outcome (None: unknown)
    p_stranded: float | None = None  # the hit's stranding-risk estimate, in [0, 1]
    t_risk_s: float | None = None  # when that estimate was made, s
    t_strand_s: float | None = None  # when the ground-truth stranding rule first fires, s
    risk_lead_s: float | None = None  # t_strand_s - t_risk_s, s (positive: risk known first)
    t_stranded_now_s: float | None = None  # the stranded-now output (detector.stranded), s
    # stranded trial: stranded-now within STRANDED_NOW_TOLERANCE_S of t_strand_s (1/0);
    # crossing trial: 1 = a stranded-now false alarm; None: no stranded-now rule / wheels
    stranded_now_hit: int | None = None
    hit_over_clock: int | None = None  # hit (1/0) - the clock's hit (None: no contact / clock)
    false_alarms_over_clock: int | None = None  # false_alarms - the clock's on this trial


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
    # the stranded-now output (detector.stranded; trials with wheel channels and a rule)
    stranded_now_trials: int = 0  # trials judged
    stranded_now_detection_rate: float | None = None  # stranded trials detected within 4 s
    stranded_now_false_alarms_per_crossing: float | None = None  # outputs / crossing trials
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
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "heights"}
        out["heights"] = {
            f"{h:g}": {m: getattr(s, m) for m in METRICS} for h, s in sorted(self.heights.items())
        }
        return out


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
#: time (issue 18)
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
    motor_on_s: float | None = None,
    stranded: bool | None = None,
    t_strand_s: float | None = None,
    risk: Callable[[Detection], Any] | None = None,
) -> TrialScore:
    """Score one detector's detections on one trial.

    ``motor_on_s``: the trial's motor-on time, s; ``stranded`` and ``t_strand_s``: its
    outcome and when the stranding rule fired (s); ``risk``: gives the stranding-risk
    estimate (``p_stranded``, ``t_risk_s``) of the hit, or None.
    """
    hit, false = match_detections(detections, t_contact, params)
    est = None if hit is None or risk is None else risk(hit)
    t_risk = None if est is None else float(est.t_risk_s)
    return TrialScore(
        trial=trial,
        height_mm=height_mm,
        t_contact_s=t_contact,
        hit=hit is not None,
        t_collision_s=None if hit is None else hit.t_collision_s,
        t_decision_s=None if hit is None else hit.t_decision_s,
        timing_error_s=None if hit is None else hit.t_collision_s - t_contact,  # type: ignore[operator]
        latency_s=None if hit is None else hit.t_decision_s - t_contact,  # type: ignore[operator]
        false_alarms=false,
        motor_on_s=motor_on_s,
        stranded=stranded,
        p_stranded=None if est is None else float(est.p_stranded),
        t_risk_s=t_risk,
        t_strand_s=t_strand_s,
        risk_lead_s=None if t_risk is None or t_strand_s is None else t_strand_s - t_risk,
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
    false = sum(s.false_alarms for s in scores)
    motor = [s.motor_on_s for s in scores]
    motor_min = (
        None if not scores or any(m is None for m in motor) else sum(motor) / SECONDS_PER_MINUTE  # type: ignore[arg-type]
    )
    return MethodScore(
        method=method,
        wavelet=wavelet,
        mode=mode,
        n_trials=len(scores),
        contact_trials=len(contact),
        detection_rate=len(hits) / len(contact) if contact else None,
        false_alarms=false,
        false_alarm_trials=sum(1 for s in scores if s.false_alarms > 0),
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
        **_risk_metrics(scores),
        **_margins(scores),
        **_stranded_now_metrics(scores),
    )


def _stranded_now_metrics(scores: Sequence[TrialScore]) -> dict[str, Any]:
    judged = [s for s in scores if s.stranded_now_hit is not None]
    stranded = [s.stranded_now_hit for s in judged if s.stranded]
    crossing = [s.stranded_now_hit for s in judged if not s.stranded]
    return {
        "stranded_now_trials": len(judged),
        "stranded_now_detection_rate": float(np.mean(stranded)) if stranded else None,
        "stranded_now_false_alarms_per_crossing": float(np.mean(crossing)) if crossing else None,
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


# -- limits: the pass/fail rule ---------------------------------------------------------


#: Limit name -> (metric of MethodScore, "min" or "max", kind of value for range checks).
LIMIT_METRICS: dict[str, tuple[str, str, str]] = {
    "min_detection_rate": ("detection_rate", "min", "fraction"),
    "max_false_alarms_per_trial": ("false_alarms_per_trial", "max", "count"),
    "max_false_alarms_per_min": ("false_alarms_per_min", "max", "count"),
    "max_abs_error_median_s": ("abs_error_median_s", "max", "time"),
    "max_abs_error_p95_s": ("abs_error_p95_s", "max", "time"),
    "max_latency_median_s": ("latency_median_s", "max", "time"),
    "max_latency_p95_s": ("latency_p95_s", "max", "time"),
    "max_latency_max_s": ("latency_max_s", "max", "time"),
    # CLI only (--max-false-alarm-rate): fraction of trials with a false alarm
    "max_false_alarm_trial_fraction": ("false_alarm_trial_fraction", "max", "fraction"),
}
#: The limits a budget file may set (the CLI-only ones excluded).
BUDGET_LIMITS = tuple(k for k in LIMIT_METRICS if k != "max_false_alarm_trial_fraction")


def check_limit_value(name: str, value: Any, label: str | None = None) -> float:
    """``value`` as a float if it is a possible value of limit ``name``, else ValueError.

    Fractions must lie in [0, 1]; counts, rates and times must be >= 0; all finite.
    ``label`` names the limit in the message (default ``name``).
    """
    kind = LIMIT_METRICS[name][2]
    name = label or name
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name} must be a number, got {type(value).__name__} {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if kind == "fraction" and not 0.0 <= v <= 1.0:
        raise ValueError(f"{name} is a fraction in [0, 1], got {value!r}")
    if v < 0.0:
        unit = " s" if kind == "time" else ""
        raise ValueError(f"{name} must be >= 0{unit}, got {value!r}")
    return v


@dataclass(frozen=True, kw_only=True)
class Limits:
    """Limits on one method's scores (None: not checked); see :data:`LIMIT_METRICS`."""

    min_detection_rate: float | None = None  # 1, in [0, 1]
    max_false_alarms_per_trial: float | None = None
    max_false_alarms_per_min: float | None = None  # per minute of motor-on time
    max_abs_error_median_s: float | None = None  # s
    max_abs_error_p95_s: float | None = None  # s
    max_latency_median_s: float | None = None  # s
    max_latency_p95_s: float | None = None  # s
    max_latency_max_s: float | None = None  # s
    max_false_alarm_trial_fraction: float | None = None  # 1, in [0, 1]

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if v is not None:
                check_limit_value(f.name, v)

    def items(self) -> list[tuple[str, float]]:
        """The set limits as (name, value), in declaration order."""
        return [
            (f.name, getattr(self, f.name))
            for f in fields(self)
            if getattr(self, f.name) is not None
        ]


@dataclass(frozen=True, kw_only=True)
class Miss:
    """A limit that does not hold (``measured`` None: the metric has no data)."""

    method: str
    limit: str
    measured: float | None
    threshold: float
    height_mm: float | None = None

    @property
    def metric(self) -> str:
        """The metric the limit bounds."""
        return LIMIT_METRICS[self.limit][0]

    def line(self) -> str:
        """One line: method (and height), metric, measured value, limit."""
        where = self.method if self.height_mm is None else f"{self.method} at {self.height_mm:g} mm"
        measured = "no data" if self.measured is None else f"{self.measured:.3g}"
        op = ">=" if LIMIT_METRICS[self.limit][1] == "min" else "<="
        return (
            f"{where}: {self.metric} = {measured}, limit {self.limit} "
            f"(must be {op} {self.threshold:g})"
        )


def _measure(score: MethodScore, metric: str) -> float | None:
    if metric == "false_alarm_trial_fraction":
        return score.false_alarm_trials / score.n_trials if score.n_trials else None
    return score.metric(metric)


def check_limits(
    score: MethodScore, limits: Limits, *, height_mm: float | None = None
) -> list[Miss]:
    """Every limit of ``limits`` that ``score`` misses (no data counts as a miss)."""
    out = []
    for name, threshold in limits.items():
        metric, sense, _kind = LIMIT_METRICS[name]
        value = _measure(score, metric)
        ok = value is not None and (value >= threshold if sense == "min" else value <= threshold)
        if not ok:
            out.append(
                Miss(
                    method=score.method,
                    limit=name,
                    measured=value,
                    threshold=threshold,
                    height_mm=height_mm,
                )
            )
    return out


@dataclass(frozen=True, kw_only=True)
class MethodBudget:
    """A budget file's table for one method: its limits overall and per height (mm).

    ``mode`` / ``wavelet`` None: the command line's choice.
    """

    method: str
    mode: str | None = None
    wavelet: str | None = None
    limits: Limits = field(default_factory=Limits)
    heights: dict[float, Limits] = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class Budget:
    """A detection budget: the hit window (None: the default) and one table per method."""

    window: ScoringParams | None
    methods: tuple[MethodBudget, ...]


def check_budget(budget: Budget, scores: Mapping[str, MethodScore]) -> list[Miss]:
    """Every limit of ``budget`` that ``scores`` (method name -> score) misses.

    A height with a limit but no scored trial is a miss ("no data").  A method of the
    budget that was not scored raises KeyError.
    """
    out: list[Miss] = []
    for mb in budget.methods:
        score = scores[mb.method]
        out.extend(check_limits(score, mb.limits))
        for height, limits in sorted(mb.heights.items()):
            sub = score.heights.get(float(height))
            if sub is None:
                out.extend(
                    Miss(method=mb.method, limit=n, measured=None, threshold=v, height_mm=height)
                    for n, v in limits.items()
                )
            else:
                out.extend(check_limits(sub, limits, height_mm=height))
    return out


# -- running detectors on trial files ---------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class TrialFile:
    """A trial recording with its ground truth."""

    trial: str
    path: Path
    height_mm: float
    t_contact_s: float | None
    stranded: bool | None = None


def trial_file(path: str | Path, trial: str | None = None) -> TrialFile:
    """Read a trial's ground truth from its MCAP metadata (ValueError when absent)."""
    p = Path(path)
    meta = read_trial_metadata(p)
    if "summary" not in meta:
        raise ValueError(f"{p}: no paddysim.trial metadata (not a simulated trial?)")
    summary = meta["summary"]
    return TrialFile(
        trial=trial or p.stem,
        path=p,
        height_mm=float(summary.get("height_mm", float("nan"))),
        t_contact_s=summary.get("t_contact_s"),
        stranded=summary.get("stranded"),
    )


@dataclass(frozen=True, kw_only=True)
class RunSpec:
    """One detector to score: a registered ``method`` with its wavelet and mode, or a
    plug-in (see :mod:`paddysim.evaluation.plugin`; then ``method`` is its spec): its ``plugin``
    spec ``MODULE:FACTORY`` (imported where the trial is scored, so worker processes can
    run it) and/or an already loaded ``factory``."""

    method: str
    wavelet: str = DEFAULT_WAVELET
    mode: str = "offline"
    factory: Callable[[], Any] | None = None
    plugin: str | None = None  # "MODULE:FACTORY" of a plug-in
    name: str | None = None  # the name in the output (default: ``method``)

    @property
    def key(self) -> str:
        """The name of this detector in the scores."""
        return self.name or self.method

    @property
    def is_plugin(self) -> bool:
        """Whether this is a plug-in detector (not a registered method)."""
        return self.factory is not None or self.plugin is not None

    def plugin_factory(self) -> Callable[[], Any]:
        """The plug-in's factory: the loaded one, else imported (once per process)."""
        if self.factory is not None:
            return self.factory
        assert self.plugin is not None, "not a plug-in"
        return cached_factory(self.plugin)


@dataclass(frozen=True, kw_only=True)
class ScoreReport:
    """Everything :func:`score_files` measured.

    Attributes:
        methods: one aggregate per run spec, in the given order.
        per_trial: method -> its trial scores.
        estimation: per trial, the estimated vs true collision force (None: not asked).
        skipped: one line per trial that could not be scored.
        n_files: trials given.
    """

    methods: list[MethodScore]
    per_trial: dict[str, list[TrialScore]]
    estimation: list[ForceQuality] | None
    skipped: list[str]
    n_files: int

    def by_method(self) -> dict[str, MethodScore]:
        """Method name -> aggregate."""
        return {m.method: m for m in self.methods}


def motor_on_time_s(motor: np.ndarray | None, dt: float) -> float | None:
    """Motor-on time of a trace, s (samples with u_m > MOTOR_ON_LEVEL times the interval dt)."""
    if motor is None:
        return None
    return float(np.count_nonzero(np.asarray(motor) > MOTOR_ON_LEVEL) * dt)


@dataclass
class _TrialTruth:
    """A trial's metadata and ground truth, read once when first needed."""

    path: Path
    _meta: dict[str, Any] | None = None
    _gt: dict[str, Any] | None = None

    @property
    def meta(self) -> dict[str, Any]:
        if self._meta is None:
            self._meta = read_trial_metadata(self.path)
        return self._meta

    @property
    def gt(self) -> dict[str, Any]:
        if self._gt is None:
            self._gt = read_ground_truth(self.path)
        return self._gt

    def strand_time(self) -> float | None:
        """When the ground-truth stranding rule first fires, s (None: never)."""
        par = self.meta.get("parameters", {})
        on, off = par.get("motor_on_s"), par.get("motor_off_s")
        if on is None or off is None:
            return None
        return stranding_fire_time(self.gt, float(on), float(off))


def _estimation(tf: TrialFile, truth: _TrialTruth, result: Any) -> ForceQuality | None:
    mass = robot_mass_kg(truth.meta)
    if mass is None or result is None or result.estimates is None:
        return None
    return force_quality(
        trial=tf.trial,
        height_mm=tf.height_mm,
        t=result.estimates.t,
        states=result.estimates.x,
        mass_kg=mass,
        gt=truth.gt,
        had_contact=tf.t_contact_s is not None,
    )


def _risk_fn(profile: Profile | None, trace: Any) -> Callable[[Detection], Any] | None:
    """Detection -> its stranding-risk estimate (None: no risk model in the profile)."""
    choose = getattr(profile, "risk_model", None)
    has_wheels = getattr(trace, "wheels", None) is not None
    model = choose(has_wheels) if choose is not None else getattr(profile, "risk", None)
    if model is None:
        return None
    from detector.risk import risk_for_trace

    return lambda det: risk_for_trace(trace, (det,), model)[0]


def _stranded_now(profile: Profile | None, trace: Any) -> float | bool | None:
    """The stranded-now time of the profile's rule on ``trace`` (s, None: never); False
    when not judged (no rule in the profile, or no wheel channels)."""
    params = getattr(profile, "stranded", None)
    if params is None or getattr(trace, "wheels", None) is None:
        return False
    from detector.stranded import stranded_for_trace

    return stranded_for_trace(trace, params)


def clock_detections(trace: Any, profile: Profile | None) -> tuple[Detection, ...]:
    """The clock baseline's detections on ``trace`` (the profile's delay; online and
    offline are the same: one alarm ``delay_s`` after motor start)."""
    return run_online(make_detector(CLOCK_METHOD, profile=profile).online(trace.dt), trace)


def _score_one_trial(
    tf: TrialFile,
    runs: Sequence[RunSpec],
    params: ScoringParams,
    profile: Profile | None,
    estimation: bool,
) -> tuple[dict[str, TrialScore], ForceQuality | None]:
    """Every run spec on one trial; ValueError (not PluginError) = unusable trace."""
    trace = read_trace(tf.path, "mcap", ReadOptions())
    truth = _TrialTruth(path=tf.path)
    risk = _risk_fn(profile, trace)
    t_now = _stranded_now(profile, trace)
    judged = t_now is not False
    t_strand = truth.strand_time() if (risk is not None or judged) and tf.stranded else None
    common = {"motor_on_s": motor_on_time_s(trace.motor, trace.dt), "stranded": tf.stranded}
    out: dict[str, TrialScore] = {}
    first_result = None
    for run in runs:
        if run.is_plugin:
            detections = run_plugin(run.plugin_factory(), trace, spec=run.method, trial=tf.trial)
        else:
            result = detect(
                trace, method=run.method, wavelet=run.wavelet, mode=run.mode, profile=profile
            )
            first_result = first_result or result
            detections = result.detections
        out[run.key] = score_trial(
            tf.trial,
            tf.height_mm,
            tf.t_contact_s,
            detections,
            params,
            t_strand_s=t_strand,
            risk=risk if run.mode == "online" else None,
            **common,
        )
    clock = clock_detections(trace, profile)
    ref = score_trial(tf.trial, tf.height_mm, tf.t_contact_s, clock, params, **common)
    out = {key: with_clock_margin(s, ref) for key, s in out.items()}
    if judged:
        now = None if t_now is False else t_now
        hit_now = stranded_now_hit(tf.stranded, now, t_strand)
        out = {
            key: replace(s, t_stranded_now_s=now, stranded_now_hit=hit_now)
            for key, s in out.items()
        }
    quality = None
    if estimation:
        if first_result is None:
            first_result = detect(trace, method="paper", mode="offline", profile=profile)
        quality = _estimation(tf, truth, first_result)
    return out, quality


def _score_or_skip(
    tf: TrialFile,
    *,
    runs: Sequence[RunSpec],
    params: ScoringParams,
    profile: Profile | None,
    estimation: bool,
) -> tuple[dict[str, TrialScore], ForceQuality | None] | str:
    """:func:`_score_one_trial`, or the reason (text) why the trial cannot be scored."""
    try:
        return _score_one_trial(tf, runs, params, profile, estimation)
    except PluginError:
        raise
    except ValueError as exc:  # ReadError is a ValueError; so is the pipeline's refusal
        return str(exc)


def _for_worker(run: RunSpec) -> RunSpec:
    """``run`` as sent to a worker process: a plug-in by its spec (imported there)."""
    if not run.is_plugin:
        return run
    if run.plugin is None:
        raise ValueError(
            f"{run.key}: scoring in worker processes needs the plug-in's MODULE:FACTORY "
            "spec (RunSpec.plugin), not only a loaded factory"
        )
    return replace(run, factory=None)


def score_files(
    files: Iterable[TrialFile],
    runs: Sequence[RunSpec],
    *,
    params: ScoringParams | None = None,
    profile: Profile | None = None,
    estimation: bool = True,
    progress: bool = False,
    workers: int = 1,
) -> ScoreReport:
    """Run each detector of ``runs`` on each trial and score it.

    ``estimation``: also compare the EKF's collision force with the true ridge force
    (:mod:`paddysim.evaluation.force_quality`; the profile's EKF, as the paper's rule runs it).
    Unreadable or unusable trials are skipped (one line each in ``skipped``); a plug-in
    detector that fails raises :class:`paddysim.evaluation.plugin.PluginError`.  ``workers`` > 1
    scores trials in parallel processes (same results); each worker imports a plug-in by
    its ``plugin`` spec, so a plug-in run with only a ``factory`` is refused there
    (ValueError).
    """
    p = params if params is not None else ScoringParams()
    items = list(files)
    parallel = workers > 1 and len(items) > 1
    if parallel:
        runs = [_for_worker(r) for r in runs]
    per_method: dict[str, list[TrialScore]] = {r.key: [] for r in runs}
    quality: list[ForceQuality] = []
    skipped: list[str] = []
    job = functools.partial(
        _score_or_skip, runs=runs, params=p, profile=profile, estimation=estimation
    )
    with contextlib.ExitStack() as stack:
        if parallel:
            pool = stack.enter_context(ProcessPoolExecutor(min(workers, len(items))))
            stack.callback(pool.shutdown, wait=True, cancel_futures=True)  # first error: stop
            results: Iterable[Any] = pool.map(job, items)
        else:
            results = map(job, items)
        if progress:
            from tqdm import tqdm

            results = tqdm(results, total=len(items), desc="scoring", unit="trial", leave=False)
        for tf, outcome in zip(items, results, strict=True):
            if isinstance(outcome, str):
                skipped.append(f"{tf.trial}: {outcome}")
                continue
            scores, q = outcome
            for method, s in scores.items():
                per_method[method].append(s)
            if q is not None:
                quality.append(q)
    aggregates = [aggregate(r.key, r.wavelet, r.mode, per_method[r.key]) for r in runs]
    return ScoreReport(
        methods=aggregates,
        per_trial=per_method,
        estimation=quality if estimation else None,
        skipped=skipped,
        n_files=len(items),
    )


def trial_rows(per_trial: Mapping[str, Sequence[TrialScore]]) -> list[dict[str, Any]]:
    """Flat rows (method + every TrialScore field) for a CSV file."""
    return [{"method": m, **asdict(s)} for m, scores in per_trial.items() for s in scores]
