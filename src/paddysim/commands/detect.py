"""``paddysim detect``: run the collision detector on a recording or a live HWT905 stream.

Input: a file (MCAP, CSV, WitMotion text or binary; ``--format auto`` sniffs it), a
rosbag2 recording (a bag directory with ``metadata.yaml``, sqlite3 or mcap storage, or a
single ``.db3`` file; read with ``rosbags``) or ``--serial PORT`` (HWT905 binary stream,
online mode, detections printed as decided).  ROS recordings: ``--imu-topic``,
``--motor-topic`` (the drive command: a std_msgs number or Bool, geometry_msgs Twist or
TwistStamped, or sensor_msgs JointState; default ``/motor/command``, else ``/cmd_vel``),
``--motor-threshold`` and ``--wheel-topic`` (see :mod:`detector.io.ros_topics`).
Times on the command line and in the output are s from the first IMU sample.

Output: the detections and a one-line verdict, or with ``--json`` exactly one JSON
object ``{"file", "method", "wavelet", "mode", "t0_stamp_s", "detections":
[{"t_collision_s", "t_decision_s", "strength"}], "warnings"}``; online detections also
carry ``p_stranded`` (probability that the collision strands the robot, from the
profile's risk model; null without one), ``t_risk_s`` (when that estimate was made) and
``risk_uses_wheels`` (the estimate came from the profile's ``risk_wheels`` model: the
recording has wheel channels; else the IMU-only ``risk`` model), and the summary carries
``t_stranded_s`` (the stranded-now output, :mod:`detector.assessment.stranded`: the first time the
robot was judged high-centred or blocked; null when never, or without wheel channels or
the profile's ``stranded`` rule).
With ``--serial --json`` the output is JSON Lines: ``{"event": "detection", ...}`` per
detection as it is decided, ``{"event": "risk", ...}`` per risk estimate, then one
``{"event": "end", ...}`` object with the keys above.  Without ``--method`` the offline
default is the paper's rule and the online default the best online method: the
wheel-aware ``wheel-logistic`` for a recording with wheel channels (when the profile has
its section), else ``logistic`` (``detector.pipeline.default_method``, which ``paddysim
score`` uses too); the output names the method that ran.
Exit codes: 0 success (with or without detections), 2 bad input, 1 internal error.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from detector import pipeline
from detector.assessment.step import Assessment, StrandedNow, assess
from detector.decision import STRENGTH_UNITS, DetectionResult
from detector.estimation.sensor_correction import corrected
from detector.fileio import atomic_path
from detector.io import FORMATS, ReadError, ReadOptions, parse_mount, read_trace
from detector.io.rate import match_rate
from detector.profiles import Profile
from detector.sensor import IMU_RATE_HZ
from detector.spectral.wavelets import DEFAULT_WAVELET, WAVELET_NAMES
from detector.trace import ImuTrace
from paddysim.commands._bounds import MAX_RATE_HZ, MIN_RATE_HZ, bounded_int
from paddysim.commands._detect_output import (
    describe,
    detection_dict,
    finite,
    summary_dict,
    verdict,
)
from paddysim.commands._output import check_not_input, check_output
from paddysim.errors import UsageError
from paddysim.trial.mcap_file import TRIAL_METADATA

METHODS = pipeline.METHODS
MODES = pipeline.MODES
DEFAULT_BAUD = 9600  # HWT905-TTL factory baud rate (WitMotion manual)
MIN_BAUD, MAX_BAUD = 2400, 921600  # the HWT905's baud rate settings (WitMotion manual)


def add_parser(subparsers: Any) -> None:
    """Register ``detect`` on the top-level CLI."""
    p = subparsers.add_parser(
        "detect",
        help="detect collisions in an IMU recording or a live HWT905 stream",
        description="Run the collision detector on a recording or a live HWT905 stream.",
    )
    p.add_argument(
        "file",
        nargs="?",
        help="recording (MCAP, rosbag2 directory or .db3, CSV, WitMotion .txt or .bin)",
    )
    p.add_argument("--format", choices=FORMATS, default="auto", help="input format")
    add_ros_topic_arguments(p)
    p.add_argument("--units", help="CSV: units of columns without one, e.g. accel=g,gyro=deg/s")
    p.add_argument("--mount", help="sensor mounting, robot=sensor axes, e.g. x=-y,y=x,z=z")
    p.add_argument("--motor-on", type=float, metavar="S", help="motor start, s")
    p.add_argument("--motor-off", type=float, metavar="S", help="motor stop, s")
    p.add_argument(
        "--rate",
        type=float,
        metavar="HZ",
        help="binary/serial: sample rate (default 20); other formats: resample to it "
        f"({MIN_RATE_HZ:g}-{MAX_RATE_HZ:g} Hz); a file faster than the detector's tuned "
        f"{IMU_RATE_HZ:g} Hz is then low-passed and resampled to it, with a note (below "
        "about 3 Hz the 0-1 s band holds no wavelet scale)",
    )
    p.add_argument(
        "--method",
        choices=METHODS,
        help="detector (default: paper offline; online the best online method: wheel-logistic "
        "for a recording with wheel channels, else logistic); the unit "
        "of its strength: "
        + "; ".join(f"{m} {u.split(' (')[0]}" for m, u in STRENGTH_UNITS.items()),
    )
    add_wavelet_and_mode_arguments(p)
    p.add_argument(
        "--profile",
        default="paddysim",
        metavar="NAME|FILE.json",
        help="detector parameters: 'paddysim' (identified and tuned on simulated trials, "
        "default), 'synthetic' (tuned on the filter's own model) or a profile JSON file",
    )
    p.add_argument(
        "--use-gyro",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="add the gyro's pitch rate to the EKF (default: never for paper, the paper's "
        "two-accelerometer filter; always for paper-gyro; the profile's choice otherwise)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="OUT.png", help="write the analysis figure")
    p.add_argument("--write-mcap", metavar="OUT.mcap", help="write input, estimates, detections")
    p.add_argument("--serial", metavar="PORT", help="live HWT905 stream (online mode)")
    p.add_argument(
        "--baud",
        type=bounded_int(MIN_BAUD, MAX_BAUD),
        default=DEFAULT_BAUD,
        help=f"serial baud rate, {MIN_BAUD}-{MAX_BAUD} (default {DEFAULT_BAUD})",
    )
    p.set_defaults(func=run)


def add_wavelet_and_mode_arguments(p: argparse.ArgumentParser) -> None:
    """``--wavelet`` and ``--mode``, shared with ``score``."""
    p.add_argument(
        "--wavelet",
        choices=WAVELET_NAMES,
        default=DEFAULT_WAVELET,
        help=f"mother wavelet of the band powers and the paper's rule (default {DEFAULT_WAVELET})",
    )
    p.add_argument(
        "--mode",
        choices=MODES,
        default="offline",
        help="offline: decide on the whole recording (the paper's rule: at its end, so no "
        "latency); online: decide sample by sample, causally (default offline)",
    )


def add_ros_topic_arguments(p: argparse.ArgumentParser) -> None:
    """The topic options of ROS recordings (MCAP, rosbag2), shared with ``score``."""
    p.add_argument(
        "--imu-topic", "--topic", dest="topic", metavar="TOPIC", help="ROS: the Imu topic"
    )
    p.add_argument(
        "--motor-topic",
        metavar="TOPIC",
        help="ROS: the drive command (std_msgs number/Bool, geometry_msgs/Twist or "
        "TwistStamped, sensor_msgs/JointState; default /motor/command, else /cmd_vel)",
    )
    p.add_argument(
        "--motor-threshold",
        type=float,
        metavar="X",
        help="ROS: the command counts as moving while |value| > X (m/s of linear.x, rad/s "
        "of a joint velocity, or the number; default 0.001)",
    )
    p.add_argument("--wheel-topic", metavar="TOPIC", help="ROS: the wheels' JointState topic")
    p.add_argument(
        "--frame-id",
        metavar="NAME",
        help="ROS: read the IMU publisher with this header frame_id when the topic has "
        "several (they are refused otherwise)",
    )
    p.add_argument(
        "--channel",
        type=int,
        metavar="ID",
        help="ROS: read the IMU publisher on this channel id (MCAP channel, rosbag2 "
        "connection) when the topic has several",
    )


def ros_options(args: argparse.Namespace) -> dict[str, Any]:
    """The topic options of ``args`` as :class:`detector.io.ReadOptions` fields."""
    thr = args.motor_threshold
    if thr is not None and not (math.isfinite(thr) and thr >= 0.0):
        raise UsageError(f"--motor-threshold must be a finite number >= 0, got {thr:g}")
    return {
        "topic": args.topic,
        "motor_topic": args.motor_topic,
        "wheel_topic": args.wheel_topic,
        "motor_threshold": thr,
        "frame_id": args.frame_id,
        "channel": args.channel,
    }


def _check_output(path: str | None, suffix: str, option: str) -> Path | None:
    return None if path is None else check_output(path, option, suffix)


def _options(args: argparse.Namespace) -> ReadOptions:
    try:
        mount = parse_mount(args.mount) if args.mount else None
    except ReadError as exc:
        raise UsageError(str(exc)) from None
    if args.rate is not None and not (
        math.isfinite(args.rate) and MIN_RATE_HZ <= args.rate <= MAX_RATE_HZ
    ):
        raise UsageError(
            f"--rate must be a positive number of Hz in [{MIN_RATE_HZ:g}, {MAX_RATE_HZ:g}], "
            f"got {args.rate:g}"
        )
    for name in ("motor_on", "motor_off"):
        v = getattr(args, name)
        if v is not None and not math.isfinite(v):
            raise UsageError(f"--{name.replace('_', '-')} must be a finite time in s")
    if args.motor_on is not None and args.motor_off is not None and args.motor_off <= args.motor_on:
        raise UsageError(
            f"--motor-off {args.motor_off} s must be after --motor-on {args.motor_on} s"
        )
    return ReadOptions(
        **ros_options(args),
        units=args.units,
        mount=mount,
        motor_on_s=args.motor_on,
        motor_off_s=args.motor_off,
        rate_hz=args.rate,
    )


def _method(args: argparse.Namespace) -> str:
    """``--method``, or the default of the mode (paper offline, the best online method)."""
    if args.method is not None:
        return args.method
    online = args.mode == "online" or args.serial is not None
    return pipeline.default_method("online" if online else "offline")


def run(args: argparse.Namespace) -> int:
    """Run ``paddysim detect``; returns the exit code."""
    if (args.file is None) == (args.serial is None):
        raise UsageError("give either a FILE or --serial PORT")
    plot_out = _check_output(args.plot, ".png", "--plot")
    mcap_out = _check_output(args.write_mcap, ".mcap", "--write-mcap")
    inputs = [Path(p) for p in (args.file, args.serial) if p is not None]
    for out, option in ((plot_out, "--plot"), (mcap_out, "--write-mcap")):
        if out is not None:
            check_not_input(out, option, inputs)
    options = _options(args)
    chosen = args.method is not None
    args.method = _method(args)
    args.loaded_profile = _profile(args)  # fail early on a bad --profile
    if args.serial is not None:
        if plot_out is not None:
            raise UsageError("--plot is not available with --serial")
        from paddysim.commands.detect_live import run_serial

        return run_serial(args, options, mcap_out)
    if not (Path(args.file).is_file() or Path(args.file).is_dir()):
        raise UsageError(f"no such file or directory: {args.file}")
    try:
        trace = read_trace(args.file, args.format, options)
    except ReadError as exc:
        raise UsageError(str(exc)) from None
    trace, _ = match_rate(trace, IMU_RATE_HZ)  # a faster recording: to the tuned rate, noted
    trace = corrected(trace, args.loaded_profile)  # a fitted profile's sensor correction
    if not chosen and args.mode == "online":  # the recording's channels choose the default
        args.method = pipeline.default_method(
            "online", has_wheels=trace.wheels is not None, profile=args.loaded_profile
        )
    try:
        result = pipeline.detect(
            trace,
            method=args.method,
            wavelet=args.wavelet,
            mode=args.mode,
            use_gyro=args.use_gyro,
            profile=args.loaded_profile,
        )
    except ValueError as exc:  # the pipeline's contract: ValueError = unusable input
        raise UsageError(f"detector: {exc}") from None
    warnings = [*trace.meta.get("warnings", []), *result.warnings]
    online = args.mode == "online"
    found = None  # the risk estimates and the stranded-now output (online, --write-mcap)
    if online or mcap_out is not None:
        found = assess(trace, result.detections, args.loaded_profile)
    if mcap_out is not None and found is not None:
        _write_mcap(args, trace, result, found, mcap_out)
    t_contact_s = _true_contact(trace)
    if plot_out is not None:
        _plot(result, trace, plot_out, t_contact_s)
    online_found = found if online else None
    risks = online_found.risks if online_found is not None else (None,) * len(result.detections)
    detections = [
        detection_dict(d, r, online=online) for d, r in zip(result.detections, risks, strict=True)
    ]
    stranded = online_found.stranded if online_found is not None else None
    if args.json:
        summary = summary_dict(args, float(trace.t0_stamp_s), detections, warnings)
        if stranded is not None:
            summary["t_stranded_s"] = finite(stranded.t_stranded_s)
        print(json.dumps(summary))
    else:
        stranded_line = _describe_stranded(trace, stranded) if stranded is not None else None
        _print_human(args, trace, detections, warnings, t_contact_s, stranded_line)
    return 0


def _write_mcap(
    args: argparse.Namespace,
    trace: ImuTrace,
    result: DetectionResult,
    found: Assessment,
    out: Path,
) -> None:
    """``--write-mcap``: the input's topics (ROS inputs), the estimates, each detection with
    its p_stranded (the profile's risk model, in either mode) and the stranded-now output."""
    from detector.io.mcap_writer import write_detection_mcap
    from detector.io.passthrough import input_records

    try:
        inputs, metadata = input_records(args.file, str(trace.meta.get("format", "")))
    except ReadError as exc:
        raise UsageError(str(exc)) from None
    stranded = found.stranded
    push = None
    if trace.wheels is not None:  # the force observer (recordings with wheel channels)
        from detector.estimation.force_observer import (
            ForceObserverParams,
            estimate_force,
            smoothed_force,
        )

        params = args.loaded_profile.force_observer or ForceObserverParams()
        force = estimate_force(trace, params)
        push = {"push_force": force, "push_force_smoothed": smoothed_force(force, trace.dt, params)}
    write_detection_mcap(
        out,
        trace,
        result,
        source=str(args.file),
        inputs=inputs,
        input_metadata=metadata,
        risks=list(found.risks),
        t_stranded_s=stranded.t_stranded_s if stranded.judged else False,  # False: no topic
        push_force=push,
    )


def _describe_stranded(trace: ImuTrace, stranded: StrandedNow) -> str | None:
    """The human line of the stranded-now output (None without wheel channels: the output
    of recordings without them is unchanged)."""
    if trace.wheels is None:
        return None
    if stranded.t_stranded_s is None:
        return "stranded now: never"
    return f"stranded now: at {stranded.t_stranded_s:.2f} s"


def _true_contact(trace: ImuTrace) -> float | None:
    """The simulated contact time (s) when the input is a paddysim trial MCAP, else None."""
    if trace.meta.get("format") != "mcap" or not Path(trace.meta["path"]).is_file():
        return None
    from paddysim.trial.mcap_file import read_trial_metadata

    value = read_trial_metadata(trace.meta["path"]).get("t_contact_s")
    return float(value) if isinstance(value, float) else None


def _plot(result: DetectionResult, trace: ImuTrace, out: Path, t_contact_s: float | None) -> None:
    """Plot through a staging file with the real suffix, renamed into place atomically."""
    with atomic_path(out) as tmp, tempfile.TemporaryDirectory(dir=tmp.parent) as stage:
        staged = Path(stage) / out.name
        pipeline.plot(result, trace, staged, t_contact_s=t_contact_s)
        os.replace(staged, tmp)


def _print_human(
    args: argparse.Namespace,
    trace: ImuTrace,
    detections: list,
    warnings: list,
    t_contact_s: float | None,
    stranded_line: str | None = None,
) -> None:
    for w in warnings:
        print(f"paddysim: warning: {w}", file=sys.stderr)
    rate = 1.0 / trace.dt if trace.n > 1 else float("nan")
    print(
        f"{args.file}: {trace.n} samples, {float(trace.t[-1]):.2f} s at {rate:.1f} Hz "
        f"(method {args.method}, wavelet {args.wavelet}, {args.mode})"
    )
    for det in detections:
        print(f"  {describe(det, args.mode == 'online', args.method)}")
    if t_contact_s is not None:
        print(f"ground truth ({TRIAL_METADATA}): contact at {t_contact_s:.2f} s")
    if stranded_line is not None:
        print(stranded_line)
    print(verdict(detections))


def _profile(args: argparse.Namespace) -> Profile:
    """The detector profile named by ``--profile`` (UsageError when unknown or bad)."""
    from detector.profiles import load_profile

    try:
        return load_profile(args.profile)
    except ValueError as exc:
        raise UsageError(f"--profile: {exc}") from None
