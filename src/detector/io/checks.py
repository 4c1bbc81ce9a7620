"""Validation, resampling, sensor mounting and motor signal, shared by every reader.

Every reader parses its format into :class:`RawSamples` (SI units, sensor frame, times
in s on any origin) and hands them to :func:`finalize`, which applies the same checks
in the same order and returns an :class:`~detector.trace.ImuTrace`:

1. NaN or infinite values -> :class:`ReadError` (first bad sample index and time);
2. unsorted or duplicated timestamps -> :class:`ReadError`;
3. a gap longer than ``CheckLimits.max_gap_s`` -> :class:`ReadError`;
4. a trace shorter than ``CheckLimits.min_duration_s`` -> :class:`ReadError`;
5. irregular timestamps (jitter above ``CheckLimits.jitter_tolerance`` x dt) -> linear
   resampling onto a uniform grid, with a warning stating the jitter and sample counts;
6. samples at the sensor's full scale -> warning (clipped data);
7. the sensor mounting (:class:`Mount`) rotates accel, gyro and angles into the robot's
   axes; the motor command comes from the file, from given on/off times, or is inferred
   from the onset of vibration (flagged ``motor_inferred`` with a warning).

Warnings go into ``ImuTrace.meta["warnings"]`` (a list of str); nothing is printed.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from detector.sensor import HWT905_ACCEL_RANGE_G, HWT905_GYRO_RANGE_DPS
from detector.text import printable  # noqa: F401 (re-exported; one home: detector.text)
from detector.trace import STANDARD_GRAVITY, FloatArray, ImuTrace


class ReadError(ValueError):
    """A recording cannot be read or fails a check; the message is one line."""


#: Longest excerpt of a file's own text (a header line) quoted in a message, characters.
MAX_QUOTED_CHARS = 160


@dataclass(frozen=True, kw_only=True)
class CheckLimits:
    """Limits of the input checks."""

    max_gap_s: float = 0.5  # s; longest tolerated gap between samples (10 samples at 20 Hz)
    min_duration_s: float = 16.0  # s; 2 x the longest wavelet band period (8 s, paper sec. 4)
    jitter_tolerance: float = 0.02  # fraction of dt; larger deviations trigger resampling
    accel_full_scale: float = HWT905_ACCEL_RANGE_G * STANDARD_GRAVITY  # m/s^2; HWT905 range
    gyro_full_scale: float = math.radians(HWT905_GYRO_RANGE_DPS)  # rad/s; HWT905 range
    clip_fraction: float = 32767.0 / 32768.0  # of full scale; the largest int16 reading


DEFAULT_LIMITS = CheckLimits()

#: Most points the motor-interval fit works on (longer traces are block-averaged).
_MAX_FIT_POINTS = 1000
#: Smallest positive spread used before a log (an axis that never moves).
_TINY = 1e-300

#: Relative slack for float comparisons (end of a time grid, full-scale level).
_FLOAT_SLACK = 1e-9


@dataclass(frozen=True, kw_only=True)
class MotorInference:
    """Parameters of the motor-on/off inference from the vibration level."""

    window_s: float = 1.0  # s; moving window of the vibration level (about 1 pitching cycle)
    min_contrast: float = 4.0  # driving/resting median level ratio needed to trust a split
    floor_fraction: float = 1e-3  # of an axis' largest moving std: floor before the log


@dataclass(frozen=True, kw_only=True)
class RawSamples:
    """Samples as parsed, before any check.

    Attributes:
        t: sample times, s, shape (N,), any origin (epoch, chip clock, 0).
        accel: specific force in the sensor frame, m/s^2, (N, 3).
        gyro: angular rate in the sensor frame, rad/s, (N, 3).
        angles: fused roll, pitch, yaw (ZYX), rad, (N, 3), or None.
        motor: motor command u_m, (N,), or None when the file has none.
    """

    t: FloatArray
    accel: FloatArray
    gyro: FloatArray
    angles: FloatArray | None = None
    motor: FloatArray | None = None


@dataclass(frozen=True, kw_only=True)
class Mount:
    """Sensor mounting: robot axis i = sign[i] x sensor axis axis[i].

    Attributes:
        matrix: signed permutation M with v_robot = M @ v_sensor, (3, 3).
        spec: the text it was parsed from (e.g. ``"x=-y,y=x,z=z"``).
    """

    matrix: FloatArray = field(default_factory=lambda: np.eye(3))
    spec: str = "x=x,y=y,z=z"

    @property
    def is_identity(self) -> bool:
        """True when the sensor axes are the robot axes."""
        return bool(np.array_equal(self.matrix, np.eye(3)))


_MOUNT_ITEM = re.compile(r"^\s*([xyz])\s*=\s*([+-]?)\s*([xyz])\s*$")


def parse_mount(spec: str) -> Mount:
    """Parse ``"x=-y,y=x,z=z"`` (robot axis = signed sensor axis) into a :class:`Mount`.

    Every robot axis must be given once, every sensor axis used once, and the result a
    proper rotation (determinant +1, no mirror).  Raises :class:`ReadError` otherwise.
    """
    axes = "xyz"
    matrix = np.zeros((3, 3))
    seen_robot: set[str] = set()
    for item in spec.split(","):
        match = _MOUNT_ITEM.match(item)
        if match is None:
            raise ReadError(f"bad mount item {item.strip()!r} in {spec!r}: expected e.g. 'x=-y'")
        robot, sign, sensor = match.groups()
        if robot in seen_robot:
            raise ReadError(f"mount {spec!r} gives robot axis {robot} twice")
        seen_robot.add(robot)
        matrix[axes.index(robot), axes.index(sensor)] = -1.0 if sign == "-" else 1.0
    if len(seen_robot) != 3:
        raise ReadError(f"mount {spec!r} must give all of x, y and z")
    if not np.array_equal(np.abs(matrix).sum(axis=0), np.ones(3)):
        raise ReadError(f"mount {spec!r} uses a sensor axis twice")
    if np.linalg.det(matrix) < 0:
        raise ReadError(f"mount {spec!r} is a mirror image (left-handed), not a rotation")
    return Mount(matrix=matrix, spec=spec.replace(" ", ""))


def apply_mount(mount: Mount, raw: RawSamples) -> RawSamples:
    """Rotate sensor-frame accel (m/s^2), gyro (rad/s) and fused angles (rad) to robot axes.

    Angles are roll, pitch, yaw (ZYX) of the sensor in the world; the robot's are those of
    R_world<-robot = R_world<-sensor @ M^T.  Times and motor are passed through.
    """
    if mount.is_identity:
        return raw
    m = mount.matrix
    angles = None
    if raw.angles is not None:
        r_ws = Rotation.from_euler("ZYX", raw.angles[:, ::-1])
        r_wr = r_ws * Rotation.from_matrix(m.T)
        angles = r_wr.as_euler("ZYX")[:, ::-1].copy()
    return RawSamples(
        t=raw.t, accel=raw.accel @ m.T, gyro=raw.gyro @ m.T, angles=angles, motor=raw.motor
    )


def motor_from_times(t: FloatArray, on_s: float | None, off_s: float | None) -> FloatArray:
    """u_m = 1 for on_s <= t < off_s, else 0 (t in s from the first sample).

    A missing ``on_s`` means on from the start; a missing ``off_s`` means on to the end.
    """
    on = -math.inf if on_s is None else on_s
    off = math.inf if off_s is None else off_s
    if off <= on:
        raise ReadError(f"motor off time {off_s} s is not after motor on time {on_s} s")
    return ((t >= on) & (t < off)).astype(float)


@dataclass(frozen=True, kw_only=True)
class MotorEstimate:
    """An inferred motor command: u_m per sample, (N,), and the warning to report."""

    motor: FloatArray
    warning: str


def rolling_std(x: FloatArray, width: int) -> FloatArray:
    """Centred moving standard deviation over ``width`` samples, (N,) like ``x``.

    No padding: the windows shrink at the ends (so a constant offset such as gravity
    does not create edge artefacts).
    """
    n = x.shape[0]
    centred = x - np.median(x)  # keeps the running sums well conditioned
    c1 = np.concatenate([[0.0], np.cumsum(centred)])
    c2 = np.concatenate([[0.0], np.cumsum(centred**2)])
    k = np.arange(n)
    lo = np.maximum(0, k - width // 2)
    hi = np.minimum(n, k + width // 2 + 1)
    count = hi - lo
    mean = (c1[hi] - c1[lo]) / count
    return np.sqrt(np.maximum((c2[hi] - c2[lo]) / count - mean**2, 0.0))


@dataclass(frozen=True, kw_only=True)
class StepFit:
    """The best single on-interval of a level signal.

    Attributes:
        first: index of the first "on" sample.
        stop: index one past the last "on" sample.
        step: mean level inside minus mean level outside (log units).
    """

    first: int
    stop: int
    step: float


def fit_on_interval(y: FloatArray, *, min_len: int) -> StepFit:
    """Least-squares fit of a two-level signal, high on [first, stop), low elsewhere.

    Exhaustive over all intervals of at least ``min_len`` samples that leave at least
    one sample outside, with running sums (O(N^2) memory: the callers pass at most a
    few thousand samples).
    """
    n = y.shape[0]
    c1 = np.concatenate([[0.0], np.cumsum(y)])
    c2_total = float(np.sum(y**2))
    a = np.arange(n + 1)[:, None]
    b = np.arange(n + 1)[None, :]
    count_in = (b - a).astype(float)
    count_out = n - count_in
    valid = (count_in >= min_len) & (count_out >= 1)
    sum_in = c1[b] - c1[a]
    sum_out = c1[-1] - sum_in
    with np.errstate(divide="ignore", invalid="ignore"):
        sse = c2_total - sum_in**2 / count_in - sum_out**2 / count_out
        step = sum_in / count_in - sum_out / count_out
    sse = np.where(valid & (step > 0), sse, np.inf)
    i, j = np.unravel_index(int(np.argmin(sse)), sse.shape)
    if not np.isfinite(sse[i, j]):
        return StepFit(first=0, stop=n, step=0.0)
    return StepFit(first=int(i), stop=int(j), step=float(step[i, j]))


def infer_motor(
    t: FloatArray,
    accel: FloatArray,
    gyro: FloatArray,
    params: MotorInference | None = None,
) -> MotorEstimate:
    """Infer u_m from the vibration level (t s, accel m/s^2, gyro rad/s, robot axes).

    Level: the sum over the six accel and gyro axes of the log of their moving standard
    deviation (``params.window_s``, floored at ``params.floor_fraction`` of its
    maximum); an axis that does not respond to driving adds no step.  Driving
    (star-wheel pitching at about 1.3 Hz) raises the level over one interval: the
    best-fitting single interval of a two-level signal (least squares) is taken as
    motor on, shrunk by half a window at each inner edge (the log of a moving spread
    rises as soon as the window touches driving samples).  When the step is below
    ``log(params.min_contrast)`` the motor is assumed on throughout.  A heuristic,
    flagged by the caller: record ``/motor/command`` or give the times.
    """
    params = params or MotorInference()
    n = t.shape[0]
    dt = float(np.median(np.diff(t))) if n > 1 else 1.0
    width = max(3, round(params.window_s / dt))
    level = np.zeros(n)
    for column in (*accel.T, *gyro.T):
        std = rolling_std(np.asarray(column, dtype=float), width)
        # floor: a quantised axis at rest has zero spread; cap its log contrast
        floor = max(params.floor_fraction * float(std.max()), _TINY)
        level += np.log(np.maximum(std, floor))
    block = max(1, math.ceil(n / _MAX_FIT_POINTS))  # fit on block means of long traces
    m = n // block
    coarse = level[: m * block].reshape(m, block).mean(axis=1) if m >= 2 else level
    fit = fit_on_interval(coarse, min_len=max(1, width // block))
    if fit.step < math.log(params.min_contrast):
        return MotorEstimate(
            motor=np.ones(n),
            warning=(
                "motor command inferred: no clear motor start/stop in the vibration level; "
                "assumed on throughout (give --motor-on/--motor-off)"
            ),
        )
    half = width // 2
    first = 0 if fit.first == 0 else min(fit.first * block + half, n - 1)
    stop = n if fit.stop == m else max(fit.stop * block - half, first + 1)
    motor = np.zeros(n)
    motor[first:stop] = 1.0
    off = "the end" if stop >= n else f"{t[stop]:.2f} s"
    return MotorEstimate(
        motor=motor,
        warning=(
            f"motor command inferred from the vibration level: on {t[first]:.2f} s, "
            f"off {off} (give --motor-on/--motor-off to override)"
        ),
    )


def _first_bad(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])


def check_values(raw: RawSamples) -> None:
    """Raise :class:`ReadError` on NaN/inf values or unsorted/duplicated timestamps."""
    t = raw.t
    if t.shape[0] == 0:
        raise ReadError("no samples")
    if not np.all(np.isfinite(t)):
        i = _first_bad(~np.isfinite(t))
        raise ReadError(f"non-finite timestamp at sample {i}")
    for name in ("accel", "gyro", "angles", "motor"):
        arr = getattr(raw, name)
        if arr is None:
            continue
        bad = ~np.isfinite(arr) if arr.ndim == 1 else ~np.all(np.isfinite(arr), axis=1)
        if bad.any():
            i = _first_bad(bad)
            raise ReadError(f"NaN or infinite {name} at sample {i} (t = {t[i] - t[0]:.3f} s)")
    d = np.diff(t)
    if (d < 0).any():
        i = _first_bad(d < 0) + 1
        raise ReadError(f"timestamps go backwards at sample {i} (t = {t[i] - t[0]:.3f} s)")
    if (d == 0).any():
        i = _first_bad(d == 0) + 1
        raise ReadError(f"duplicated timestamp at sample {i} (t = {t[i] - t[0]:.3f} s)")


@dataclass(frozen=True, kw_only=True)
class Resampled:
    """Samples on a uniform time grid.

    Attributes:
        raw: the samples, times in s from the first sample (t[0] == 0).
        dt: the grid interval, s.
        warnings: what was done (empty when the input was already uniform).
    """

    raw: RawSamples
    dt: float
    warnings: tuple[str, ...] = ()


def _hold(t_src: FloatArray, v: FloatArray, t_new: FloatArray) -> FloatArray:
    """Zero-order hold of a step signal (motor command)."""
    idx = np.clip(np.searchsorted(t_src, t_new, side="right") - 1, 0, t_src.shape[0] - 1)
    return v[idx]


def nominal_interval(median_dt: float, limits: CheckLimits) -> float:
    """The sensor's nominal interval, s: 1 / (whole Hz) when the median interval is within
    the jitter tolerance of one (sensors run at whole-Hz rates), else the median itself."""
    rate = 1.0 / median_dt
    whole = round(rate)
    if whole >= 1 and abs(rate - whole) <= limits.jitter_tolerance * rate:
        return 1.0 / whole
    return median_dt


def _check_span(t: FloatArray, d: FloatArray, limits: CheckLimits) -> float:
    """The duration of times ``t`` (s, from 0; ``d`` their intervals) after the gap and
    length checks (ReadError when one fails)."""
    n = t.shape[0]
    if n >= 2 and d.max() > limits.max_gap_s:
        i = int(np.argmax(d))
        raise ReadError(
            f"gap of {d[i]:.3f} s after sample {i} (t = {t[i]:.3f} s) exceeds the "
            f"{limits.max_gap_s:g} s limit"
        )
    duration = float(t[-1]) if n else 0.0
    if duration < limits.min_duration_s:
        raise ReadError(
            f"trace is {duration:.2f} s long ({n} samples); the wavelet bands need at "
            f"least {limits.min_duration_s:g} s"
        )
    return duration


def _interp3(t: FloatArray, arr: FloatArray, t_new: FloatArray, unwrap: bool = False) -> FloatArray:
    """Linear interpolation of (N, 3) ``arr`` from ``t`` to ``t_new``; angles (rad)
    unwrapped first and wrapped back to [-pi, pi)."""
    src = np.unwrap(arr, axis=0) if unwrap else arr
    out = np.column_stack([np.interp(t_new, t, src[:, k]) for k in range(3)])
    if unwrap:
        out = (out + np.pi) % (2 * np.pi) - np.pi
    return out


def resample_uniform(raw: RawSamples, *, dt: float | None, limits: CheckLimits) -> Resampled:
    """Check gaps and length; resample to a uniform grid when the timestamps jitter.

    ``dt`` (s) is the target interval (None: the median interval, snapped to a whole-Hz
    rate by :func:`nominal_interval`).  Times are returned
    relative to the first sample.  Accel, gyro and angles (unwrapped) are interpolated
    linearly; the motor command is held (zero-order).
    """
    t = raw.t - raw.t[0]
    n = t.shape[0]
    d = np.diff(t)
    duration = _check_span(t, d, limits)
    median = float(np.median(d))
    target = nominal_interval(median, limits) if dt is None else dt
    jitter = np.abs(d - target)
    if dt is None or math.isclose(dt, median, rel_tol=limits.jitter_tolerance):
        irregular = jitter > limits.jitter_tolerance * target
        if not irregular.any():
            return Resampled(raw=_replace_t(raw, t), dt=target)
    else:
        irregular = np.ones_like(d, dtype=bool)
    t_new = np.arange(0.0, duration + 0.5 * target, target)
    t_new = t_new[t_new <= duration + _FLOAT_SLACK * target]  # no extrapolation
    resampled = RawSamples(
        t=t_new,
        accel=_interp3(t, raw.accel, t_new),
        gyro=_interp3(t, raw.gyro, t_new),
        angles=None if raw.angles is None else _interp3(t, raw.angles, t_new, unwrap=True),
        motor=None if raw.motor is None else _hold(t, raw.motor, t_new),
    )
    if dt is not None and not math.isclose(dt, median, rel_tol=limits.jitter_tolerance):
        warning = (
            f"resampled {n} samples (median interval {median * 1e3:.3f} ms) to "
            f"{t_new.shape[0]} at the requested dt = {target * 1e3:.3f} ms"
        )
    else:
        warning = (
            f"resampled {n} samples to {t_new.shape[0]} at dt = {target * 1e3:.3f} ms: "
            f"{int(irregular.sum())} intervals off by more than "
            f"{limits.jitter_tolerance * 100:g} % (max jitter {jitter.max() * 1e3:.3f} ms)"
        )
    return Resampled(raw=resampled, dt=target, warnings=(warning,))


def _replace_t(raw: RawSamples, t: FloatArray) -> RawSamples:
    return RawSamples(t=t, accel=raw.accel, gyro=raw.gyro, angles=raw.angles, motor=raw.motor)


def clipping_warnings(raw: RawSamples, limits: CheckLimits) -> list[str]:
    """Warnings for samples at the accelerometer's or gyro's full scale (sensor frame)."""
    out = []
    for name, arr, full in (
        ("accel", raw.accel, limits.accel_full_scale),
        ("gyro", raw.gyro, limits.gyro_full_scale),
    ):
        level = limits.clip_fraction * full * (1.0 - _FLOAT_SLACK)
        clipped = np.any(np.abs(arr) >= level, axis=1)
        if clipped.any():
            i = _first_bad(clipped)
            out.append(
                f"{int(clipped.sum())} {name} samples at full scale (clipped), first at "
                f"sample {i} (t = {raw.t[i] - raw.t[0]:.3f} s)"
            )
    return out


#: The plausible range of the specific force's magnitude at rest, in g: outside it the
#: accelerometer's unit is likely wrong (g read as m/s^2 gives ~0.1 g, m/s^2 read as g
#: ~9.8 g).
REST_G_RANGE = (0.7, 1.3)
#: Least share of the specific force at rest along the robot's Z (gravity with the robot
#: level within ~37 degrees): less means the mounting (``--mount``) is likely wrong.
REST_Z_SHARE = 0.8
#: The motor command's range: u_m is a fraction of the no-load speed.
MOTOR_COMMAND_RANGE = (-1.0, 1.0)
#: Shortest rest the plausibility check uses, s (else: the first second of the trace).
_REST_MIN_S = 0.5


def _rest_samples(t: FloatArray, motor: FloatArray) -> np.ndarray:
    """Indices of the samples at rest: before the motor first starts when that leaves at
    least ``_REST_MIN_S``, else the first second."""
    on = np.flatnonzero(np.abs(motor) > 1e-9)
    end = int(on[0]) if on.size else t.shape[0]
    if end == 0 or t[end - 1] - t[0] < _REST_MIN_S:
        end = int(np.searchsorted(t, t[0] + 1.0, side="right"))
    return np.arange(max(end, 1))


def plausibility(accel: FloatArray, t: FloatArray, motor: FloatArray) -> list[str]:
    """Warnings about units and mounting (robot frame, m/s^2, after the mounting): the
    specific force's magnitude and axis at rest, and the motor command's range.

    Raises :class:`ReadError` when every acceleration sample is zero on every axis (a
    dead accelerometer or an empty column: nothing can be detected).
    """
    if not np.any(accel):
        raise ReadError(
            "the acceleration is zero on every axis in every sample: a dead accelerometer "
            "or empty columns; nothing can be detected"
        )
    out = []
    rest = accel[_rest_samples(t, motor)].mean(axis=0)
    size = float(np.linalg.norm(rest))
    g = size / STANDARD_GRAVITY
    if not REST_G_RANGE[0] <= g <= REST_G_RANGE[1]:
        hint = (
            "values in g labelled m/s^2?"
            if 0.07 <= g <= 0.13
            else "values in m/s^2 labelled g?"
            if 7.0 <= g <= 13.0
            else "check the accelerometer's unit"
        )
        out.append(
            f"the specific force at rest is {size:.3g} m/s^2 ({g:.3g} g), not about 1 g: {hint}"
        )
    if size > 0.0 and abs(rest[2]) < REST_Z_SHARE * size:
        axis = "XYZ"[int(np.argmax(np.abs(rest)))]
        out.append(
            f"gravity at rest lies along the robot's {axis} axis (specific force "
            f"{rest[0]:.2f}, {rest[1]:.2f}, {rest[2]:.2f} m/s^2), not Z: the sensor mounting "
            "may be wrong (give --mount)"
        )
    lo, hi = float(np.min(motor)), float(np.max(motor))
    if lo < MOTOR_COMMAND_RANGE[0] - 1e-9 or hi > MOTOR_COMMAND_RANGE[1] + 1e-9:
        out.append(
            f"the motor command u_m spans {lo:g} to {hi:g}, outside "
            f"[{MOTOR_COMMAND_RANGE[0]:g}, {MOTOR_COMMAND_RANGE[1]:g}] (a fraction of the "
            "no-load speed; percent?)"
        )
    return out


def finalize(
    raw: RawSamples,
    *,
    source: str,
    t0_stamp_s: float | None = None,
    dt: float | None = None,
    mount: Mount | None = None,
    motor_on_s: float | None = None,
    motor_off_s: float | None = None,
    limits: CheckLimits = DEFAULT_LIMITS,
    warnings: list[str] | None = None,
    meta: dict[str, Any] | None = None,
) -> ImuTrace:
    """Check ``raw``, resample if needed, apply the mounting and build the trace.

    Args:
        raw: parsed samples (SI, sensor frame).
        source: description for ``ImuTrace.source`` (usually the file name).
        t0_stamp_s: absolute stamp of the first sample, s (default: ``raw.t[0]``).
        dt: target sample interval, s (None: the median interval).
        mount: sensor mounting (None: sensor axes are robot axes).
        motor_on_s, motor_off_s: motor start/stop, s from the first sample; used when
            the recording has no motor command (given times win over a recorded one).
        limits: check limits.
        warnings: warnings from the reader itself, kept first.
        meta: extra metadata for ``ImuTrace.meta``.

    Raises :class:`ReadError` (one line) on any failed check.
    """
    check_values(raw)
    out_warnings = list(warnings or [])
    out_warnings += clipping_warnings(raw, limits)
    res = resample_uniform(raw, dt=dt, limits=limits)
    out_warnings += list(res.warnings)
    m = mount or Mount()
    r = apply_mount(m, res.raw)
    motor_inferred = False
    if motor_on_s is not None or motor_off_s is not None:
        motor = motor_from_times(r.t, motor_on_s, motor_off_s)
        if r.motor is not None and not np.array_equal(motor, r.motor):
            out_warnings.append("the given motor on/off times override the recorded command")
    elif r.motor is not None:
        motor = r.motor
    else:
        estimate = infer_motor(r.t, r.accel, r.gyro)
        motor = estimate.motor
        motor_inferred = True
        out_warnings.append(estimate.warning)
    out_warnings += plausibility(r.accel, r.t, motor)
    full_meta = dict(meta or {})
    full_meta["warnings"] = out_warnings
    full_meta["mount"] = m.spec
    return ImuTrace(
        t=r.t,
        accel=r.accel,
        gyro=r.gyro,
        angles=r.angles,
        motor=motor,
        t0_stamp_s=float(raw.t[0]) if t0_stamp_s is None else float(t0_stamp_s),
        motor_inferred=motor_inferred,
        source=source,
        meta=full_meta,
    )
