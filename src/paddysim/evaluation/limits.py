"""Judge scores: the pass/fail rule of ``paddysim score`` (its threshold flags and
``--budget FILE.toml``, :mod:`paddysim.evaluation.budget`).

:class:`Limits` and :func:`check_limits` for one set of limits, :class:`Budget` and
:func:`check_budget` for a limit table per method: every limit that does not hold, or
cannot be measured (no data), is a :class:`Miss`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from paddysim.evaluation.metrics import MethodScore, ScoringParams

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
    """A detection budget: the hit window (None: the default), one table per method, and
    the worsening each metric may show against a baseline run (metric name -> allowed
    change in its worse direction; metrics not named: 0)."""

    window: ScoringParams | None
    methods: tuple[MethodBudget, ...]
    tolerances: dict[str, float] = field(default_factory=dict)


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


# -- every check, passed or missed (the CI report) ------------------------------------


@dataclass(frozen=True, kw_only=True)
class Check:
    """One limit applied to one method (and height): what was measured and whether it held."""

    method: str
    limit: str
    threshold: float
    measured: float | None
    height_mm: float | None = None

    @property
    def metric(self) -> str:
        """The metric the limit bounds."""
        return LIMIT_METRICS[self.limit][0]

    @property
    def sense(self) -> str:
        """``"min"`` or ``"max"``."""
        return LIMIT_METRICS[self.limit][1]

    @property
    def passed(self) -> bool:
        """The limit holds (a metric without data never does)."""
        v = self.measured
        return v is not None and (
            v >= self.threshold if self.sense == "min" else v <= self.threshold
        )

    def miss(self) -> Miss:
        """This check as a :class:`Miss` (for a check that did not pass)."""
        return Miss(
            method=self.method,
            limit=self.limit,
            measured=self.measured,
            threshold=self.threshold,
            height_mm=self.height_mm,
        )


def _checks(score: MethodScore, limits: Limits, height_mm: float | None) -> list[Check]:
    return [
        Check(
            method=score.method,
            limit=name,
            threshold=threshold,
            measured=_measure(score, LIMIT_METRICS[name][0]),
            height_mm=height_mm,
        )
        for name, threshold in limits.items()
    ]


def all_checks(
    scores: Mapping[str, MethodScore], flags: Limits, budget: Budget | None
) -> list[Check]:
    """Every limit applied: the threshold flags to every method, then the budget's tables
    (overall, then per height; a height without trials is a check without data).  The
    misses among them are exactly :func:`check_limits` + :func:`check_budget`'s."""
    out = [c for score in scores.values() for c in _checks(score, flags, None)]
    for mb in budget.methods if budget is not None else ():
        score = scores[mb.method]
        out += _checks(score, mb.limits, None)
        for height, limits in sorted(mb.heights.items()):
            sub = score.heights.get(float(height))
            if sub is None:
                out += [
                    Check(method=mb.method, limit=n, threshold=v, measured=None, height_mm=height)
                    for n, v in limits.items()
                ]
            else:
                out += _checks(sub, limits, height)
    return out
