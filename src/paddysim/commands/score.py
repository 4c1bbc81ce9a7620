"""``paddysim score``: detection rate, timing error and latency of detectors on simulated
trials, or on any recordings with ``--labels labels.csv`` (:mod:`paddysim.evaluation.labels`).

CI-friendly: ``--budget FILE.toml`` (see :mod:`paddysim.evaluation.budget`) or the threshold flags
``--min-detection-rate``, ``--max-latency`` and ``--max-false-alarm-rate`` turn the scores
into an exit code: 0 every limit holds, 1 a limit is missed (one ``FAIL:`` line each),
2 bad input.  ``--detector MODULE:FACTORY`` scores a user's own detector
(:mod:`paddysim.evaluation.plugin`; the scorer stamps its decisions).  Every row carries its margin
over the clock baseline on the same trials (detection rate and false alarms per trial
minus the clock's).  For CI (:mod:`paddysim.evaluation.ci_report`): ``--junit-xml OUT.xml``
(a test case per method and limit, a failure per miss), ``--summary-md OUT.md`` (the
table with intervals and the budget lines) and ``--baseline PREV.json`` (an earlier
``--json`` output: each metric's change; exit 1 when a budgeted metric got worse beyond
the budget's ``[tolerance]``, :mod:`paddysim.evaluation.baseline`).  The rules live in
:mod:`paddysim.evaluation.metrics` and :mod:`paddysim.evaluation.limits`; this module
registers and checks the options and runs the scoring: what to run is
:mod:`paddysim.commands._score_runs`, the inputs are gathered in
:mod:`paddysim.commands._score_inputs`, the JSON built in
:mod:`paddysim.commands._score_report`, the tables printed by
:mod:`paddysim.commands._score_table` and the files written by
:mod:`paddysim.commands._score_outputs`.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from detector.pipeline import METHODS, MODES, default_method
from detector.spectral.wavelets import WAVELET_NAMES
from paddysim.commands._bounds import MAX_WORKERS, bounded_float, bounded_int
from paddysim.commands._output import check_not_input, check_output
from paddysim.commands.detect import (
    add_ros_topic_arguments,
    add_wavelet_and_mode_arguments,
)
from paddysim.errors import UsageError
from paddysim.evaluation.metrics import ScoringParams
from paddysim.evaluation.plugin import TIME_LIMIT_S as PLUGIN_TIME_LIMIT_S

#: Fewest trials the default --workers scores in parallel processes (a worker's start-up,
#: about a second, is several trials' scoring).
AUTO_PARALLEL_MIN_TRIALS = 8

#: ``--early`` / ``--late`` defaults, s: those of
#: :class:`paddysim.evaluation.metrics.ScoringParams`.
_DEFAULT_WINDOW = ScoringParams()
DEFAULT_EARLY_S = _DEFAULT_WINDOW.early_tolerance_s
DEFAULT_LATE_S = _DEFAULT_WINDOW.late_tolerance_s


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Register ``score``."""
    p = sub.add_parser(
        "score",
        help="score detectors against the simulator's ground truth or labelled recordings",
        description="Run detectors on simulated trials (a sweep directory or MCAP files), or "
        "on any recordings with --labels, and score them against the true contact times.",
    )
    p.add_argument(
        "inputs",
        nargs="*",
        type=Path,
        metavar="DIR|FILE",
        help="sweep directories (with manifest.csv) or trial MCAP files; with --labels, "
        "recordings (any file or rosbag2 directory detect reads; default: every labelled one)",
    )
    p.add_argument(
        "--labels",
        type=Path,
        metavar="LABELS.csv",
        help="the truth of the recordings: columns recording, t_contact_s, optional "
        "stranded and height_mm (docs/scoring.md)",
    )
    add_ros_topic_arguments(p)
    p.add_argument(
        "--method",
        metavar="M[,M...]",
        help=f"methods, comma separated, or 'all' ({', '.join(METHODS)}; default: the "
        "budget's methods, else that of paddysim detect in --mode: paper offline, "
        f"online {default_method('online')}, or wheel-logistic when the first recording "
        "has wheel channels)",
    )
    add_wavelet_and_mode_arguments(p)
    p.add_argument(
        "--profile",
        default="paddysim",
        metavar="NAME|FILE.json",
        help="detector parameters (default paddysim; see paddysim detect --help)",
    )
    p.add_argument(
        "--detector",
        action="append",
        default=[],
        metavar="MODULE:FACTORY",
        help="also score your own detector (FACTORY() -> object with push(t, accel, gyro, "
        "u_m)); its decisions are stamped with the time of the sample whose push returned them",
    )
    p.add_argument(
        "--plugin-time-limit",
        type=bounded_float(0.0, 86_400.0, "s", low_open=True),
        default=PLUGIN_TIME_LIMIT_S,
        metavar="S",
        help="longest a --detector plug-in may take on one trial, s, (0, 86400] "
        f"(default {PLUGIN_TIME_LIMIT_S:g}); past it the run stops (exit 2) naming the trial",
    )
    p.add_argument(
        "--early",
        type=float,
        metavar="S",
        help="a collision estimate up to S s before contact still hits "
        f"(default {DEFAULT_EARLY_S:g})",
    )
    p.add_argument(
        "--late",
        type=float,
        metavar="S",
        help=f"... and up to S s after it (default {DEFAULT_LATE_S:g})",
    )
    p.add_argument(
        "--workers",
        type=bounded_int(1, MAX_WORKERS),
        metavar="N",
        help=f"local worker processes, 1-{MAX_WORKERS} (default: CPU count, as in sweep and "
        f"replicate; fewer than {AUTO_PARALLEL_MIN_TRIALS} trials are scored in this process, "
        "where starting workers would take longer than the scoring)",
    )
    p.add_argument(
        "--strict",
        action="store_true",
        help="a trial that cannot be scored (corrupt, truncated) fails the run (exit 1); "
        "always so with --budget",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--csv", type=Path, metavar="OUT.csv", help="write per-trial scores")
    p.add_argument(
        "--summary-csv",
        type=Path,
        metavar="OUT.csv",
        help="write the score table: one row per method and per method and ridge height, "
        "each rate with its counts and 95 %% Wilson interval",
    )
    p.add_argument("--plot", type=Path, metavar="OUT.png", help="write a figure of the scores")
    p.add_argument(
        "--junit-xml",
        type=Path,
        metavar="OUT.xml",
        help="write a JUnit XML report: a test case per method and limit, a failure per miss",
    )
    p.add_argument(
        "--summary-md",
        type=Path,
        metavar="OUT.md",
        help="write a Markdown summary (table with intervals, budget lines) for a CI step",
    )
    p.add_argument(
        "--baseline",
        type=Path,
        metavar="PREV.json",
        help="an earlier score --json output: print each metric's change; exit 1 when a "
        "budgeted metric got worse beyond the budget's [tolerance]",
    )
    _add_limit_arguments(p)
    p.set_defaults(func=run)


#: What each budget limit bounds, for the help of its flag (units in the metavar).
_LIMIT_HELP = {
    "min_detection_rate": ("R", "fail (exit 1) if the detection rate (a fraction) is below R"),
    "max_false_alarms_per_trial": ("N", "fail if false alarms per trial exceed N"),
    "max_false_alarms_per_min": ("N", "fail if false alarms per minute of motor-on time exceed N"),
    "max_abs_error_median_s": ("S", "fail if the median |timing error| exceeds S s"),
    "max_abs_error_p95_s": ("S", "fail if the p95 |timing error| exceeds S s"),
    "max_latency_median_s": ("S", "fail if the median latency exceeds S s (online methods)"),
    "max_latency_p95_s": ("S", "fail if the p95 latency exceeds S s (online methods)"),
    "max_latency_max_s": ("S", "fail if the largest latency exceeds S s (online methods)"),
}


def limit_flag(name: str) -> str:
    """The flag of budget limit ``name``: the same name, dashed (``--max-latency-p95-s``)."""
    return "--" + name.replace("_", "-")


def _add_limit_arguments(p: argparse.ArgumentParser) -> None:
    """The pass/fail options: a budget file and one flag per budget limit, of the same
    name and statistic."""
    from paddysim.evaluation.limits import BUDGET_LIMITS

    p.add_argument("--budget", type=Path, metavar="FILE.toml", help="limits per method (exit 1)")
    for name in BUDGET_LIMITS:
        metavar, text = _LIMIT_HELP[name]
        p.add_argument(limit_flag(name), type=float, metavar=metavar, help=text)
    p.add_argument(
        "--max-latency",
        type=float,
        metavar="S",
        help="the same as --max-latency-median-s (fail if the median latency exceeds S s)",
    )
    p.add_argument(
        "--max-false-alarm-rate",
        type=float,
        metavar="R",
        help="fail if more than this fraction of trials has a false alarm",
    )


def default_workers(trials: int) -> int:
    """The default --workers for ``trials`` trials: one per core (as ``sweep`` and
    ``replicate``), or 1 below :data:`AUTO_PARALLEL_MIN_TRIALS`."""
    return (os.cpu_count() or 1) if trials >= AUTO_PARALLEL_MIN_TRIALS else 1


def _flag_limits(args: argparse.Namespace) -> Any:
    """The threshold flags as :class:`paddysim.evaluation.limits.Limits` (range-checked)."""
    from paddysim.evaluation.limits import BUDGET_LIMITS, Limits, check_limit_value

    flags = [(name, limit_flag(name), getattr(args, name)) for name in BUDGET_LIMITS]
    flags += [
        ("max_latency_median_s", "--max-latency", args.max_latency),
        ("max_false_alarm_trial_fraction", "--max-false-alarm-rate", args.max_false_alarm_rate),
    ]
    if args.max_latency is not None and args.max_latency_median_s is not None:
        raise UsageError("--max-latency and --max-latency-median-s set the same limit; give one")
    values = {}
    for name, flag, value in flags:
        if value is None:
            continue
        try:
            values[name] = check_limit_value(name, value, label=flag)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    return Limits(**values)


def _window(args: argparse.Namespace, budget: Any) -> Any:
    from paddysim.evaluation.metrics import ScoringParams

    flags = args.early is not None or args.late is not None
    if budget is not None and budget.window is not None:
        if flags:
            raise UsageError("--early/--late and the budget's [window] both set the hit window")
        return budget.window
    early = DEFAULT_EARLY_S if args.early is None else args.early
    late = DEFAULT_LATE_S if args.late is None else args.late
    try:
        return ScoringParams(early_tolerance_s=early, late_tolerance_s=late)
    except ValueError:
        raise UsageError(f"--early and --late must be times >= 0 s, got {early}, {late}") from None


def _load_budget(path: Path | None) -> Any:
    if path is None:
        return None
    from paddysim.evaluation.budget import BudgetError, load_budget

    if not path.is_file():
        raise UsageError(f"--budget {path}: no such file")
    try:
        return load_budget(path, methods=METHODS, modes=MODES, wavelets=WAVELET_NAMES)
    except BudgetError as exc:
        raise UsageError(str(exc)) from None


def run(args: argparse.Namespace) -> int:
    """Score; print a table (or JSON); apply the limits; return the exit code."""
    from detector.profiles import load_profile
    from paddysim.commands._score_inputs import labelled_files, protected_files, trial_files
    from paddysim.commands._score_outputs import write_ci_reports, write_outputs
    from paddysim.commands._score_report import change_dict, json_report
    from paddysim.commands._score_runs import refuse_offline_latency, run_specs
    from paddysim.commands._score_table import print_table
    from paddysim.evaluation.baseline import compare
    from paddysim.evaluation.limits import all_checks
    from paddysim.evaluation.plugin import PluginError
    from paddysim.evaluation.runs import has_wheel_channels, score_files

    if not args.inputs and args.labels is None:
        raise UsageError("give sweep directories or trial files to score, or --labels")
    outputs = (
        ("plot", ".png"),
        ("csv", ".csv"),
        ("summary_csv", ".csv"),
        ("junit_xml", ".xml"),
        ("summary_md", ".md"),
    )
    protected = protected_files(args.inputs) + [p for p in (args.labels, args.baseline) if p]
    for opt, suffix in outputs:
        if getattr(args, opt) is not None:
            flag = "--" + opt.replace("_", "-")
            out = check_output(getattr(args, opt), flag, suffix)
            check_not_input(out, flag, protected)
    if args.csv is not None and args.summary_csv is not None:
        check_not_input(args.summary_csv, "--summary-csv", [args.csv])
    flag_limits = _flag_limits(args)
    budget = _load_budget(args.budget)
    baseline = _load_baseline(args.baseline)
    params = _window(args, budget)
    try:
        profile = load_profile(args.profile)
    except ValueError as exc:
        raise UsageError(f"--profile: {exc}") from None
    files = labelled_files(args) if args.labels is not None else trial_files(args.inputs)
    # the first recording's channels choose the online default (wheel-aware or IMU-only)
    # and whether --method all includes the methods that need wheel channels
    wheels = bool(files) and has_wheel_channels(files[0])
    runs = run_specs(args, budget, has_wheels=wheels, profile=profile)
    refuse_offline_latency(runs, flag_limits, budget, profile)
    try:
        report = score_files(
            files,
            runs,
            params=params,
            profile=profile,
            estimation=args.labels is None,
            progress=not args.json and sys.stderr.isatty(),
            workers=default_workers(len(files)) if args.workers is None else args.workers,
        )
    except PluginError as exc:
        raise UsageError(str(exc)) from None
    if len(report.skipped) == len(files):
        more = f" (and {len(files) - 1} more)" if len(files) > 1 else ""
        raise UsageError(
            f"none of the {len(files)} trials could be scored: {report.skipped[0]}{more}"
        )
    for line in report.skipped:
        print(f"paddysim: warning: skipped {line}", file=sys.stderr)
    scored = report.n_files - len(report.skipped)
    if report.skipped:
        print(f"paddysim: scored {scored} of {report.n_files} trials", file=sys.stderr)
    checks = all_checks(report.by_method(), flag_limits, budget)
    misses = [c.miss() for c in checks if not c.passed]
    strict = args.strict or budget is not None
    failures = [m.line() for m in misses]
    other = []
    if strict and report.skipped:
        why = "--strict" if args.strict else "--budget"
        n = f"{len(report.skipped)} of {report.n_files}"
        other.append(f"{n} trials could not be scored ({why})")
    failures += other
    changes = []
    if baseline is not None:
        changes = compare(
            [s.to_dict() for s in report.methods],
            baseline,
            checks,
            budget.tolerances if budget is not None else {},
        )
        failures += [f"baseline: {c.line()}" for c in changes if c.regressed]
        absent = [m for m in baseline if m not in report.by_method()]
        unmatched = [s.method for s in report.methods if s.method not in baseline]
        for m in unmatched:
            print(f"paddysim: warning: {m} is not in the baseline; not compared", file=sys.stderr)
        if absent:
            print(
                f"paddysim: warning: the baseline's {', '.join(absent)} not scored in this run",
                file=sys.stderr,
            )
    write_outputs(args, report)
    write_ci_reports(args, report, params, checks, changes, failures, other)
    if args.json:
        out = json_report(report, params, misses, failures, profile)
        if baseline is not None:
            out["baseline"] = {
                "file": str(args.baseline),
                "changes": [change_dict(c) for c in changes],
                "regressions": sum(c.regressed for c in changes),
            }
        print(json.dumps(out))
    else:
        print_table(args, report, params, profile)
        if baseline is not None:
            print(f"against the baseline {args.baseline}:")
            for c in changes:
                print(f"  {c.line()}")
        for line in failures:
            print(f"FAIL: {line}")
    return 1 if failures else 0


def _load_baseline(path: Path | None) -> Any:
    if path is None:
        return None
    from paddysim.evaluation.baseline import BaselineError, load_baseline

    try:
        return load_baseline(path)
    except BaselineError as exc:
        raise UsageError(str(exc)) from None
