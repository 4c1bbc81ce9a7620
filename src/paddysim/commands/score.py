"""``paddysim score``: detection rate, timing error and latency of detectors on simulated trials.

CI-friendly: ``--min-detection-rate``, ``--max-latency`` and ``--max-false-alarm-rate`` turn
the scores into an exit code (0 all met, 1 a threshold missed, 2 bad input).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

from paddysim.commands._output import check_output
from paddysim.errors import UsageError

METHODS = ("paper", "beta-threshold", "accel-threshold", "cusum")


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Register ``score``."""
    p = sub.add_parser(
        "score",
        help="score detectors against the simulator's ground truth",
        description="Run detectors on simulated trials (a sweep directory or MCAP files) "
        "and score them against the true contact times.",
    )
    p.add_argument(
        "inputs",
        nargs="+",
        type=Path,
        metavar="DIR|FILE.mcap",
        help="sweep directories (with manifest.csv) or trial MCAP files",
    )
    p.add_argument(
        "--method",
        default="paper",
        metavar="M[,M...]",
        help=f"methods, comma separated, or 'all' ({', '.join(METHODS)}; default paper)",
    )
    p.add_argument("--wavelet", choices=("paul", "morlet", "mexhat"), default="paul")
    p.add_argument("--mode", choices=("offline", "online"), default="offline")
    p.add_argument(
        "--profile",
        default="paddysim",
        metavar="NAME|FILE.json",
        help="detector parameters (default paddysim; see paddysim detect --help)",
    )
    p.add_argument(
        "--early",
        type=float,
        default=1.0,
        metavar="S",
        help="a collision estimate up to S s before contact still hits (default 1)",
    )
    p.add_argument(
        "--late",
        type=float,
        default=3.0,
        metavar="S",
        help="... and up to S s after it (default 3)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--csv", type=Path, metavar="OUT.csv", help="write per-trial scores")
    p.add_argument("--plot", type=Path, metavar="OUT.png", help="write a figure of the scores")
    p.add_argument("--min-detection-rate", type=float, metavar="R", help="fail (exit 1) below R")
    p.add_argument(
        "--max-latency", type=float, metavar="S", help="fail if the median latency exceeds S"
    )
    p.add_argument(
        "--max-false-alarm-rate",
        type=float,
        metavar="R",
        help="fail if more than this fraction of trials has a false alarm",
    )
    p.set_defaults(func=run)


def _methods(text: str) -> list[str]:
    if text == "all":
        return list(METHODS)
    out = [m.strip() for m in text.split(",") if m.strip()]
    bad = [m for m in out if m not in METHODS]
    if bad or not out:
        raise UsageError(
            f"--method: unknown {', '.join(bad) or 'empty list'}; "
            f"choose from {', '.join(METHODS)} or all"
        )
    return out


def _trial_files(inputs: list[Path]):
    from paddysim.manifest import ManifestError, read_manifest
    from paddysim.scoring import TrialFile, trial_file

    files: list[TrialFile] = []
    for path in inputs:
        if path.is_dir():
            manifest = path / "manifest.csv"
            if not manifest.is_file():
                raise UsageError(f"{path}: no manifest.csv (not a sweep directory)")
            try:
                rows = read_manifest(manifest)
            except ManifestError as exc:
                raise UsageError(f"{manifest}: {exc}") from None
            for row in rows:
                s = row.summary
                if s.status != "ok":
                    continue
                files.append(
                    TrialFile(
                        trial=row.trial_id,
                        path=path / s.file,
                        height_mm=s.height_mm,
                        t_contact_s=s.t_contact_s,
                    )
                )
        elif path.is_file():
            try:
                files.append(trial_file(path))
            except ValueError as exc:
                raise UsageError(str(exc)) from None
        else:
            raise UsageError(f"{path}: no such file or directory")
    if not files:
        raise UsageError("no finished trials to score")
    missing = [str(f.path) for f in files if not f.path.is_file()]
    if missing:
        raise UsageError(
            f"trial file missing: {missing[0]}"
            + (f" (+{len(missing) - 1} more)" if len(missing) > 1 else "")
        )
    return files


def _fmt(x: float | None, unit: str = "", digits: int = 2) -> str:
    return "-" if x is None else f"{x:.{digits}f}{unit}"


def run(args: argparse.Namespace) -> int:
    """Score; print a table (or JSON); apply the thresholds; return the exit code."""
    from paddysim.scoring import ScoringParams, score_files

    methods = _methods(args.method)
    if args.early < 0 or args.late < 0:
        raise UsageError("--early and --late must be >= 0 s")
    for opt, suffix in (("plot", ".png"), ("csv", ".csv")):
        if getattr(args, opt) is not None:
            check_output(getattr(args, opt), f"--{opt}", suffix)
    from detector.profiles import load_profile

    try:
        profile = load_profile(args.profile)
    except ValueError as exc:
        raise UsageError(f"--profile: {exc}") from None
    files = _trial_files(args.inputs)
    params = ScoringParams(early_tolerance_s=args.early, late_tolerance_s=args.late)
    scores, per_trial, skipped = score_files(
        files,
        methods,
        wavelet=args.wavelet,
        mode=args.mode,
        params=params,
        profile=profile,
        progress=not args.json and sys.stderr.isatty(),
    )
    for line in skipped:
        print(f"paddysim: warning: skipped {line}", file=sys.stderr)
    if len(skipped) == len(files):
        raise UsageError(f"none of the {len(files)} trials could be scored")
    failures = _thresholds(args, scores)
    if args.csv is not None:
        _write_csv(args.csv, per_trial)
    if args.plot is not None:
        from paddysim.score_plot import plot_scores

        plot_scores(per_trial, args.plot, title=f"{args.wavelet}, {args.mode}")
    if args.json:
        print(
            json.dumps(
                {
                    "methods": [s.to_dict() for s in scores],
                    "failures": failures,
                    "trials": len(files) - len(skipped),
                    "skipped": skipped,
                }
            )
        )
    else:
        print(
            f"{len(files) - len(skipped)} trials "
            f"({sum(f.t_contact_s is not None for f in files)} with contact), "
            f"wavelet {args.wavelet}, {args.mode}"
        )
        print(
            f"{'method':>16} {'det. rate':>9} {'FA trials':>9} {'timing err':>10} "
            f"{'|err|':>6} {'latency':>8} {'lat. p90':>8}"
        )
        for s in scores:
            print(
                f"{s.method:>16} {_fmt(s.detection_rate, '', 2):>9} {s.false_alarm_trials:>9d} "
                f"{_fmt(s.timing_error_median_s, ' s'):>10} {_fmt(s.timing_error_mean_abs_s):>6} "
                f"{_fmt(s.latency_median_s, ' s'):>8} {_fmt(s.latency_p90_s, ' s'):>8}"
            )
        for f in failures:
            print(f"FAIL: {f}")
    return 1 if failures else 0


def _thresholds(args: argparse.Namespace, scores) -> list[str]:
    out = []
    for s in scores:
        if (
            args.min_detection_rate is not None
            and (s.detection_rate or 0.0) < args.min_detection_rate
        ):
            out.append(
                f"{s.method}: detection rate {_fmt(s.detection_rate)} < {args.min_detection_rate}"
            )
        if args.max_latency is not None and (
            s.latency_median_s is None or s.latency_median_s > args.max_latency
        ):
            out.append(
                f"{s.method}: median latency {_fmt(s.latency_median_s, ' s')} "
                f"> {args.max_latency} s"
            )
        if args.max_false_alarm_rate is not None and s.trials:
            rate = s.false_alarm_trials / s.trials
            if rate > args.max_false_alarm_rate:
                out.append(f"{s.method}: false-alarm rate {rate:.2f} > {args.max_false_alarm_rate}")
    return out


def _write_csv(path: Path, per_trial) -> None:
    from dataclasses import asdict

    from detector.fileio import atomic_path

    rows = [{"method": m, **asdict(s)} for m, scores in per_trial.items() for s in scores]
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
