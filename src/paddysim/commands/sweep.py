"""``paddysim sweep``: run a resumable sweep of trials, or summarise one.

Examples::

    paddysim sweep --out runs/paper                      # the paper's 28 trials
    paddysim sweep --out runs/quick --heights 0,50 --trials 2 --duration 6
    paddysim sweep --out runs/paper --scheduler tcp://head:8786   # on a Dask cluster
    paddysim sweep --summary runs/paper                  # table + runs/paper/outcomes.png
    paddysim sweep --cache-key --heights 0,50 --trials 2 # the CI cache key, nothing run

``--cache-key`` prints the key of the sweep the other options describe
(:mod:`paddysim.sweep.cache_key`: the sweep record, physics fingerprint, simulation code
and engine version) and runs nothing: a CI job restores the sweep directory saved under
it, and ``--out`` with the same options then skips every finished trial.

Exit codes: 0 all trials ok, 1 some trials failed (rerun the same command to retry
them), 2 bad input (one line on stderr).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from paddysim.commands._bounds import MAX_DURATION_S, MAX_TRIALS_PER_HEIGHT, MAX_WORKERS
from paddysim.commands._options import run_up_mm
from paddysim.errors import UsageError
from paddysim.physics.params import ORIENTATIONS, PAPER_RUN_UP_M, RUN_UP_RANGE_M
from paddysim.sweep import plan as sweep_plan

#: Name of the outcome figure written into the sweep directory.
OUTCOMES_PNG = "outcomes.png"


def _heights(text: str) -> list[float]:
    """Parse ``0,30,40`` (mm); range checks happen in the sweep spec."""
    try:
        values = [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        values = []
    if not values or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected comma-separated heights in mm, got {text!r}")
    return values


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``paddysim sweep``."""
    p = subparsers.add_parser(
        "sweep",
        help="run a resumable sweep of trials (locally or on Dask), or summarise one",
        description="Run a resumable sweep of trials (locally or on Dask), or summarise one.",
    )
    mode = p.add_mutually_exclusive_group(required=True)
    mode.add_argument("--out", metavar="DIR", type=Path, help="sweep directory (resumable)")
    mode.add_argument(
        "--summary",
        metavar="DIR",
        type=Path,
        help="print the outcome table of DIR, write its figure",
    )
    mode.add_argument(
        "--cache-key",
        action="store_true",
        help="print the sweep's cache key (seed, trials, physics, code, engine); run nothing",
    )
    p.add_argument(
        "--preset", choices=sorted(sweep_plan.PRESETS), help="trial set (default: paper)"
    )
    p.add_argument("--heights", type=_heights, help="ridge heights, mm, e.g. 0,30,40,50,55,60")
    p.add_argument(
        "--trials",
        type=int,
        help=f"trials per height, 1-{MAX_TRIALS_PER_HEIGHT} (default: 5, or the preset's)",
    )
    p.add_argument("--seed", type=int, default=0, help="sweep seed, >= 0 (default 0)")
    p.add_argument(
        "--workers",
        type=int,
        help=f"local worker processes, 1-{MAX_WORKERS} (default: CPU count)",
    )
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler, e.g. tcp://host:8786")
    p.add_argument(
        "--duration",
        type=float,
        help=f"simulated seconds per trial, (0, {MAX_DURATION_S:g}], the motor schedule cut to "
        "fit (default: the full "
        f"schedule, {sweep_plan.DEFAULT_DURATION_S:g} s at the paper's run-up, stretched by the "
        "run-up)",
    )
    p.add_argument(
        "--run-up",
        type=run_up_mm,
        metavar="MM[,MM]",
        help="front of the robot to the ridge, mm: one value fixes it, LOW,HIGH draws it per "
        f"trial (default with --heights: {RUN_UP_RANGE_M[0] * 1e3:g},"
        f"{RUN_UP_RANGE_M[1] * 1e3:g}; a preset keeps the paper's {PAPER_RUN_UP_M * 1e3:g})",
    )
    p.add_argument(
        "--orientation",
        choices=ORIENTATIONS,
        default="across",
        help="ridge orientation relative to the path (default across)",
    )
    p.add_argument(
        "--perturb",
        action="store_true",
        help="perturbed physics: each trial draws model errors (docs/sweeps.md)",
    )
    p.add_argument(
        "--trial-fn",
        metavar="MODULE:FUNCTION",
        help="run this trial function instead of the simulator (it gets the TrialPlan)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _summarise(directory: Path) -> int:
    # after parsing: the sweep runner, SciPy's statistics and Matplotlib (about 2 s)
    from paddysim.sweep.directory import MANIFEST_FILE
    from paddysim.sweep.manifest import ManifestError, read_manifest
    from paddysim.sweep.summary import format_table, outcome_table, plot_outcomes

    if directory.exists() and not directory.is_dir():
        raise UsageError(f"--summary {directory} is a file; give a sweep directory")
    manifest = directory / MANIFEST_FILE
    try:
        rows = read_manifest(manifest)
    except FileNotFoundError:
        raise UsageError(f"no sweep manifest at {manifest}") from None
    except ManifestError as exc:
        raise UsageError(str(exc)) from None
    outcomes = outcome_table(rows)
    print(format_table(outcomes))
    try:
        plot_outcomes(outcomes, directory / OUTCOMES_PNG)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise UsageError(f"cannot write {directory / OUTCOMES_PNG}: {reason}") from None
    print(f"figure: {directory / OUTCOMES_PNG}")
    return 0


def _check_bounds(args: argparse.Namespace) -> None:
    """The upper bounds of --workers, --trials and --duration (the lower ones are the
    sweep spec's)."""
    if args.workers is not None and args.workers > MAX_WORKERS:
        raise UsageError(f"worker count must be between 1 and {MAX_WORKERS}, got {args.workers}")
    if args.trials is not None and args.trials > MAX_TRIALS_PER_HEIGHT:
        raise UsageError(
            f"trials per height must be between 1 and {MAX_TRIALS_PER_HEIGHT}, got {args.trials}"
        )
    if (
        args.duration is not None
        and math.isfinite(args.duration)
        and args.duration > MAX_DURATION_S
    ):
        raise UsageError(f"duration must be in (0, {MAX_DURATION_S:g}] s, got {args.duration:g}")


def run(args: argparse.Namespace) -> int:
    """Run the sweep (``--out``) or summarise one (``--summary``)."""
    if args.summary is not None:
        return _summarise(args.summary)
    _check_bounds(args)
    from paddysim.sweep import run as sweep
    from paddysim.sweep.directory import MANIFEST_FILE
    from paddysim.sweep.record import resolve_callable

    spec = sweep_plan.spec_from_options(
        preset=args.preset,
        heights_mm=args.heights,
        trials=args.trials,
        seed=args.seed,
        orientation=args.orientation,
        duration_s=args.duration,
        perturb=args.perturb,
        run_up_mm=args.run_up,
    )
    if args.cache_key:
        if args.trial_fn is not None:
            raise UsageError("--cache-key covers the simulator's trials, not --trial-fn's")
        from paddysim.sweep.cache_key import sweep_cache_key

        print(sweep_cache_key(spec))
        return 0
    trial_fn = None if args.trial_fn is None else resolve_callable(args.trial_fn)
    result = sweep.run_sweep(
        spec,
        args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        trial_fn=trial_fn,
        progress=not args.no_progress,
    )
    print(
        f"{result.ran} run, {result.skipped} skipped, {result.failed} failed "
        f"in {result.wall_s:.1f} s; manifest {result.out_dir / MANIFEST_FILE}"
    )
    status = _summarise(result.out_dir)
    if result.failed:
        print(f"{result.failed} trials failed: rerun the same command to retry them")
        return 1
    return status
