"""``paddysim detect``: run the collision detector on a recording or a live HWT905 stream.

Input: a file (MCAP, CSV, WitMotion text or binary; ``--format auto`` sniffs it) or
``--serial PORT`` (HWT905 binary stream, online mode, detections printed as decided).
Times on the command line and in the output are s from the first IMU sample.

Output: the detections and a one-line verdict, or with ``--json`` exactly one JSON
object ``{"file", "method", "wavelet", "mode", "t0_stamp_s", "detections":
[{"t_collision_s", "t_decision_s", "strength"}], "warnings"}``.  With ``--serial
--json`` the output is JSON Lines: ``{"event": "detection", ...}`` per detection as it
is decided, then one ``{"event": "end", ...}`` object with the keys above.
Exit codes: 0 success (with or without detections), 2 bad input, 1 internal error.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from detector.fileio import atomic_path
from detector.io import FORMATS, ReadError, ReadOptions, parse_mount, read_trace
from detector.io.mcap_reader import TRIAL_METADATA
from detector.trace import ImuTrace
from paddysim.commands._output import check_output
from paddysim.errors import UsageError

METHODS = ("paper", "beta-threshold", "accel-threshold", "cusum")
WAVELETS = ("paul", "morlet", "mexhat")
MODES = ("offline", "online")
DEFAULT_BAUD = 9600  # HWT905-TTL factory baud rate (WitMotion manual)
DEFAULT_RATE_HZ = 20.0  # Hz; the paper's IMU rate (dt = 0.05 s)


def add_parser(subparsers: Any) -> None:
    """Register ``detect`` on the top-level CLI."""
    p = subparsers.add_parser(
        "detect",
        help="detect collisions in an IMU recording or a live HWT905 stream",
        description="Run the collision detector on a recording or a live HWT905 stream.",
    )
    p.add_argument("file", nargs="?", help="recording (MCAP, CSV, WitMotion .txt or .bin)")
    p.add_argument("--format", choices=FORMATS, default="auto", help="input format")
    p.add_argument("--topic", help="MCAP: the sensor_msgs/msg/Imu topic")
    p.add_argument("--units", help="CSV: units of columns without one, e.g. accel=g,gyro=deg/s")
    p.add_argument("--mount", help="sensor mounting, robot=sensor axes, e.g. x=-y,y=x,z=z")
    p.add_argument("--motor-on", type=float, metavar="S", help="motor start, s")
    p.add_argument("--motor-off", type=float, metavar="S", help="motor stop, s")
    p.add_argument(
        "--rate",
        type=float,
        metavar="HZ",
        help="binary/serial: sample rate (default 20); other formats: resample to it",
    )
    p.add_argument("--method", choices=METHODS, default="paper")
    p.add_argument("--wavelet", choices=WAVELETS, default="paul")
    p.add_argument("--mode", choices=MODES, default="offline")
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
        help="add the gyro's pitch rate to the EKF (default: the profile's choice)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="OUT.png", help="write the analysis figure")
    p.add_argument("--write-mcap", metavar="OUT.mcap", help="write input, estimates, detections")
    p.add_argument("--serial", metavar="PORT", help="live HWT905 stream (online mode)")
    p.add_argument("--baud", type=int, default=DEFAULT_BAUD, help="serial baud rate")
    p.set_defaults(func=run)


@dataclass(frozen=True, kw_only=True)
class _Detection:
    t_collision_s: float | None
    t_decision_s: float | None
    strength: float | None


@dataclass(frozen=True, kw_only=True)
class _LiveResult:
    """A DetectionResult-like record of a live session (for ``--write-mcap``)."""

    method: str
    wavelet: str
    mode: str
    detections: tuple[Any, ...]
    series: dict[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()


def _finite(v: Any) -> float | None:
    if v is None:
        return None
    f = float(v)
    return f if math.isfinite(f) else None


def detection_dict(det: Any) -> dict[str, float | None]:
    """The JSON form of a detection (s from the first sample; None when undefined)."""
    return {
        "t_collision_s": _finite(det.t_collision_s),
        "t_decision_s": _finite(getattr(det, "t_decision_s", None)),
        "strength": _finite(getattr(det, "strength", None)),
    }


def _check_output(path: str | None, suffix: str, option: str) -> Path | None:
    return None if path is None else check_output(path, option, suffix)


def _options(args: argparse.Namespace) -> ReadOptions:
    try:
        mount = parse_mount(args.mount) if args.mount else None
    except ReadError as exc:
        raise UsageError(str(exc)) from None
    if args.rate is not None and not (math.isfinite(args.rate) and args.rate > 0):
        raise UsageError(f"--rate must be a positive number of Hz, got {args.rate}")
    for name in ("motor_on", "motor_off"):
        v = getattr(args, name)
        if v is not None and not math.isfinite(v):
            raise UsageError(f"--{name.replace('_', '-')} must be a finite time in s")
    if args.motor_on is not None and args.motor_off is not None and args.motor_off <= args.motor_on:
        raise UsageError(
            f"--motor-off {args.motor_off} s must be after --motor-on {args.motor_on} s"
        )
    return ReadOptions(
        topic=args.topic,
        units=args.units,
        mount=mount,
        motor_on_s=args.motor_on,
        motor_off_s=args.motor_off,
        rate_hz=args.rate,
    )


def run(args: argparse.Namespace) -> int:
    """Run ``paddysim detect``; returns the exit code."""
    if (args.file is None) == (args.serial is None):
        raise UsageError("give either a FILE or --serial PORT")
    plot_out = _check_output(args.plot, ".png", "--plot")
    mcap_out = _check_output(args.write_mcap, ".mcap", "--write-mcap")
    options = _options(args)
    args.loaded_profile = _profile(args)  # fail early on a bad --profile
    if args.serial is not None:
        if plot_out is not None:
            raise UsageError("--plot is not available with --serial")
        return _run_serial(args, options, mcap_out)
    if not Path(args.file).is_file():
        raise UsageError(f"no such file: {args.file}")
    try:
        trace = read_trace(args.file, args.format, options)
    except ReadError as exc:
        raise UsageError(str(exc)) from None

    from detector import pipeline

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
    if mcap_out is not None:
        from detector.io.mcap_writer import write_detection_mcap

        write_detection_mcap(mcap_out, trace, result, source=str(args.file))
    t_contact_s = _true_contact(trace)
    if plot_out is not None:
        _plot(pipeline, result, trace, plot_out, t_contact_s)
    detections = [detection_dict(d) for d in result.detections]
    if args.json:
        print(json.dumps(_summary(args, float(trace.t0_stamp_s), detections, warnings)))
    else:
        _print_human(args, trace, detections, warnings, t_contact_s)
    return 0


def _true_contact(trace: ImuTrace) -> float | None:
    """The simulated contact time (s) when the input is a paddysim trial MCAP, else None."""
    if trace.meta.get("format") != "mcap":
        return None
    from detector.io.mcap_reader import read_trial_metadata

    value = read_trial_metadata(trace.meta["path"]).get("t_contact_s")
    return float(value) if isinstance(value, float) else None


def _plot(
    pipeline: Any, result: Any, trace: ImuTrace, out: Path, t_contact_s: float | None
) -> None:
    """Plot through a staging file with the real suffix, renamed into place atomically."""
    with atomic_path(out) as tmp, tempfile.TemporaryDirectory(dir=out.parent) as stage:
        staged = Path(stage) / out.name
        pipeline.plot(result, trace, staged, t_contact_s=t_contact_s)
        os.replace(staged, tmp)


def _summary(
    args: argparse.Namespace, t0_stamp_s: float | None, detections: list, warnings: list
) -> dict[str, Any]:
    return {
        "file": args.file if args.file is not None else args.serial,
        "method": args.method,
        "wavelet": args.wavelet,
        "mode": "online" if args.serial is not None else args.mode,
        "t0_stamp_s": t0_stamp_s,
        "detections": detections,
        "warnings": list(warnings),
    }


def _describe(det: dict[str, float | None], online: bool) -> str:
    parts = [f"collision at {det['t_collision_s']:.2f} s"]
    if online and det["t_decision_s"] is not None:
        parts.append(f"decided at {det['t_decision_s']:.2f} s")
    if det["strength"] is not None:
        parts.append(f"strength {det['strength']:.3g}")
    return ", ".join(parts)


def _verdict(detections: list[dict[str, float | None]]) -> str:
    if not detections:
        return "verdict: no collision detected"
    first = detections[0]["t_collision_s"]
    more = f" ({len(detections)} detections)" if len(detections) > 1 else ""
    return f"verdict: collision detected at {first:.2f} s{more}"


def _print_human(
    args: argparse.Namespace,
    trace: ImuTrace,
    detections: list,
    warnings: list,
    t_contact_s: float | None,
) -> None:
    for w in warnings:
        print(f"paddysim: warning: {w}", file=sys.stderr)
    rate = 1.0 / trace.dt if trace.n > 1 else float("nan")
    print(
        f"{args.file}: {trace.n} samples, {float(trace.t[-1]):.2f} s at {rate:.1f} Hz "
        f"(method {args.method}, wavelet {args.wavelet}, {args.mode})"
    )
    for det in detections:
        print(f"  {_describe(det, args.mode == 'online')}")
    if t_contact_s is not None:
        print(f"ground truth ({TRIAL_METADATA}): contact at {t_contact_s:.2f} s")
    print(_verdict(detections))


def _online_detector(args: argparse.Namespace, rate_hz: float) -> Any:
    """A causal detector for samples 1 / rate_hz apart (``Detector.online(dt)``)."""
    from detector import pipeline

    detector = pipeline.make_detector(
        args.method, wavelet=args.wavelet, use_gyro=args.use_gyro, profile=args.loaded_profile
    )
    return detector.online(1.0 / rate_hz)


def _profile(args: argparse.Namespace) -> Any:
    """The detector profile named by ``--profile`` (UsageError when unknown or bad)."""
    from detector.profiles import load_profile

    try:
        return load_profile(args.profile)
    except ValueError as exc:
        raise UsageError(f"--profile: {exc}") from None


def _run_serial(args: argparse.Namespace, options: ReadOptions, mcap_out: Path | None) -> int:
    from detector.io.serial_stream import SampleStream, open_serial, serial_reader

    rate = options.rate_hz or DEFAULT_RATE_HZ
    if args.baud <= 0:
        raise UsageError(f"--baud must be positive, got {args.baud}")
    try:
        port = open_serial(args.serial, args.baud)
    except ReadError as exc:
        raise UsageError(str(exc)) from None
    warnings: list[str] = []
    if options.motor_on_s is None and options.motor_off_s is None:
        warnings.append("live input without --motor-on/--motor-off: motor assumed on (u_m = 1)")
    for w in warnings:
        if not args.json:
            print(f"paddysim: warning: {w}", file=sys.stderr)
    detector = _online_detector(args, rate)
    stream = SampleStream(serial_reader(port), rate_hz=rate, mount=options.mount)
    detections: list[dict[str, float | None]] = []
    raw_detections: list[Any] = []
    t_list: list[float] = []
    accel: list[np.ndarray] = []
    gyro: list[np.ndarray] = []
    motor: list[float] = []
    on = -math.inf if options.motor_on_s is None else options.motor_on_s
    off = math.inf if options.motor_off_s is None else options.motor_off_s
    banner = f"{args.serial}: listening at {args.baud} baud, {rate:g} Hz (Ctrl-C ends)"
    print(banner, file=sys.stderr if args.json else sys.stdout, flush=True)
    try:
        for sample in stream:
            u_m = 1.0 if on <= sample.t < off else 0.0
            t_list.append(sample.t)
            accel.append(sample.accel)
            gyro.append(sample.gyro)
            motor.append(u_m)
            for det in detector.push(sample.t, sample.accel, sample.gyro, u_m):
                d = detection_dict(det)
                detections.append(d)
                raw_detections.append(det)
                if args.json:
                    print(json.dumps({"event": "detection", **d}), flush=True)
                else:
                    print(f"  {_describe(d, True)}", flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        port.close()
    stats = stream.stats
    if stats.problems or stats.garbage_bytes:
        from detector.io.witmotion import stats_warning

        warning = stats_warning(stats)
        if warning:
            warnings.append(warning)
            if not args.json:
                print(f"paddysim: warning: {warning}", file=sys.stderr)
    if mcap_out is not None and t_list:
        from detector.io.mcap_writer import write_detection_mcap

        trace = ImuTrace(
            t=np.asarray(t_list),
            accel=np.asarray(accel),
            gyro=np.asarray(gyro),
            motor=np.asarray(motor),
            t0_stamp_s=stream.t0_wall_s or 0.0,
            source=args.serial,
        )
        live = _LiveResult(
            method=args.method,
            wavelet=args.wavelet,
            mode="online",
            detections=tuple(raw_detections),
            warnings=tuple(warnings),
        )
        write_detection_mcap(mcap_out, trace, live, source=args.serial)
    if args.json:
        summary = _summary(args, stream.t0_wall_s, detections, warnings)
        print(json.dumps({"event": "end", **summary}))
    else:
        print(f"end of stream after {len(t_list)} samples")
        print(_verdict(detections))
    return 0
