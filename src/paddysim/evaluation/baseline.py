"""Compare a score run with an earlier one (``paddysim score --baseline PREV.json``).

The baseline is an earlier ``paddysim score --json`` output (e.g. from the main branch):
its ``methods`` list, each entry keyed by ``method``, with the metrics and their
``heights`` (other keys, such as intervals or provenance, are ignored).  Every limit
metric of every method present in both runs is compared overall, and per height where a
limit applies.  A **budgeted** metric (one a limit of this run applies to) that got worse
than the baseline by more than its tolerance (the budget's ``[tolerance]`` table, in the
metric's unit; 0 when not named) is a regression: ``score`` exits 1.  A budgeted metric
that had a value and now has none (no data) is a regression too.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from paddysim.evaluation.limits import BUDGET_LIMITS, LIMIT_METRICS, Check

#: The metrics compared, with the direction that is better (``min`` limits: higher).
COMPARED: dict[str, str] = {LIMIT_METRICS[k][0]: LIMIT_METRICS[k][1] for k in BUDGET_LIMITS}
#: Float slack of the comparison (JSON round trips are exact; sums of rates are not).
_SLACK = 1e-9


class BaselineError(ValueError):
    """A baseline file that cannot be used (one line naming the file)."""


def load_baseline(path: str | os.PathLike[str]) -> dict[str, dict[str, Any]]:
    """Method name -> its entry of an earlier ``score --json`` output (BaselineError)."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BaselineError(f"--baseline {p}: no such file") from None
    except OSError as exc:
        raise BaselineError(f"--baseline {p}: cannot read it: {exc.strerror}") from None
    except (UnicodeDecodeError, ValueError) as exc:
        raise BaselineError(f"--baseline {p}: not a JSON file ({exc})") from None
    methods = data.get("methods") if isinstance(data, dict) else None
    if not isinstance(methods, list) or not methods:
        raise BaselineError(
            f"--baseline {p}: no 'methods' list (give the output of paddysim score --json)"
        )
    out: dict[str, dict[str, Any]] = {}
    for k, entry in enumerate(methods):
        if not isinstance(entry, dict) or not isinstance(entry.get("method"), str):
            raise BaselineError(f"--baseline {p}: methods[{k}] has no 'method' name")
        out[entry["method"]] = entry
    return out


def _number(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    f = float(v)
    return f if math.isfinite(f) else None


@dataclass(frozen=True, kw_only=True)
class Change:
    """One metric of one method (and height) in this run against the baseline."""

    method: str
    metric: str
    before: float | None
    after: float | None
    height_mm: float | None = None
    budgeted: bool = False
    tolerance: float = 0.0

    @property
    def delta(self) -> float | None:
        """after - before (None when either has no data)."""
        if self.before is None or self.after is None:
            return None
        return self.after - self.before

    @property
    def worsening(self) -> float | None:
        """How much worse than the baseline, in the metric's unit (< 0: better)."""
        d = self.delta
        if d is None:
            return None
        return -d if COMPARED[self.metric] == "min" else d

    @property
    def regressed(self) -> bool:
        """A budgeted metric worse than the baseline beyond its tolerance (or lost)."""
        if not self.budgeted or self.before is None:
            return False
        if self.after is None:
            return True
        w = self.worsening
        return w is not None and w > self.tolerance + _SLACK

    @property
    def where(self) -> str:
        """The method, with the height when per height."""
        return self.method if self.height_mm is None else f"{self.method} at {self.height_mm:g} mm"

    def line(self) -> str:
        """One line: where, metric, baseline -> now (change), and the verdict."""
        before = "no data" if self.before is None else f"{self.before:.3g}"
        after = "no data" if self.after is None else f"{self.after:.3g}"
        change = "" if self.delta is None else f" ({self.delta:+.3g})"
        text = f"{self.where}: {self.metric} {before} -> {after}{change}"
        if self.regressed:
            text += f", worse than the baseline beyond the tolerance {self.tolerance:g}"
        return text


def _rows(entry: Mapping[str, Any], height: float | None) -> Mapping[str, Any] | None:
    if height is None:
        return entry
    heights = entry.get("heights")
    if not isinstance(heights, dict):
        return None
    sub = heights.get(f"{height:g}")
    return sub if isinstance(sub, dict) else None


def compare(
    current: Iterable[Mapping[str, Any]],
    baseline: Mapping[str, Mapping[str, Any]],
    checks: Iterable[Check],
    tolerances: Mapping[str, float] | None = None,
) -> list[Change]:
    """The changes of ``current`` (``MethodScore.to_dict()`` entries) against
    ``baseline`` (:func:`load_baseline`): every compared metric overall, and per height
    where ``checks`` apply a limit; budgeted = a check of this run bounds it."""
    tol = dict(tolerances or {})
    budgeted = {(c.method, c.height_mm, c.metric) for c in checks}
    out: list[Change] = []
    for entry in current:
        method = str(entry["method"])
        prev = baseline.get(method)
        if prev is None:
            continue
        heights = sorted({h for (m, h, _metric) in budgeted if m == method and h is not None})
        for height in [None, *heights]:
            now_rows, prev_rows = _rows(entry, height), _rows(prev, height)
            for metric in COMPARED:
                is_budgeted = (method, height, metric) in budgeted
                if height is not None and not is_budgeted:
                    continue
                out.append(
                    Change(
                        method=method,
                        metric=metric,
                        before=None if prev_rows is None else _number(prev_rows.get(metric)),
                        after=None if now_rows is None else _number(now_rows.get(metric)),
                        height_mm=height,
                        budgeted=is_budgeted,
                        tolerance=tol.get(metric, 0.0),
                    )
                )
    return out
