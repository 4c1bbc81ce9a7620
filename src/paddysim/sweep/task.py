"""One trial of a sweep, as a worker runs it: the task, the trial function's protocol and
the manifest row it becomes (a crashing trial is a ``failed`` row, not a crashed sweep)."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from paddysim.sweep.manifest import ManifestRow
from paddysim.sweep.plan import TrialPlan
from paddysim.trial.results import TrialSummary


class TrialFn(Protocol):
    """A trial function: simulate ``config`` with ``seed``, write the MCAP to ``path``."""

    def __call__(self, config: Any, seed: int, path: Path) -> TrialSummary: ...


@dataclass(frozen=True, kw_only=True)
class TrialTask:
    """What a worker needs to run one trial (picklable).

    Attributes:
        plan: the trial.
        out_dir: the sweep directory, absolute (shared by all workers).
        trial_fn: the trial function.
        config_fn: builds the trial function's config from ``plan``.
    """

    plan: TrialPlan
    out_dir: str
    trial_fn: TrialFn
    config_fn: Callable[[TrialPlan], Any]


def failed_summary(plan: TrialPlan, error: str) -> TrialSummary:
    """The summary of ``plan``'s trial when it failed with ``error`` (one line)."""
    return TrialSummary(height_mm=plan.height_mm, seed=plan.seed, status="failed", error=error)


def failed_row(plan: TrialPlan, error: str) -> ManifestRow:
    """The manifest row of ``plan``'s trial when it failed with ``error``."""
    return ManifestRow(trial_id=plan.trial_id, summary=failed_summary(plan, error))


def _one_line(text: str) -> str:
    return " ".join(text.split())


def run_trial_task(task: TrialTask) -> ManifestRow:
    """Run one trial; any exception of the trial function becomes a ``failed`` row.

    The row's ``height_mm``, ``seed`` and ``file`` come from the plan (``file`` is empty
    when no file was written), ``wall_s`` is the wall time of the whole task, s.
    """
    plan = task.plan
    path = Path(task.out_dir) / plan.file
    start = time.perf_counter()
    try:
        summary = task.trial_fn(task.config_fn(plan), plan.seed, path)
        if not isinstance(summary, TrialSummary):
            raise TypeError(f"trial function returned {type(summary).__name__}, not TrialSummary")
    except Exception as exc:  # a crashing trial is a failed row, not a crashed sweep
        summary = failed_summary(plan, f"{type(exc).__name__}: {exc}")
    wall_s = time.perf_counter() - start
    summary = dataclasses.replace(
        summary,
        height_mm=plan.height_mm,
        seed=plan.seed,
        error=_one_line(summary.error),
        file=plan.file if path.is_file() else "",
        wall_s=wall_s,
    )
    if summary.status == "ok" and not summary.file:
        summary = dataclasses.replace(summary, status="failed", error="no file was written")
    return ManifestRow(trial_id=plan.trial_id, summary=summary)
