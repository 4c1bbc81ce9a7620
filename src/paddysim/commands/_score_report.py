"""``paddysim score --json``: the one JSON object (scores, window, clock, failures and
misses, force estimation, trial counts, provenance) and a baseline change as a dict."""

from __future__ import annotations

from typing import Any


def json_report(
    report: Any, params: Any, misses: list[Any], failures: list[str], profile: Any
) -> dict[str, Any]:
    """The ``--json`` object of a scoring ``report`` (times in s)."""
    from paddysim.evaluation.force_quality import summarise
    from paddysim.trial.stamp import output_provenance

    estimation = None
    if report.estimation is not None:
        estimation = {
            "summary": summarise(report.estimation),
            "trials": [q.to_dict() for q in report.estimation],
        }
    return {
        "methods": [s.to_dict() for s in report.methods],
        # the physics of the first touch: median sustained-push onset after contact, s
        "push_onset_median_s": push_onset_median_s(report),
        "window": {"early_s": params.early_tolerance_s, "late_s": params.late_tolerance_s},
        "clock": {"delay_s": profile.clock.delay_s, "provenance": profile.clock.provenance},
        "failures": failures,
        "misses": [
            {
                "method": m.method,
                "height_mm": m.height_mm,
                "metric": m.metric,
                "limit": m.limit,
                "measured": m.measured,
                "threshold": m.threshold,
            }
            for m in misses
        ],
        "estimation": estimation,
        "trials": report.n_files - len(report.skipped),
        "trials_given": report.n_files,
        "skipped": report.skipped,
        "provenance": output_provenance(),
    }


def push_onset_median_s(report: Any) -> float | None:
    """Median over the scored trials of (sustained-push onset - contact), s
    (:mod:`paddysim.evaluation.push_onset`; the same for every method: the first run's
    trial scores), or None where no trial has one."""
    import numpy as np

    scores = next(iter(report.per_trial.values()), [])
    onsets = [
        s.t_push_s - s.t_contact_s
        for s in scores
        if s.t_push_s is not None and s.t_contact_s is not None
    ]
    return float(np.median(onsets)) if onsets else None


def change_dict(c: Any) -> dict[str, Any]:
    """A metric's change against the baseline, as in the ``--json`` object."""
    return {
        "method": c.method,
        "height_mm": c.height_mm,
        "metric": c.metric,
        "before": c.before,
        "after": c.after,
        "change": c.delta,
        "budgeted": c.budgeted,
        "tolerance": c.tolerance,
        "regressed": c.regressed,
    }
