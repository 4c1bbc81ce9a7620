"""``paddysim replicate``: the paper's experiment in the simulator, figures and report.

    paddysim replicate --out runs/replicate              # 28 trials, report.md
    paddysim replicate --out runs/quick --trials 1       # one trial per height

Resumable (rerun the same command: finished trials are kept).  Exit codes: 0 report
written, 1 some trials failed (the report covers the rest; rerun to retry), 2 bad input.
See :mod:`paddysim.replicate.run` for what is written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from paddysim.commands._bounds import MAX_TRIALS_PER_HEIGHT, MAX_WORKERS, bounded_int
from paddysim.commands._output import check_output_dir
from paddysim.errors import UsageError


def add_parser(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Register ``paddysim replicate``."""
    p = subparsers.add_parser(
        "replicate",
        help="reproduce the paper's experiment: figures, tables and report.md",
        description="Run the paper's tank experiment (heights 0-60 mm) in the simulator and "
        "write its Fig. 4-7, Table 3, stranding and detection tables and report.md.",
    )
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    p.add_argument(
        "--trials",
        type=bounded_int(1, MAX_TRIALS_PER_HEIGHT),
        help=f"trials per height, 1-{MAX_TRIALS_PER_HEIGHT} (default: 3 at 0 mm, 5 others)",
    )
    p.add_argument("--seed", type=int, default=0, help="sweep seed, >= 0 (default 0)")
    p.add_argument(
        "--workers",
        type=bounded_int(1, MAX_WORKERS),
        help=f"local worker processes, 1-{MAX_WORKERS} (default: CPU count)",
    )
    p.add_argument(
        "--strict",
        action="store_true",
        help="a finished trial that cannot be read or scored fails the run (exit 1)",
    )
    p.add_argument(
        "--profile",
        default="paddysim",
        metavar="NAME|FILE.json",
        help="detector parameters (default paddysim)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the replication; print where the report is."""
    from detector.profiles import load_profile
    from paddysim.replicate.run import run_replicate

    if args.out.exists() and not args.out.is_dir():
        raise UsageError(f"--out {args.out} is a file; give a directory")
    if not args.out.parent.is_dir() and str(args.out.parent):
        raise UsageError(f"--out {args.out}: directory {args.out.parent} does not exist")
    check_output_dir(args.out, "--out")
    try:
        profile = load_profile(args.profile)
    except ValueError as exc:
        raise UsageError(f"--profile: {exc}") from None
    result = run_replicate(
        args.out,
        trials=args.trials,
        seed=args.seed,
        workers=args.workers,
        profile=profile,
        progress=not args.no_progress,
    )
    failed = result.sweep.failed
    print(
        f"{len(result.sweep.rows)} trials ({result.sweep.ran} run, {result.sweep.skipped} "
        f"resumed, {failed} failed); report: {result.report}"
    )
    for note in result.notes:
        print(note)
    scores = result.scores
    for line in scores.skipped:
        print(f"paddysim: warning: skipped {line}", file=sys.stderr)
    print(f"scored {scores.n_files - len(scores.skipped)} of {scores.n_files} trials")
    if failed:
        print(f"{failed} trials failed: rerun the same command to retry them")
        return 1
    if args.strict and scores.skipped:
        n_bad = len(scores.skipped)
        print(f"FAIL: {n_bad} of {scores.n_files} trials could not be scored (--strict)")
        return 1
    return 0
