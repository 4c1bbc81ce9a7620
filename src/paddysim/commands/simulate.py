"""``paddysim simulate``: run one trial and write it to an MCAP file.

Heights are given in mm at the command line and converted to metres here.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from paddysim.commands._bounds import MAX_DURATION_S
from paddysim.commands._options import run_up_mm
from paddysim.commands._output import check_output
from paddysim.errors import UsageError
from paddysim.physics.params import (
    MAX_RIDGE_HEIGHT_M,
    ORIENTATIONS,
    PAPER_RUN_UP_M,
    RUN_UP_RANGE_M,
    TRIAL_DURATION_S,
)

#: Largest ridge height accepted, mm (``paddysim.physics.params.MAX_RIDGE_HEIGHT_M``).
MAX_HEIGHT_MM = MAX_RIDGE_HEIGHT_M * 1e3


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Register ``simulate``."""
    p = sub.add_parser(
        "simulate",
        help="simulate one trial and write it to MCAP",
        description="Simulate the float robot driving into a soft ridge; write one MCAP file.",
    )
    p.add_argument(
        "--height", type=float, required=True, metavar="MM", help="ridge height, mm (0-100)"
    )
    p.add_argument("--seed", type=int, default=0, metavar="N", help="trial seed, >= 0 (default 0)")
    p.add_argument("--out", type=Path, required=True, metavar="FILE.mcap", help="output file")
    p.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help=f"trial length, s, (0, {MAX_DURATION_S:g}], with the motor schedule cut to fit "
        "(default: the full "
        f"schedule, {TRIAL_DURATION_S:g} s at the paper's run-up, stretched by the run-up)",
    )
    p.add_argument(
        "--run-up",
        type=run_up_mm,
        metavar="MM[,MM]",
        help="front of the robot to the ridge, mm: one value fixes it, LOW,HIGH draws it "
        f"from the seed (default {RUN_UP_RANGE_M[0] * 1e3:g},{RUN_UP_RANGE_M[1] * 1e3:g}; "
        f"the paper's layout: {PAPER_RUN_UP_M * 1e3:g})",
    )
    p.add_argument(
        "--orientation",
        choices=ORIENTATIONS,
        default=ORIENTATIONS[0],
        help="ridge orientation relative to the path (default across)",
    )
    p.add_argument(
        "--perturb",
        action="store_true",
        help="perturbed physics: draw model errors from the seed (docs/sweeps.md)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    p.add_argument(
        "--video",
        type=Path,
        metavar="FILE.mp4",
        help="also write a video of the trial (side camera, 20 fps; needs paddysim[video])",
    )
    p.set_defaults(func=run)


def _check(args: argparse.Namespace) -> None:
    if not (0.0 <= args.height <= MAX_HEIGHT_MM):
        raise UsageError(
            f"--height must be between 0 and {MAX_HEIGHT_MM:g} mm, got {args.height:g}"
        )
    from paddysim.sweep.plan import check_height_mm, run_up_range_m

    try:  # the sweep's checks: a height MuJoCo can build, a bounded run-up
        check_height_mm(args.height)
        if args.run_up is not None:
            run_up_range_m(args.run_up)
    except UsageError as exc:
        raise UsageError(f"--height/--run-up: {exc}") from None
    if args.duration is not None and not (0.0 < args.duration <= MAX_DURATION_S):
        raise UsageError(f"--duration must be in (0, {MAX_DURATION_S:g}] s, got {args.duration:g}")
    if args.seed < 0:
        raise UsageError(f"--seed must be >= 0, got {args.seed}")
    check_output(args.out, "--out")
    if args.video is not None:
        check_output(args.video, "--video", suffix=".mp4")
        from paddysim.physics.render import require_video_support

        try:  # before the run: nothing is simulated or written without it
            require_video_support()
        except ModuleNotFoundError as exc:
            raise UsageError(f"--video {args.video}: {exc}") from None


def run(args: argparse.Namespace) -> int:
    """Run the trial; print a summary (or JSON); return the exit code."""
    _check(args)
    from paddysim.sweep.plan import run_up_range_m
    from paddysim.trial.config import trial_config
    from paddysim.trial.run import simulate_to_file

    run_up = RUN_UP_RANGE_M if args.run_up is None else run_up_range_m(args.run_up)
    config = trial_config(
        args.height * 1e-3,
        perturbed=args.perturb,
        run_up_range_m=run_up,
        duration_s=args.duration,
        orientation=args.orientation,
    )
    try:
        summary = simulate_to_file(config, args.seed, args.out)
    except OSError as exc:
        raise UsageError(f"--out {args.out}: cannot write: {exc.strerror or exc}") from None
    if args.video is not None and summary.status == "ok":
        from paddysim.physics.render import video_or_usage_error

        video_or_usage_error(config, args.seed, args.video)
    record = summary.to_dict()
    record["file"] = summary.file
    if args.json:
        from paddysim.trial.stamp import output_provenance

        print(json.dumps({**record, "provenance": output_provenance()}))
    else:
        if summary.status != "ok":
            print(f"trial failed: {summary.error}")
        else:
            tc = (
                "no contact"
                if summary.t_contact_s is None
                else f"contact at {summary.t_contact_s:.2f} s"
            )
            tc = f"run-up {summary.run_up_mm:.0f} mm, {tc}"
            fate = (
                "stranded"
                if summary.stranded
                else ("cleared" if summary.cleared else "neither stranded nor cleared")
            )
            print(
                f"h = {summary.height_mm:g} mm, seed {summary.seed}: {tc}, {fate}; "
                f"peak ridge force {summary.peak_ridge_force_n:.1f} N, "
                f"ridge deformation {summary.ridge_deformation_mm:.1f} mm; "
                f"{summary.duration_s:g} s simulated in {summary.wall_s:.2f} s -> {summary.file}"
            )
    if summary.status != "ok":
        print(f"paddysim: trial failed: {summary.error}", file=sys.stderr)
        return 1
    return 0
