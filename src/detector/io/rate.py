"""Bring a recording faster than the detector's tuned rate down to it.

The detector's thresholds and wavelet scales were tuned at the paper's 20 Hz
(:data:`detector.sensor.IMU_RATE_HZ`); the HWT905 delivers up to 200 Hz and other IMUs
up to 1 kHz.  A faster trace is low-pass filtered (a zero-phase 4th-order Butterworth at
:data:`CUTOFF_FRACTION` of the target's Nyquist frequency: no aliasing, no delay) and
sampled at the target rate by linear interpolation; the motor command is held
(zero-order), the fused angles and wheel channels are interpolated.  A trace at or below
the target rate is returned unchanged.  Units: s, Hz.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.signal import butter, sosfiltfilt

from detector.trace import FloatArray, ImuTrace
from detector.wheels import resample_wheels

#: The low-pass cut-off as a fraction of the target's Nyquist frequency (8 Hz at 20 Hz).
CUTOFF_FRACTION = 0.8
#: Relative rate difference below which a trace counts as at the target rate.
RATE_TOLERANCE = 0.01
#: Order of the Butterworth low-pass.
FILTER_ORDER = 4


def _lowpass(x: FloatArray, dt_src: float, dt_target: float) -> FloatArray:
    cutoff_hz = CUTOFF_FRACTION * 0.5 / dt_target
    sos = butter(FILTER_ORDER, cutoff_hz, btype="low", fs=1.0 / dt_src, output="sos")
    padlen = min(3 * (2 * len(sos) + 1), x.shape[0] - 1)
    return sosfiltfilt(sos, x, axis=0, padlen=padlen)


def match_rate(trace: ImuTrace, rate_hz: float) -> tuple[ImuTrace, str | None]:
    """``trace`` at ``rate_hz`` (Hz) when it is faster, with a one-line note; else
    ``(trace, None)`` unchanged."""
    dt_src = trace.dt
    dt_target = 1.0 / rate_hz
    if not (trace.n >= 2 and dt_src > 0.0) or dt_src >= dt_target * (1.0 - RATE_TOLERANCE):
        return trace, None
    t = trace.t
    t_new = np.arange(0.0, float(t[-1]) + 0.5 * dt_target, dt_target)
    t_new = t_new[t_new <= float(t[-1]) + 1e-9 * dt_target]

    def move(arr: FloatArray, *, filtered: bool = True, unwrap: bool = False) -> FloatArray:
        src = np.unwrap(arr, axis=0) if unwrap else arr
        src = _lowpass(src, dt_src, dt_target) if filtered else src
        out = np.column_stack([np.interp(t_new, t, src[:, k]) for k in range(src.shape[1])])
        return (out + np.pi) % (2 * np.pi) - np.pi if unwrap else out

    motor = None
    if trace.motor is not None:
        idx = np.clip(np.searchsorted(t, t_new, side="right") - 1, 0, trace.n - 1)
        motor = trace.motor[idx]
    note = (
        f"resampled from {1.0 / dt_src:.4g} Hz ({trace.n} samples) to {rate_hz:g} Hz "
        f"({t_new.shape[0]} samples), the rate the detector was tuned at (low-pass "
        f"{CUTOFF_FRACTION * 0.5 * rate_hz:g} Hz, zero phase)"
    )
    meta = {**trace.meta, "warnings": [*trace.meta.get("warnings", []), note]}
    out = replace(
        trace,
        t=t_new,
        accel=move(trace.accel),
        gyro=move(trace.gyro),
        angles=None if trace.angles is None else move(trace.angles, filtered=False, unwrap=True),
        motor=motor,
        wheels=None if trace.wheels is None else resample_wheels(t, trace.wheels, t_new),
        meta=meta,
    )
    return out, note
