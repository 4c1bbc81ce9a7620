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
parses, runs and prints.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

from detector.io import ReadError
from detector.io.mcap_reader import MCAP_MAGIC
from detector.pipeline import METHODS, MODES, default_method
from detector.wavelets import WAVELET_NAMES
from paddysim.commands._bounds import MAX_WORKERS, bounded_float, bounded_int
from paddysim.commands._output import check_not_input, check_output
from paddysim.commands.detect import (
    add_ros_topic_arguments,
    add_wavelet_and_mode_arguments,
    ros_options,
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
        f"{default_method('online')} online)",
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


def _methods(text: str) -> list[str]:
    """``--method``'s list, each method once, in the given order."""
    if text == "all":
        return list(METHODS)
    out = list(dict.fromkeys(m.strip() for m in text.split(",") if m.strip()))
    bad = [m for m in out if m not in METHODS]
    if bad or not out:
        raise UsageError(
            f"--method: unknown {', '.join(bad) or 'empty list'}; "
            f"choose from {', '.join(METHODS)} or all"
        )
    return out


def _trial_files(inputs: list[Path]) -> list[Any]:
    """The trials of the inputs, each file once (a sweep or file given twice is scored
    once, with a warning)."""
    from paddysim.evaluation.runs import TrialFile, trial_file
    from paddysim.sweep.manifest import ManifestError, read_manifest

    files: list[TrialFile] = []
    for path in _unique_inputs(inputs):
        if path.is_dir():
            manifest = path / "manifest.csv"
            if not manifest.is_file():
                raise UsageError(
                    f"{path}: no manifest.csv (not a sweep directory; score other "
                    "recordings with --labels)"
                )
            try:
                rows = read_manifest(manifest)
            except ManifestError as exc:
                raise UsageError(f"{manifest}: {exc}") from None
            files.extend(
                TrialFile(
                    trial=row.trial_id,
                    path=path / row.summary.file,
                    height_mm=row.summary.height_mm,
                    t_contact_s=row.summary.t_contact_s,
                    stranded=row.summary.stranded,
                )
                for row in rows
                if row.summary.status == "ok"
            )
        elif path.is_file():
            try:
                files.append(trial_file(path))
            except ReadError as exc:
                if not _is_mcap(path):  # not a trial file at all: a usage error
                    raise UsageError(str(exc)) from None
                # a corrupt trial: a bad trial, skipped (and counted) when scored
                tf = TrialFile(trial=path.stem, path=path, height_mm=math.nan, t_contact_s=None)
                files.append(tf)
            except ValueError as exc:  # readable, but not a simulated trial
                raise UsageError(str(exc)) from None
        else:
            raise UsageError(f"{path}: no such file or directory")
    files = _unique_files(files)
    if not files:
        raise UsageError("no finished trials to score")
    missing = [str(f.path) for f in files if not (f.path.is_file() or f.path.is_dir())]
    if missing:
        raise UsageError(
            f"trial file missing: {missing[0]}"
            + (f" (+{len(missing) - 1} more)" if len(missing) > 1 else "")
        )
    return files


def _labelled_files(args: argparse.Namespace) -> list[Any]:
    """The recordings of ``--labels``: the given inputs (each must have a row), or every
    labelled recording; read like ``paddysim detect`` reads them."""
    from detector.io import ReadOptions
    from paddysim.evaluation.labels import LabelError, match_labels, read_labels
    from paddysim.evaluation.runs import TrialFile

    try:
        labels = match_labels(
            read_labels(args.labels), _unique_inputs(args.inputs), str(args.labels)
        )
    except LabelError as exc:
        raise UsageError(str(exc)) from None
    options = ReadOptions(**ros_options(args))
    files = []
    for lab in labels:
        if not (lab.recording.is_file() or lab.recording.is_dir()):
            raise UsageError(
                f"{lab.recording}: no such file or directory ({args.labels.name} line {lab.line})"
            )
        files.append(
            TrialFile(
                trial=lab.recording.name,
                path=lab.recording,
                height_mm=lab.height_mm,
                t_contact_s=lab.t_contact_s,
                stranded=lab.stranded,
                labelled=True,
                fmt="auto",
                options=options,
            )
        )
    return _unique_files(files)


def _is_mcap(path: Path) -> bool:
    """The file starts with the MCAP magic (it may still be truncated or corrupt)."""
    with path.open("rb") as f:
        return f.read(len(MCAP_MAGIC)) == MCAP_MAGIC


def _unique_inputs(inputs: list[Path]) -> list[Path]:
    """``inputs`` without repeats (same resolved path), warning about each repeat."""
    seen: set[Path] = set()
    out = []
    for path in inputs:
        key = path.resolve()
        if key in seen:
            print(f"paddysim: warning: {path} given twice; scored once", file=sys.stderr)
            continue
        seen.add(key)
        out.append(path)
    return out


def _unique_files(files: list[Any]) -> list[Any]:
    """Trial files without repeats (a file given alone and in its sweep is scored once)."""
    by_path: dict[Path, Any] = {}
    for tf in files:
        key = tf.path.resolve()
        if key in by_path:
            print(
                f"paddysim: warning: trial file {tf.path} given twice; scored once",
                file=sys.stderr,
            )
            continue
        by_path[key] = tf
    return list(by_path.values())


def _protected(inputs: list[Path]) -> list[Path]:
    """The files an output must not replace: each input file, and each sweep
    directory's manifest, sweep record and trial files."""
    from paddysim.sweep import directory as sweep
    from paddysim.sweep import plan as sweep_plan

    out: list[Path] = []
    for path in inputs:
        if path.is_dir():
            out += [path / sweep.MANIFEST_FILE, path / sweep.SWEEP_FILE]
            trials = path / sweep_plan.TRIALS_DIR
            if trials.is_dir():
                out += sorted(trials.iterdir())
        else:
            out.append(path)
    return out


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


def _runs(args: argparse.Namespace, budget: Any) -> list[Any]:
    """What to score: --method's methods, the budget's tables, then each --detector."""
    from paddysim.evaluation.plugin import PluginError, load_factory
    from paddysim.evaluation.runs import RunSpec

    default = default_method(args.mode)  # the same default as paddysim detect
    names = _methods(args.method or default) if args.method or budget is None else []
    tables = {} if budget is None else {mb.method: mb for mb in budget.methods}
    names += [n for n in tables if n not in names and ":" not in n]
    plugins = list(dict.fromkeys([*args.detector, *(n for n in tables if ":" in n)]))
    runs = []
    for name in names:
        mb = tables.get(name)
        runs.append(
            RunSpec(
                method=name,
                wavelet=(mb.wavelet if mb and mb.wavelet else args.wavelet),
                mode=(mb.mode if mb and mb.mode else args.mode),
            )
        )
    for spec in plugins:
        try:
            factory = load_factory(spec)
        except PluginError as exc:
            raise UsageError(str(exc)) from None
        runs.append(
            RunSpec(
                method=spec,
                wavelet="-",
                mode="online",
                factory=factory,
                plugin=spec,
                time_limit_s=args.plugin_time_limit,
            )
        )
    return runs


def _refuse_offline_latency(runs: list[Any], flags: Any, budget: Any, profile: Any) -> None:
    """UsageError when a latency limit applies to a run that decides at the end of the
    recording (offline, not causal): it has no latency to check."""
    from paddysim.evaluation.runs import decides_at_end

    tables = {} if budget is None else {mb.method: mb for mb in budget.methods}
    for run in runs:
        if not decides_at_end(run, profile):
            continue
        named = [n for n, _ in flags.items() if n.startswith("max_latency")]
        mb = tables.get(run.method)
        if mb is not None:
            limits = [mb.limits, *mb.heights.values()]
            named += [n for lim in limits for n, _ in lim.items() if n.startswith("max_latency")]
        if named:
            raise UsageError(
                f"{run.method} runs offline: it decides once the recording has ended, so it "
                f"has no latency; drop {', '.join(dict.fromkeys(named))} for it or score it "
                'online (--mode online, or mode = "online" in its budget table)'
            )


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
    from paddysim.evaluation.baseline import compare
    from paddysim.evaluation.limits import all_checks
    from paddysim.evaluation.plugin import PluginError
    from paddysim.evaluation.runs import score_files

    if not args.inputs and args.labels is None:
        raise UsageError("give sweep directories or trial files to score, or --labels")
    outputs = (
        ("plot", ".png"),
        ("csv", ".csv"),
        ("summary_csv", ".csv"),
        ("junit_xml", ".xml"),
        ("summary_md", ".md"),
    )
    protected = _protected(args.inputs) + [p for p in (args.labels, args.baseline) if p]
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
    runs = _runs(args, budget)
    _refuse_offline_latency(runs, flag_limits, budget, profile)
    files = _labelled_files(args) if args.labels is not None else _trial_files(args.inputs)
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
    _write_outputs(args, report)
    _write_ci_reports(args, report, params, checks, changes, failures, other)
    if args.json:
        out = _json(report, params, misses, failures, profile)
        if baseline is not None:
            out["baseline"] = {
                "file": str(args.baseline),
                "changes": [_change_dict(c) for c in changes],
                "regressions": sum(c.regressed for c in changes),
            }
        print(json.dumps(out))
    else:
        _print_table(args, report, params, profile)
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


def _change_dict(c: Any) -> dict[str, Any]:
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


def _write_ci_reports(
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


def _write_outputs(args: argparse.Namespace, report: Any) -> None:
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


def _json(
    report: Any, params: Any, misses: list[Any], failures: list[str], profile: Any
) -> dict[str, Any]:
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


def _fmt(x: float | None, digits: int = 2) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _signed(x: float | None, digits: int = 2) -> str:
    return "-" if x is None else f"{x:+.{digits}f}"


def _ci(ci: Any) -> str:
    """A 95 % interval as ``[0.34,1.00]`` (``-`` without one)."""
    return "-" if ci is None else f"[{ci[0]:.2f},{ci[1]:.2f}]"


def _rate(rate: float | None, k: int, n: int, ci: Any) -> str:
    """A rate with its counts and interval: ``1.00 2/2 [0.34,1.00]``."""
    return "-" if rate is None else f"{rate:.2f} {k}/{n} {_ci(ci)}"


#: The columns of the score tables (header, width).
_COLUMNS = (
    ("det.rate k/n [95% CI]", 24),
    ("FA-trials k/n [95% CI]", 24),
    ("FA/trial", 8),
    ("FA/min", 6),
    ("|err|med", 8),
    ("|err|p95", 8),
    ("lat.med", 7),
    ("lat.p95", 7),
    ("lat.max", 7),
)


def _cells(s: Any) -> list[str]:
    fa = s.false_alarm_trial_fraction
    return [
        _rate(s.detection_rate, s.hits, s.contact_trials, s.detection_rate_ci),
        _rate(fa, s.false_alarm_trials, s.n_trials, s.false_alarm_trial_fraction_ci),
        _fmt(s.false_alarms_per_trial),
        _fmt(s.false_alarms_per_min),
        _fmt(s.abs_error_median_s),
        _fmt(s.abs_error_p95_s),
        _fmt(s.latency_median_s),
        _fmt(s.latency_p95_s),
        _fmt(s.latency_max_s),
    ]


def _row(cells: list[str]) -> str:
    return " ".join(f"{c:>{w}}" for c, (_, w) in zip(cells, _COLUMNS, strict=True))


def empty_cell_reasons(s: Any) -> list[str]:
    """Why cells of ``s``'s row are ``-``: one phrase per reason (empty: none is)."""
    out = []
    if s.contact_trials == 0:
        out.append("det.rate, |err|, lat.: no trial with contact")
    elif s.hits == 0:
        out.append(f"|err|, lat.: no hit among {s.contact_trials} trials with contact")
    elif s.no_latency_reason is not None:
        out.append(f"lat.: {s.no_latency_reason}")
    if s.false_alarms_per_min is None and s.n_trials:
        out.append("FA/min: motor-on time unknown or zero")
    return out


def _print_table(args: argparse.Namespace, report: Any, params: Any, profile: Any) -> None:
    from paddysim.evaluation.force_quality import summarise

    first = report.methods[0]
    print(
        f"scored {first.n_trials} of {report.n_files} trials ({first.contact_trials} with "
        "contact), hit window "
        f"[-{params.early_tolerance_s:g}, +{params.late_tolerance_s:g}] s around contact"
    )
    print(
        "rates: k of n trials with their 95 % Wilson interval; det.rate over trials with "
        "contact, FA-trials over all trials; times in s"
    )
    print(
        "vs clock: detection rate and FA/trial minus those of the clock (one alarm "
        f"{profile.clock.delay_s:g} s after motor start, sensing nothing) on the same trials"
    )
    head = _row([h for h, _ in _COLUMNS])
    print(f"{'method':>16} {'mode':>7} {head} {'det-clk':>7} {'FA-clk':>7}")
    for s in report.methods:
        print(
            f"{s.method:>16} {s.mode:>7} {_row(_cells(s))} "
            f"{_signed(s.detection_rate_over_clock):>7} "
            f"{_signed(s.false_alarms_per_trial_over_clock):>7}"
        )
    _print_reasons(report.methods)
    _print_heights(report.methods)
    for s in report.methods:
        if s.risk_trials:
            print(
                f"{s.method}: stranding risk on {s.risk_trials} hits: ROC AUC "
                f"{_fmt(s.risk_auc)}, Brier {_fmt(s.risk_brier, 3)}, lead before the "
                f"stranding rule fires: median {_fmt(s.risk_lead_median_s)} s, "
                f"min {_fmt(s.risk_lead_min_s)} s"
            )
        if s.stranded_now_trials:
            detected = _rate(
                s.stranded_now_detection_rate,
                s.stranded_now_hits,
                s.stranded_now_stranded_trials,
                s.stranded_now_detection_rate_ci,
            )
            false = _rate(
                s.stranded_now_false_alarms_per_crossing,
                s.stranded_now_false_alarm_trials,
                s.stranded_now_crossing_trials,
                s.stranded_now_false_alarms_per_crossing_ci,
            )
            print(
                f"{s.method}: stranded now on {s.stranded_now_trials} trials: stranded trials "
                f"detected within 4 s of the stranding rule {detected}, crossing trials with "
                f"a false alarm {false}"
            )
    if report.estimation:
        est = summarise(report.estimation)["all"]
        print(
            f"collision force m*beta*v vs true ridge force ({est['n_trials']} trials with "
            f"contact): median correlation {_fmt(est['corr_median'])}, median lag "
            f"{_fmt(est['lag_median_s'])} s"
        )


def _print_reasons(methods: list[Any]) -> None:
    """One line per method with empty cells: why each is empty (said once)."""
    for s in methods:
        reasons = empty_cell_reasons(s)
        if reasons:
            print(f"  - in {s.method} ({s.mode}): " + "; ".join(reasons))


def _print_heights(methods: list[Any]) -> None:
    """The per-height table (the JSON's ``heights``): one row per method and height."""
    if not any(s.heights for s in methods):
        return
    print("per ridge height:")
    print(f"{'method':>16} {'h (mm)':>7} {_row([h for h, _ in _COLUMNS])}")
    for s in methods:
        for height, sub in sorted(s.heights.items()):
            print(f"{s.method:>16} {height:>7g} {_row(_cells(sub))}")
    for s in methods:
        by_reason: dict[str, list[float]] = {}
        for height, sub in sorted(s.heights.items()):
            for reason in empty_cell_reasons(sub):
                by_reason.setdefault(reason, []).append(height)
        if by_reason:
            parts = [
                f"{', '.join(f'{h:g}' for h in hs)} mm: {reason}"
                for reason, hs in by_reason.items()
            ]
            print(f"  - in {s.method} ({s.mode}): " + "; ".join(parts))
