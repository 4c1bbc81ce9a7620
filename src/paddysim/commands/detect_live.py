"""``paddysim detect --serial``: the live loop over an HWT905 stream, its printing as
detections and risk estimates are decided, and its ``--write-mcap`` record."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from detector import pipeline
from detector.assessment.step import OnlineAssessment
from detector.decision import Detection
from detector.io import ReadError, ReadOptions
from detector.io.streaming import LiveRecord
from detector.sensor import IMU_RATE_HZ
from paddysim.commands._detect_output import (
    describe,
    describe_risk,
    detection_dict,
    risk_dict,
    summary_dict,
    verdict,
    warn,
)
from paddysim.errors import UsageError


@dataclass(frozen=True, kw_only=True)
class _LiveResult:
    """A DetectionResult-like record of a live session (for ``--write-mcap``)."""

    method: str
    wavelet: str
    mode: str
    detections: tuple[Detection, ...]
    series: dict[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()


def _online_assessment(args: argparse.Namespace, rate_hz: float) -> OnlineAssessment:
    """The live assessment for samples 1 / rate_hz apart: the causal detector of
    ``--method`` (``Detector.online(dt)``) and the profile's IMU-only risk model."""
    detector = pipeline.make_detector(
        args.method, wavelet=args.wavelet, use_gyro=args.use_gyro, profile=args.loaded_profile
    )
    dt = 1.0 / rate_hz
    return OnlineAssessment.for_profile(args.loaded_profile, dt, detector=detector.online(dt))


def run_serial(args: argparse.Namespace, options: ReadOptions, mcap_out: Path | None) -> int:
    """The live loop (:func:`detector.io.streaming.run_stream`) with its printing."""
    from detector.io.serial_stream import SampleStream, open_serial, serial_reader
    from detector.io.streaming import run_stream

    rate = options.rate_hz or IMU_RATE_HZ
    try:
        port = open_serial(args.serial, args.baud)
    except ReadError as exc:
        raise UsageError(str(exc)) from None
    warnings: list[str] = []
    if args.loaded_profile.sensor is not None:
        warn(args, warnings, "the profile's sensor correction is not applied to live streams")
    if options.motor_on_s is None and options.motor_off_s is None:
        warn(
            args, warnings, "live input without --motor-on/--motor-off: motor assumed on (u_m = 1)"
        )
    assessment = _online_assessment(args, rate)
    stream = SampleStream(serial_reader(port), rate_hz=rate, mount=options.mount)
    banner = f"{args.serial}: listening at {args.baud} baud, {rate:g} Hz (Ctrl-C ends)"
    print(banner, file=sys.stderr if args.json else sys.stdout, flush=True)
    try:
        record = run_stream(
            stream,
            assessment,
            motor_on_s=options.motor_on_s,
            motor_off_s=options.motor_off_s,
            on_detection=lambda det: _live_event(args, "detection", detection_dict(det)),
            on_risk=lambda est: _live_event(args, "risk", risk_dict(est)),
        )
    finally:
        port.close()
    if stream.stats.problems or stream.stats.garbage_bytes:
        from detector.io.witmotion.parser import stats_warning

        warning = stats_warning(stream.stats)
        if warning:
            warn(args, warnings, warning)
    if mcap_out is not None:
        _write_live_mcap(args, record, stream.t0_wall_s, warnings, mcap_out)
    detections = _live_detections(record)
    if args.json:
        summary = summary_dict(args, stream.t0_wall_s, detections, warnings)
        print(json.dumps({"event": "end", **summary}))
    else:
        print(f"end of stream after {record.n} samples")
        print(verdict(detections))
    return 0


def _live_event(args: argparse.Namespace, event: str, d: dict[str, Any]) -> None:
    """Print a live detection or risk estimate as it is made (JSON Lines with --json)."""
    if args.json:
        print(json.dumps({"event": event, **d}), flush=True)
    elif event == "detection":
        print(f"  {describe(d, True, args.method)}", flush=True)
    else:
        print(f"  collision at {d['t_collision_s']:.2f} s: {describe_risk(d)}", flush=True)


def _live_detections(record: LiveRecord) -> list[dict[str, Any]]:
    """The session's detections, each with its risk estimate (matched on t_collision_s)."""
    by_time = {float(r.t_collision_s): r for r in record.risks}
    return [
        detection_dict(d, by_time.get(float(d.t_collision_s)), online=True)
        for d in record.detections
    ]


def _write_live_mcap(
    args: argparse.Namespace,
    record: LiveRecord,
    t0_wall_s: float | None,
    warnings: list[str],
    out: Path,
) -> None:
    trace = record.trace(t0_stamp_s=t0_wall_s or 0.0, source=args.serial)
    if trace is None:
        return
    from detector.io.mcap_writer import write_detection_mcap

    live = _LiveResult(
        method=args.method,
        wavelet=args.wavelet,
        mode="online",
        detections=tuple(record.detections),
        warnings=tuple(warnings),
    )
    write_detection_mcap(out, trace, live, source=args.serial)
