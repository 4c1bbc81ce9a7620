"""Reading a captured HWT905 binary stream (a file of WitMotion frames) into a trace.

The stream carries no time: :func:`read_witmotion_bin` stamps sample k at k / rate_hz.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from detector.io.checks import (
    DEFAULT_LIMITS,
    CheckLimits,
    Mount,
    RawSamples,
    ReadError,
    finalize,
)
from detector.io.witmotion.parser import WitFrameParser, WitSample, stats_warning
from detector.io.witmotion.protocol import DEFAULT_SCALES, WitScales
from detector.sensor import IMU_RATE_HZ
from detector.trace import ImuTrace


def samples_to_raw(samples: list[WitSample], rate_hz: float, warnings: list[str]) -> RawSamples:
    """Stack samples stamped k / rate_hz (s); angles dropped (warning) if any is missing."""
    n = len(samples)
    accel = np.array([s.accel for s in samples]).reshape(n, 3)
    gyro = np.array([s.gyro for s in samples]).reshape(n, 3)
    with_angles = [s.angles is not None for s in samples]
    angles = None
    if all(with_angles):
        angles = np.array([s.angles for s in samples]).reshape(n, 3)
    elif any(with_angles):
        warnings.append(f"{n - sum(with_angles)} samples lack an angle frame; angles dropped")
    return RawSamples(t=np.arange(n) / rate_hz, accel=accel, gyro=gyro, angles=angles)


def read_witmotion_bin(
    path: str | os.PathLike[str],
    *,
    rate_hz: float = IMU_RATE_HZ,
    motor_on_s: float | None = None,
    motor_off_s: float | None = None,
    mount: Mount | None = None,
    scales: WitScales = DEFAULT_SCALES,
    limits: CheckLimits = DEFAULT_LIMITS,
) -> ImuTrace:
    """Read a captured HWT905 binary stream; sample k is stamped k / ``rate_hz`` s.

    Returns an :class:`ImuTrace` (SI, ``t0_stamp_s`` = 0); parser counts are in
    ``meta["parser"]``.  Raises :class:`ReadError` when no sample can be assembled.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ReadError(f"cannot open {p}: {exc.strerror}") from exc
    if not data:
        raise ReadError(f"{p.name}: empty file")
    if not rate_hz > 0:
        raise ReadError(f"sample rate must be positive, got {rate_hz} Hz")
    parser = WitFrameParser(scales)
    samples = parser.feed(data) + parser.flush()
    stats = parser.stats
    if not samples:
        raise ReadError(
            f"{p.name}: no WitMotion samples found ({stats.frames} valid frames, "
            f"{stats.garbage_bytes} garbage bytes): not an HWT905 binary capture?"
        )
    warnings: list[str] = []
    if (warning := stats_warning(stats)) is not None:
        warnings.append(warning)
    raw = samples_to_raw(samples, rate_hz, warnings)
    return finalize(
        raw,
        source=p.name,
        t0_stamp_s=0.0,
        dt=1.0 / rate_hz,
        mount=mount,
        motor_on_s=motor_on_s,
        motor_off_s=motor_off_s,
        limits=limits,
        warnings=warnings,
        meta={"format": "witmotion-bin", "parser": vars(stats), "rate_hz": rate_hz},
    )
