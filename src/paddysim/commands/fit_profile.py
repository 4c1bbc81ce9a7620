"""``paddysim fit-profile``: a detector profile for your robot, from its own recordings.

Each recording: the robot at rest (motor off) for a few seconds, then free driving (no
obstacle) with the motor command recorded (or ``--motor-on/--motor-off``).  Fitted
(:mod:`detector.profiles.fit`): the IMU's mounting tilt, gyro bias and gravity reading
from the stationary stretch, the drive and pitch response from the driving, and, with
wheel channels, the wheel radius and the free wheel speed and effort.  What could not
be fitted is kept from ``--base`` and listed; the profile is validated (written, read
back) and carries its provenance.  Use it with ``paddysim detect --profile OUT.json``.

Exit codes: 0 written, 2 bad input (one line on stderr).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from detector.io import FORMATS, ReadError, ReadOptions, read_trace
from paddysim.commands._bounds import bounded_int
from paddysim.commands._output import check_not_input, check_output
from paddysim.commands.detect import add_ros_topic_arguments, ros_options
from paddysim.errors import UsageError


def add_parser(subparsers: Any) -> None:
    """Register ``fit-profile`` on the top-level CLI."""
    p = subparsers.add_parser(
        "fit-profile",
        help="fit a detector profile to your robot from its recordings (rest, then driving)",
        description="Fit the sensor tilt and biases, the drive response and the wheel "
        "constants of a detector profile to your robot's own recordings.",
    )
    p.add_argument(
        "recordings",
        nargs="+",
        metavar="REC",
        help="recordings of free driving that start at rest (any format detect reads)",
    )
    p.add_argument("--out", required=True, metavar="OUT.json", help="the profile to write")
    p.add_argument("--name", help="the profile's name (default: OUT's stem)")
    p.add_argument(
        "--base",
        default="paddysim",
        metavar="NAME|FILE.json",
        help="the profile whose other values are kept (default paddysim)",
    )
    p.add_argument("--format", choices=FORMATS, default="auto", help="input format")
    add_ros_topic_arguments(p)
    p.add_argument("--motor-on", type=float, metavar="S", help="motor start, s (all recordings)")
    p.add_argument("--motor-off", type=float, metavar="S", help="motor stop, s")
    p.add_argument(
        "--max-iter",
        type=bounded_int(1, 1000),
        default=60,
        metavar="N",
        help="optimiser iterations per identification, 1-1000 (default 60)",
    )
    p.add_argument("--json", action="store_true", help="print the fit report as JSON")
    p.set_defaults(func=run)


def _read(args: argparse.Namespace) -> list[Any]:
    options = ReadOptions(**ros_options(args), motor_on_s=args.motor_on, motor_off_s=args.motor_off)
    traces = []
    for rec in args.recordings:
        path = Path(rec)
        if not (path.is_file() or path.is_dir()):
            raise UsageError(f"no such file or directory: {rec}")
        try:
            trace = read_trace(path, args.format, options)
        except ReadError as exc:
            raise UsageError(str(exc)) from None
        if trace.motor_inferred:
            raise UsageError(
                f"{path.name}: no motor command (give --motor-topic or --motor-on/--motor-off): "
                "the drive response needs the real one"
            )
        traces.append(trace)
    return traces


def run(args: argparse.Namespace) -> int:
    """Fit, write and report; returns the exit code."""
    from detector.profiles import load_profile, save_profile
    from detector.profiles.fit import FitOptions, fit_profile

    out = check_output(args.out, "--out", ".json")
    check_not_input(out, "--out", [Path(r) for r in args.recordings])
    for name in ("motor_on", "motor_off"):
        v = getattr(args, name)
        if v is not None and not math.isfinite(v):
            raise UsageError(f"--{name.replace('_', '-')} must be a finite time in s")
    try:
        base = load_profile(args.base)
    except ValueError as exc:
        raise UsageError(f"--base: {exc}") from None
    traces = _read(args)
    try:
        report = fit_profile(
            traces,
            base,
            name=args.name or out.stem,
            sources=[Path(r).name for r in args.recordings],
            options=FitOptions(max_iter=args.max_iter),
        )
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    save_profile(report.profile, out)
    try:
        load_profile(out)  # validated as detect will read it
    except ValueError as exc:  # pragma: no cover - a fit outside the profile's ranges
        out.unlink(missing_ok=True)
        raise UsageError(f"the fitted profile does not validate: {exc}") from None
    if args.json:
        from paddysim.trial.stamp import output_provenance

        doc = {"out": str(out), **report.profile.provenance, "provenance": output_provenance()}
        print(json.dumps(doc, default=float))
    else:
        _print(report, out)
    return 0


def _print(report: Any, out: Path) -> None:
    f = report.fitted
    print(f"wrote {out} (profile {report.profile.name})")
    if "sensor" in f:
        s = f["sensor"]
        print(
            f"  sensor: tilt {s['tilt_deg']:.2f} deg, gravity {s['gravity_mps2']:.4f} m/s^2, "
            f"gyro bias {', '.join(f'{v:.2e}' for v in s['gyro_bias_radps'])} rad/s "
            f"({s['stationary_samples']} samples at rest)"
        )
    m = f["model"]
    print(
        f"  drive: tau {m['tau']:.3f} s, b {m['b']:.4g} m/s^2, c {m['c']:.4g} 1/s "
        f"(free speed {m['b'] / m['c']:.4f} m/s); pitch {m['omega_p'] / (2 * math.pi):.3f} Hz, "
        f"damping {m['zeta_p']:.3f}; noise r_accel {m['r_accel']:.3g} m/s^2, "
        f"r_gyro {m['r_gyro']:.3g} rad/s"
    )
    if "wheels" in f:
        w = f["wheels"]
        print(
            f"  wheels: free speed {w['free_speed_radps']:.3f} rad/s, free effort "
            f"{w['free_effort_nm']:.3f} N m"
        )
    for line in report.not_fitted:
        print(f"  not fitted: {line}")
