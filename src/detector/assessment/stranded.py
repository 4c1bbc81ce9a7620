"""Stranded now: the first time the robot is judged high-centred on a ridge, from the IMU
and the wheel channels, causally.

What stranding looks like (simulated trials, docs/risk.md "Stranded now"): the robot
rides up the ridge until its belly rests on it; its nose stays up (pitch about +9.5
degrees, seen as gravity on X'), the body stops rocking (the star-wheel lobes no longer
push it: the gyro's pitch rate is quiet) and the wheels spin at their free driving speed
with the free-running current (their load falls from 24 N to 3 N).  A robot that is
still climbing looks the same at the IMU, but its wheels are loaded: slower than free
running and drawing more current.

The rule, at each sample while the motor is on (windows end at the sample):

* the *flat-driving reference*: the running mean of the wheel speed and effort (over
  ``window_s``) of every past motor-on sample whose ``window_s`` window was level (|pitch| below
  ``flat_pitch_rad``) with the lobe rocking present (pitch-rate std above
  ``flat_rate_std``), after ``start_skip_s`` of driving: the free-running state of this
  trial's motors and sensors (removes the current sensor's offset and gain errors and the
  gearbox friction of the perturbed physics); ``free_speed`` and ``free_effort`` until
  the first such window;
* high-centred now when, over the last ``window_s``, the nose-up pitch (atan2 of the mean
  X' and Z' specific force) >= ``min_pitch_rad`` and the pitch-rate std <=
  ``max_rate_std``, and over the last ``drive_window_s`` the mean wheel speed >=
  ``min_speed_ratio`` x the reference speed and the mean effort <= reference +
  ``max_effort_rise``;
* *blocked* now (a higher ridge holds the bow against its face; measured at 60-70 mm):
  the nose-up pitch >= ``min_pitch_rad``, the wheel speed <= ``blocked_max_speed_ratio``
  x the reference and the effort >= reference + ``blocked_min_effort_rise``: loaded
  wheels under a nose that stays up;
* stranded now: the first sample at which high-centred has held for ``hold_s`` or
  blocked for ``blocked_hold_s`` (a climbing robot is loaded too, but it moves on and its
  nose comes down within a few seconds).

Frames and units as in :mod:`detector.assessment.risk` (sensor frame, SI; gyro Y' > 0 nose-down).
Without wheel channels there is no output (the IMU cannot tell a stuck robot from a
slowly climbing one).  The thresholds and their provenance are the detector profile's
``stranded`` section, fitted by ``experiments/train_risk_wheels.py``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from detector.estimation.model import FloatArray
from detector.trace import MOTOR_ON_LEVEL, ImuTrace


@dataclass(frozen=True, kw_only=True)
class StrandedParams:
    """Thresholds and windows of the stranded-now rule (module docstring)."""

    window_s: float = 1.0  # s, window of the pitch and its rate std [design: > 1 lobe period]
    # s, window of the wheel speed and effort means: the lobes catch the ridge now and then
    # (about one lobe period in two) [design]
    drive_window_s: float = 2.0
    # rad/s and N m, the flat-driving reference before one exists (a short run-up meets the
    # ridge before the reference windows are full): the free-running wheel speed and effort
    # of the nominal motor [cal: median over the training trials' flat driving, docs/risk.md]
    free_speed: float = 1.05
    free_effort: float = 0.44
    start_skip_s: float = 1.0  # s, drive start transient left out of the reference [design]
    flat_pitch_rad: float = math.radians(4.0)  # rad, |pitch| of a level window [design]
    flat_rate_std: float = 0.2  # rad/s, pitch-rate std of lobe rocking on flat [design]
    min_pitch_rad: float = math.radians(6.0)  # rad, nose-up pitch of a high-centred robot
    max_rate_std: float = 0.08  # rad/s, pitch-rate std of a still body
    min_speed_ratio: float = 0.97  # 1, wheel speed over the flat-driving reference
    max_effort_rise: float = 0.05  # N m, effort above the flat-driving reference
    hold_s: float = 1.0  # s, how long the condition must hold
    blocked_max_speed_ratio: float = 0.9  # 1, wheel speed of a blocked robot, at most
    blocked_min_effort_rise: float = 0.1  # N m, effort rise of a blocked robot, at least
    blocked_hold_s: float = 4.0  # s, how long the blocked condition must hold
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in (
            "window_s",
            "drive_window_s",
            "flat_rate_std",
            "max_rate_std",
            "min_speed_ratio",
            "free_speed",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"StrandedParams.{name} must be finite and > 0, got {value}")
        for name in ("start_skip_s", "flat_pitch_rad", "hold_s", "blocked_hold_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"StrandedParams.{name} must be finite and >= 0, got {value}")
        for name in (
            "min_pitch_rad",
            "max_effort_rise",
            "free_effort",
            "blocked_max_speed_ratio",
            "blocked_min_effort_rise",
        ):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"StrandedParams.{name} must be finite")

    def to_dict(self) -> dict[str, Any]:
        """JSON form (the profile's ``stranded`` section)."""
        return asdict(self)


@dataclass(frozen=True, kw_only=True)
class StrandedStats:
    """The rule's window statistics at one sample (NaN while undefined).

    Attributes:
        pitch_rad: nose-up pitch over the window, rad.
        rate_std: pitch-rate std over the window, rad/s.
        speed_ratio: mean wheel speed over the flat-driving reference, 1.
        effort_rise: mean effort minus the flat-driving reference, N m.
    """

    pitch_rad: float
    rate_std: float
    speed_ratio: float
    effort_rise: float


def blocked(s: StrandedStats, p: StrandedParams) -> bool:
    """Whether ``s`` meets the blocked conditions of ``p`` (NaN: no)."""
    return bool(
        s.pitch_rad >= p.min_pitch_rad
        and s.speed_ratio <= p.blocked_max_speed_ratio
        and s.effort_rise >= p.blocked_min_effort_rise
    )


def high_centred(s: StrandedStats, p: StrandedParams) -> bool:
    """Whether the window statistics ``s`` meet every condition of ``p`` (NaN: no)."""
    return bool(
        s.pitch_rad >= p.min_pitch_rad
        and s.rate_std <= p.max_rate_std
        and s.speed_ratio >= p.min_speed_ratio
        and s.effort_rise <= p.max_effort_rise
    )


class OnlineStranded:
    """Streaming stranded-now rule: one :meth:`push` per sample; :attr:`t_stranded_s`
    is the first time the rule fired (None before).  :meth:`reset` per run."""

    def __init__(self, dt: float, params: StrandedParams | None = None) -> None:
        """dt: sample interval, s; params: the rule."""
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"OnlineStranded: dt must be finite and > 0 s, got {dt}")
        self.params = params if params is not None else StrandedParams()
        self.dt = dt
        self._n = max(2, round(self.params.window_s / dt))
        self._n_drive = max(self._n, round(self.params.drive_window_s / dt))
        self._n_hold = max(1, round(self.params.hold_s / dt))
        self._n_skip = round(self.params.start_skip_s / dt)
        self._n_blocked = max(1, round(self.params.blocked_hold_s / dt))
        self.reset()

    def reset(self) -> None:
        """Forget everything (a new run)."""
        self._buf: deque[tuple[float, float, float, float, float]] = deque(maxlen=self._n_drive)
        self._n_on = 0
        self._ref_sum = np.zeros(2)  # sums of speed and effort over flat windows
        self._ref_n = 0
        self._held = 0
        self._held_blocked = 0
        self.t_stranded_s: float | None = None
        self.stats: StrandedStats | None = None

    def push(
        self,
        t: float,
        accel: FloatArray,
        gyro: FloatArray,
        u_m: float,
        *,
        wheels: tuple[float, float, float, float] | None = None,
    ) -> float | None:
        """Add one sample (accel m/s^2, gyro rad/s, sensor frame; ``wheels`` =
        ``(speed_left, speed_right, effort_left, effort_right)``, rad/s and N m, or None).

        Returns the stranded-now time (s, this sample's time) when the rule fires first at
        this sample, else None.
        """
        if wheels is None or u_m <= MOTOR_ON_LEVEL:
            self._n_on = 0
            self._buf.clear()
            self._held = 0
            self._held_blocked = 0
            self.stats = None
            return None
        self._n_on += 1
        speed = 0.5 * (float(wheels[0]) + float(wheels[1]))
        effort = 0.5 * (float(wheels[2]) + float(wheels[3]))
        self._buf.append((float(accel[0]), float(accel[2]), float(gyro[1]), speed, effort))
        if len(self._buf) < self._n:
            self.stats = None
            return None
        wd = np.array(self._buf)
        w = wd[-self._n :]
        pitch = math.atan2(float(w[:, 0].mean()), float(w[:, 1].mean()))
        rate_std = float(w[:, 2].std())
        flat_speed, flat_effort = float(w[:, 3].mean()), float(w[:, 4].mean())
        mean_speed, mean_effort = float(wd[:, 3].mean()), float(wd[:, 4].mean())
        p = self.params
        if (
            self._n_on > self._n_skip + self._n
            and abs(pitch) < p.flat_pitch_rad
            and rate_std > p.flat_rate_std
        ):
            self._ref_sum += (flat_speed, flat_effort)
            self._ref_n += 1
        if self._ref_n == 0:
            ref_speed, ref_effort = p.free_speed, p.free_effort
        else:
            ref_speed, ref_effort = (float(v) for v in self._ref_sum / self._ref_n)
        self.stats = StrandedStats(
            pitch_rad=pitch,
            rate_std=rate_std,
            speed_ratio=mean_speed / ref_speed if ref_speed > 0.0 else math.nan,
            effort_rise=mean_effort - ref_effort,
        )
        self._held = self._held + 1 if high_centred(self.stats, p) else 0
        self._held_blocked = self._held_blocked + 1 if blocked(self.stats, p) else 0
        fires = self._held >= self._n_hold or self._held_blocked >= self._n_blocked
        if self.t_stranded_s is None and fires:
            self.t_stranded_s = float(t)
            return self.t_stranded_s
        return None


def stranded_for_trace(trace: ImuTrace, params: StrandedParams | None = None) -> float | None:
    """The stranded-now time of a whole trace (s), or None (never, or no wheel channels /
    motor command): :class:`OnlineStranded` fed the trace sample by sample."""
    if trace.wheels is None or trace.motor is None or trace.n < 2:
        return None
    rule = OnlineStranded(trace.dt, params)
    for k in range(trace.n):
        fired = rule.push(
            float(trace.t[k]),
            trace.accel[k],
            trace.gyro[k],
            float(trace.motor[k]),
            wheels=trace.wheels.sample(k),
        )
        if fired is not None:
            return fired
    return None


def stranded_statistics(trace: ImuTrace, params: StrandedParams | None = None) -> FloatArray:
    """The rule's window statistics at every sample, shape (N, 4): pitch (rad), rate std
    (rad/s), speed ratio (1), effort rise (N m); NaN where undefined (fitting helper)."""
    out = np.full((trace.n, 4), np.nan)
    if trace.wheels is None or trace.motor is None:
        return out
    rule = OnlineStranded(trace.dt, params)
    for k in range(trace.n):
        rule.push(
            float(trace.t[k]),
            trace.accel[k],
            trace.gyro[k],
            float(trace.motor[k]),
            wheels=trace.wheels.sample(k),
        )
        s = rule.stats
        if s is not None:
            out[k] = (s.pitch_rad, s.rate_std, s.speed_ratio, s.effort_rise)
    return out


def first_fire(t: FloatArray, stats: FloatArray, params: StrandedParams, dt: float) -> float | None:
    """The stranded-now time from precomputed :func:`stranded_statistics` (same rule as
    :class:`OnlineStranded` with the same windows), s, or None."""
    p = params
    with np.errstate(invalid="ignore"):
        ok = (
            (stats[:, 0] >= p.min_pitch_rad)
            & (stats[:, 1] <= p.max_rate_std)
            & (stats[:, 2] >= p.min_speed_ratio)
            & (stats[:, 3] <= p.max_effort_rise)
        )
        blk = (
            (stats[:, 0] >= p.min_pitch_rad)
            & (stats[:, 2] <= p.blocked_max_speed_ratio)
            & (stats[:, 3] >= p.blocked_min_effort_rise)
        )
    idx = np.arange(ok.size)
    fired = np.zeros(ok.size, dtype=bool)
    for cond, hold in ((ok, p.hold_s), (blk, p.blocked_hold_s)):
        last_false = np.maximum.accumulate(np.where(cond, -1, idx))
        fired |= idx - last_false >= max(1, round(hold / dt))
    k = np.flatnonzero(fired)
    return float(t[k[0]]) if k.size else None
