"""``paddysim score``'s files: per-trial CSV, the score table as CSV, the figure, and
for CI the JUnit XML and Markdown summary (each written atomically)."""

from __future__ import annotations

import argparse
import csv
from typing import Any

from paddysim.commands._score_table import empty_cell_reasons


def write_ci_reports(
    args: argparse.Namespace,
    report: Any,
    params: Any,
    checks: list[Any],
    changes: list[Any],
    failures: list[str],
    other: list[str],
) -> None:
    """--junit-xml and --summary-md (each written atomically)."""
    from paddysim.evaluation.ci_report import junit_xml, summary_markdown, write_text

    if args.junit_xml is not None:
        write_text(args.junit_xml, junit_xml(report.methods, checks, changes, other))
    if args.summary_md is not None:
        text = summary_markdown(
            report.methods,
            checks,
            n_given=report.n_files,
            window=(params.early_tolerance_s, params.late_tolerance_s),
            changes=changes,
            failures=failures,
            budget_name=None if args.budget is None else args.budget.name,
            baseline_name=None if args.baseline is None else args.baseline.name,
        )
        write_text(args.summary_md, text)


def write_outputs(args: argparse.Namespace, report: Any) -> None:
    """--csv, --summary-csv and --plot (the CSV files written atomically)."""
    if args.csv is not None:
        from detector.fileio import atomic_path
        from paddysim.evaluation.runs import trial_rows
        from paddysim.trial.stamp import provenance_columns

        rows = trial_rows(report.per_trial)
        columns = provenance_columns()  # the same in every row: which engine scored them
        rows = [{**row, **columns} for row in rows]
        with atomic_path(args.csv) as tmp, tmp.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    if args.summary_csv is not None:
        from detector.fileio import atomic_path

        rows = summary_rows(report.methods)
        with atomic_path(args.summary_csv) as tmp, tmp.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    if args.plot is not None:
        from paddysim.evaluation.plots import plot_scores

        plot_scores(report.per_trial, args.plot, title=f"{args.wavelet}, {args.mode}")


#: The columns of ``--summary-csv`` after method, mode, wavelet and height_mm.
SUMMARY_COLUMNS = (
    "n_trials",
    "contact_trials",
    "hits",
    "detection_rate",
    "detection_rate_ci",
    "false_alarm_trials",
    "false_alarm_trial_fraction",
    "false_alarm_trial_fraction_ci",
    "false_alarms",
    "false_alarms_per_trial",
    "false_alarms_per_min",
    "abs_error_median_s",
    "abs_error_p95_s",
    "latency_median_s",
    "latency_p95_s",
    "latency_max_s",
    "stranded_now_stranded_trials",
    "stranded_now_hits",
    "stranded_now_detection_rate",
    "stranded_now_detection_rate_ci",
    "stranded_now_crossing_trials",
    "stranded_now_false_alarm_trials",
    "stranded_now_false_alarms_per_crossing",
    "stranded_now_false_alarms_per_crossing_ci",
)


def summary_rows(methods: list[Any]) -> list[dict[str, Any]]:
    """The score table as CSV rows: each method overall (``height_mm`` "all"), then per
    ridge height; an interval as ``*_low``/``*_high`` columns; ``empty_because`` says
    why cells are empty."""
    rows = []
    for s in methods:
        for height, sub in [("all", s), *sorted(s.heights.items())]:
            row: dict[str, Any] = {
                "method": s.method,
                "mode": s.mode,
                "wavelet": s.wavelet,
                "height_mm": height if height == "all" else f"{height:g}",
            }
            for name in SUMMARY_COLUMNS:
                value = getattr(sub, name)
                if name.endswith("_ci"):
                    row[f"{name}_low"], row[f"{name}_high"] = value or ("", "")
                else:
                    row[name] = "" if value is None else value
            row["empty_because"] = "; ".join(empty_cell_reasons(sub))
            rows.append(row)
    return rows
