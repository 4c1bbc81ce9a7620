"""What ``paddysim detect`` prints: the JSON form of detections, risk estimates and the
summary, their one-line descriptions, the verdict and warnings (times in s from the first
IMU sample)."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from detector.assessment.risk import RiskEstimate
from detector.decision import STRENGTH_UNITS, Detection


def finite(v: Any) -> float | None:
    if v is None:
        return None
    f = float(v)
    return f if math.isfinite(f) else None


def detection_dict(
    det: Detection, risk: RiskEstimate | None = None, *, online: bool = False
) -> dict[str, Any]:
    """The JSON form of a detection (s from the first sample; None when undefined).

    Online detections also carry ``p_stranded`` and ``t_risk_s`` from ``risk`` (a
    :class:`detector.assessment.risk.RiskEstimate`, or None without a risk model).
    """
    out: dict[str, Any] = {
        "t_collision_s": finite(det.t_collision_s),
        "t_decision_s": finite(getattr(det, "t_decision_s", None)),
        "strength": finite(getattr(det, "strength", None)),
    }
    if online:
        out["p_stranded"] = None if risk is None else finite(risk.p_stranded)
        out["t_risk_s"] = None if risk is None else finite(risk.t_risk_s)
        out["risk_uses_wheels"] = None if risk is None else bool(risk.uses_wheels)
    return out


def summary_dict(
    args: argparse.Namespace, t0_stamp_s: float | None, detections: list, warnings: list
) -> dict[str, Any]:
    from paddysim.trial.stamp import output_provenance

    return {
        "file": args.file if args.file is not None else args.serial,
        "method": args.method,
        "wavelet": args.wavelet,
        "mode": "online" if args.serial is not None else args.mode,
        "t0_stamp_s": t0_stamp_s,
        "detections": detections,
        "warnings": list(warnings),
        "provenance": output_provenance(),
    }


def describe(det: dict[str, Any], online: bool, method: str = "") -> str:
    parts = [f"collision at {det['t_collision_s']:.2f} s"]
    if online and det["t_decision_s"] is not None:
        parts.append(f"decided at {det['t_decision_s']:.2f} s")
    if det["strength"] is not None:
        unit = STRENGTH_UNITS.get(method, "").split(" (")[0]
        parts.append(f"strength {det['strength']:.3g} {unit}".rstrip())
    if det.get("p_stranded") is not None:
        parts.append(describe_risk(det))
    return ", ".join(parts)


def describe_risk(est: dict[str, Any]) -> str:
    return f"p_stranded {est['p_stranded']:.2f} (estimated at {est['t_risk_s']:.2f} s)"


def verdict(detections: list[dict[str, float | None]]) -> str:
    if not detections:
        return "verdict: no collision detected"
    first = detections[0]["t_collision_s"]
    more = f" ({len(detections)} detections)" if len(detections) > 1 else ""
    return f"verdict: collision detected at {first:.2f} s{more}"


def warn(args: argparse.Namespace, warnings: list[str], text: str) -> None:
    warnings.append(text)
    if not args.json:
        print(f"paddysim: warning: {text}", file=sys.stderr)


def risk_dict(est: RiskEstimate) -> dict[str, float | None]:
    return {
        "t_collision_s": finite(est.t_collision_s),
        "p_stranded": finite(est.p_stranded),
        "t_risk_s": finite(est.t_risk_s),
    }
