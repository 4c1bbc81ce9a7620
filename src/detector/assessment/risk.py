"""Stranding risk of a detected collision, from the first second of IMU data after it.

After each online collision detection the estimator computes a few physically meaningful
features of the IMU signals around the contact time ``t_c`` (the detection's estimate plus
a calibrated ``contact_offset_s`` that removes the detector's timing bias; all
from the sensor-frame specific force and the gyro's pitch rate, nothing from a simulator)
and turns them into ``p_stranded`` with a logistic model (a Platt-calibrated linear score):
``p = 1 / (1 + exp(-(a * z + b)))`` with ``z = w . (f - mean) / scale + w0``.

The estimate is made at ``t_c + horizon_s`` (at most 1.0 s after the detection's estimated
collision time), or at the detection's decision time when that is later, using only
samples up to ``t_c + horizon_s``: it is
causal (a truncation test checks it) and the offline helper gives identical numbers.

Features (frames and signs as in docs/detector.md: X' forward, Z' up, gyro Y' > 0 is
nose-down; a nose-up pitch of phi reads +g sin(phi) on X'). The *impact* is the sharpest
nose-up pitch rate (minimum of gyro Y') near t_c: the ridge lifting the bow; windows marked
(a) are anchored on it, so a contact-time error of the detector moves them less.

* ``pitch_up_late``: nose-up angle from the gravity direction in the accelerometer,
  atan2(mean f_x, mean f_z) over the last ``late_window_s`` before the evaluation, rad:
  how far the bow has ridden up the ridge.
* ``pitch_up``: the same over the last ``pitch_window_s``, rad.
* ``pitch_rise``: ``pitch_up_late`` minus the same angle averaged over the pre-contact
  window [t_c - pre_s, t_c - impact_lead_s), rad: insensitive to the IMU's mounting tilt
  and the robot's trim.
* ``impact_rate``: the impact's nose-up pitch rate (negated gyro Y' minimum), rad/s.
* ``lift`` (a): nose-up pitch gained in the ``lift_window_s`` before the impact (gyro
  integrated), rad: how far the ridge lifted the bow.
* ``rebound_rate`` (a): largest nose-down pitch rate in ``rebound_window_s`` after the
  impact, rad/s: the lobe oscillation resuming as the wheels climb (a high ridge holds
  the nose up and damps it).
* ``rebound_pitch`` (a): pitch change from the impact to the evaluation (gyro
  integrated, last ``end_average_s``), rad (> 0: the nose came down again).
* ``heave_std`` (a): standard deviation of the Z' specific force from the impact on, m/s^2.
* ``lobe_ratio``: pitch-rate standard deviation from the impact on over the one before
  ``t_c - impact_lead_s`` (within ``pre_s``), 1: the change of the lobe oscillation.

The model (coefficients, scaling, feature choice, horizon) and its provenance live in the
detector profile's ``risk`` section (``detector.profiles``); ``experiments/train_risk.py``
fits it on simulated trials (docs/risk.md).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from detector.decision import Detection
from detector.estimation.model import FloatArray
from detector.trace import ImuTrace

FEATURE_NAMES = (
    "pitch_up_late",
    "pitch_up",
    "pitch_rise",
    "impact_rate",
    "lift",
    "rebound_rate",
    "rebound_pitch",
    "heave_std",
    "lobe_ratio",
)
FEATURE_UNITS = ("rad", "rad", "rad", "rad/s", "rad", "rad/s", "rad", "m/s^2", "1")
#: Features of the wheel channels (:class:`detector.wheels.WheelChannels`), both wheels
#: averaged; see :func:`wheel_risk_features`.
WHEEL_FEATURE_NAMES = (
    "effort_mean",
    "effort_rise",
    "effort_late",
    "speed_mean",
    "speed_ratio",
    "speed_late_ratio",
)
WHEEL_FEATURE_UNITS = ("N m", "N m", "N m", "rad/s", "1", "1")
#: Every feature a model may use: the IMU's, then the wheels'.
ALL_FEATURE_NAMES = FEATURE_NAMES + WHEEL_FEATURE_NAMES
_SPEED_FLOOR = 1e-3  # rad/s, floor of the pre-contact wheel speed in the speed ratios

_TIME_TOL_S = 1e-9  # s, float tolerance when comparing sample times to window limits
_STD_FLOOR = 1e-9  # rad/s, floor of the pre-contact pitch-rate std in lobe_ratio


@dataclass(frozen=True, kw_only=True)
class RiskFeatureParams:
    """Windows of the risk features, relative to the estimated contact time t_c (s).

    Defaults: [design] from the simulated trials' time course (docs/risk.md): the bow is
    lifted within ~0.3 s of contact, the first lobe rebound comes 0.3-0.7 s after it, and
    the lobe period is ~0.9 s (8 lobes at ~8 rpm under load).
    """

    horizon_s: float = 0.8  # s, evaluation time after t_c; [cal] chosen by train_risk
    # s, added to the detection's t_collision_s to give the contact time t_c the windows are
    # anchored on: corrects a detector's timing bias [cal: median of true minus detected
    # contact time on the training trials, experiments/train_risk.py]
    contact_offset_s: float = 0.0
    pre_s: float = 2.0  # s, data before t_c used (pre-contact lobe oscillation) [design]
    impact_lead_s: float = 0.25  # s, impact search starts this long before t_c [design]
    impact_search_s: float = 0.5  # s, impact search ends this long after t_c [design]
    lift_window_s: float = 0.5  # s, window before the impact for ``lift`` [design]
    rebound_window_s: tuple[float, float] = (0.1, 0.5)  # s after the impact [design]
    late_window_s: float = 0.4  # s, window of pitch_up_late, ending at the evaluation [design]
    pitch_window_s: float = 0.8  # s, window of pitch_up, ending at the evaluation [design]
    end_average_s: float = 0.15  # s, average of the integrated pitch at the end [design]

    #: the task's bound: the estimate is made no later than 1.0 s after t_c (docs/risk.md)
    max_horizon_s: float = 1.0  # s [task]

    def __post_init__(self) -> None:
        if not (
            0.0 < self.horizon_s and self.horizon_s + self.contact_offset_s <= self.max_horizon_s
        ):
            raise ValueError(
                "RiskFeatureParams.horizon_s must be > 0 and horizon_s + contact_offset_s <= "
                f"{self.max_horizon_s} s (the estimate is due at most 1 s after the detection's "
                f"collision time), got {self.horizon_s} + {self.contact_offset_s}"
            )
        for name in ("pre_s", "impact_lead_s", "impact_search_s", "lift_window_s"):
            if getattr(self, name) < 0.0:
                value = getattr(self, name)
                raise ValueError(f"RiskFeatureParams.{name} must be >= 0, got {value}")
        r0, r1 = self.rebound_window_s
        if not 0.0 <= r0 < r1:
            raise ValueError("RiskFeatureParams.rebound_window_s must satisfy 0 <= start < end")
        if self.end_average_s <= 0.0:
            raise ValueError("RiskFeatureParams.end_average_s must be > 0")
        if self.impact_lead_s >= self.pre_s:
            raise ValueError("RiskFeatureParams.impact_lead_s must be < pre_s")
        for name in ("late_window_s", "pitch_window_s"):
            if not (0.0 < getattr(self, name) <= self.horizon_s + self.pre_s):
                raise ValueError(f"RiskFeatureParams.{name} must be in (0, pre_s + horizon_s]")

    def anchors(self, t_collision_s: float) -> tuple[float, float]:
        """(t_c, t_end), s: the contact time the windows are anchored on
        (``t_collision_s + contact_offset_s``) and the evaluation time ``t_c + horizon_s``,
        for a detection's estimated contact time ``t_collision_s``, s."""
        tc = float(t_collision_s) + self.contact_offset_s
        return tc, tc + self.horizon_s


@dataclass(frozen=True, kw_only=True)
class RiskModel:
    """Logistic stranding model over a subset of :data:`ALL_FEATURE_NAMES`.

    A model that uses a wheel feature (:attr:`uses_wheels`) needs the wheel channels;
    :func:`select_model` picks the IMU-only fallback for a recording without them.

    ``p = sigmoid(platt_a * (intercept + sum_i coef_i (f_i - mean_i) / scale_i) + platt_b)``.

    Attributes:
        features: the feature windows (and the horizon).
        names: the features used, in order (a subset of FEATURE_NAMES).
        mean, scale: standardisation of each used feature (its units).
        coef: logistic weights on the standardised features, 1.
        intercept: logistic intercept, 1.
        platt_a, platt_b: Platt recalibration of the logit (fitted on validation trials), 1.
        provenance: how the model was obtained (seeds, heights, scores, date; free-form).
    """

    features: RiskFeatureParams = field(default_factory=RiskFeatureParams)
    names: tuple[str, ...]
    mean: tuple[float, ...]
    scale: tuple[float, ...]
    coef: tuple[float, ...]
    intercept: float
    platt_a: float = 1.0
    platt_b: float = 0.0
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        unknown = [n for n in self.names if n not in ALL_FEATURE_NAMES]
        if unknown:
            raise ValueError(f"RiskModel: unknown feature(s) {', '.join(unknown)}")
        k = len(self.names)
        if not (len(self.mean) == len(self.scale) == len(self.coef) == k):
            raise ValueError("RiskModel: names, mean, scale and coef must have the same length")
        if not all(math.isfinite(s) and s > 0.0 for s in self.scale):
            raise ValueError("RiskModel: every scale must be finite and > 0")
        values = (*self.mean, *self.coef, self.intercept, self.platt_a, self.platt_b)
        if not all(math.isfinite(v) for v in values):
            raise ValueError("RiskModel: coefficients must be finite")

    @property
    def horizon_s(self) -> float:
        """Evaluation time after the estimated contact, s."""
        return self.features.horizon_s

    @property
    def uses_wheels(self) -> bool:
        """True when a feature of the wheel channels is used."""
        return any(n in WHEEL_FEATURE_NAMES for n in self.names)

    def logit(self, values: FloatArray) -> float:
        """Calibrated log-odds of stranding for a full feature vector (FEATURE_NAMES order,
        optionally followed by WHEEL_FEATURE_NAMES: missing wheel features are NaN)."""
        v = np.asarray(values, dtype=float)
        if v.size < len(ALL_FEATURE_NAMES):
            v = np.concatenate((v, np.full(len(ALL_FEATURE_NAMES) - v.size, np.nan)))
        idx = [ALL_FEATURE_NAMES.index(n) for n in self.names]
        z = self.intercept + float(
            np.dot(self.coef, (v[idx] - np.array(self.mean)) / np.array(self.scale))
        )
        return self.platt_a * z + self.platt_b

    def probability(self, values: FloatArray) -> float:
        """p_stranded in [0, 1] for a full feature vector (as :meth:`logit`)."""
        z = self.logit(values)
        if not math.isfinite(z):
            return 0.5  # undefined features (e.g. NaN): no information
        return _sigmoid(z)

    def to_dict(self) -> dict[str, Any]:
        """JSON form (the profile's ``risk`` section)."""
        d = asdict(self)
        d["names"] = list(self.names)
        for key in ("mean", "scale", "coef"):
            d[key] = list(getattr(self, key))
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RiskModel:
        """From the JSON form; raises ValueError (one line) on unknown or missing fields."""
        data = dict(data)
        known = {f for f in cls.__dataclass_fields__}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"profile risk: unknown field(s) {', '.join(unknown)}")
        feat = data.pop("features", {})
        fknown = set(RiskFeatureParams.__dataclass_fields__)
        funknown = sorted(set(feat) - fknown)
        if funknown:
            raise ValueError(f"profile risk.features: unknown field(s) {', '.join(funknown)}")
        try:
            return cls(
                features=RiskFeatureParams(
                    **{k: tuple(v) if isinstance(v, list) else v for k, v in feat.items()}
                ),
                names=tuple(data.pop("names")),
                mean=tuple(float(x) for x in data.pop("mean")),
                scale=tuple(float(x) for x in data.pop("scale")),
                coef=tuple(float(x) for x in data.pop("coef")),
                intercept=float(data.pop("intercept")),
                **data,
            )
        except KeyError as exc:
            raise ValueError(f"profile risk: missing field {exc.args[0]}") from None


@dataclass(frozen=True, kw_only=True)
class RiskEstimate:
    """The stranding risk of one detected collision.

    Attributes:
        t_collision_s: the detection's estimated contact time, s from the trace start.
        t_risk_s: time at which the estimate was made, s (a sample time; the first sample
            at or after max(t_collision_s + contact_offset_s + horizon_s, the detection's
            decision)).
        p_stranded: probability that this collision strands the robot, in [0, 1].
        features: the feature values (FEATURE_NAMES, then WHEEL_FEATURE_NAMES for a model
            that uses the wheel channels; SI units).
        uses_wheels: the estimate came from a model with wheel features.
    """

    t_collision_s: float
    t_risk_s: float
    p_stranded: float
    features: dict[str, float]
    uses_wheels: bool = False


def select_model(
    imu_model: RiskModel | None, wheel_model: RiskModel | None, has_wheels: bool
) -> RiskModel | None:
    """The model to use: ``wheel_model`` when the recording has wheel channels and it
    exists, else the IMU-only ``imu_model`` (which may be None: no risk estimate)."""
    if has_wheels and wheel_model is not None:
        return wheel_model
    return imu_model


def _sigmoid(z: float) -> float:
    if z >= 0.0:
        return 1.0 / (1.0 + math.exp(-z))
    e = math.exp(z)
    return e / (1.0 + e)


def risk_features(
    t: FloatArray,
    accel: FloatArray,
    gyro: FloatArray,
    t_collision_s: float,
    params: RiskFeatureParams,
) -> FloatArray:
    """The risk features (FEATURE_NAMES order, SI units) for a contact at ``t_collision_s``.

    Uses only the samples with ``t_c - pre_s <= t <= t_c + horizon_s``, where ``t_c =
    t_collision_s + contact_offset_s`` (so it may be given more). NaN for a feature whose
    window holds no sample.

    Args:
        t: sample times, s, shape (N,), increasing.
        accel: specific force in the sensor frame (X', Y', Z'), m/s^2, shape (N, 3).
        gyro: angular rate in the sensor frame, rad/s, shape (N, 3); column 1 = pitch rate.
        t_collision_s: the detection's estimated contact time, s.
        params: the windows.
    """
    p = params
    tc, t_end = p.anchors(t_collision_s)
    t = np.asarray(t, dtype=float)
    sel = (t >= tc - p.pre_s - _TIME_TOL_S) & (t <= t_end + _TIME_TOL_S)
    tt = t[sel]
    fx = np.asarray(accel, dtype=float)[sel, 0]
    fz = np.asarray(accel, dtype=float)[sel, 2]
    gy = np.asarray(gyro, dtype=float)[sel, 1]

    def window(a: float) -> np.ndarray:
        return tt >= a - _TIME_TOL_S

    out = np.full(len(FEATURE_NAMES), np.nan)
    if tt.size < 2:
        return out
    dt = float(np.median(np.diff(tt)))
    theta = np.cumsum(gy) * dt  # pitch relative to the window start, rad (nose-down > 0)
    late = window(t_end - p.late_window_s)
    pitch = window(t_end - p.pitch_window_s)
    before = tt < tc - p.impact_lead_s - _TIME_TOL_S
    if late.any():
        out[0] = math.atan2(float(fx[late].mean()), float(fz[late].mean()))  # nose-up, rad
        if before.any():
            out[2] = out[0] - math.atan2(float(fx[before].mean()), float(fz[before].mean()))
    if pitch.any():
        out[1] = math.atan2(float(fx[pitch].mean()), float(fz[pitch].mean()))
    search = np.flatnonzero(window(tc - p.impact_lead_s) & (tt <= tc + p.impact_search_s))
    if search.size == 0:
        return out
    ia = int(search[np.argmin(gy[search])])  # the impact: sharpest nose-up rate
    ta = float(tt[ia])
    out[3] = -float(gy[ia])
    before_impact = window(ta - p.lift_window_s) & (tt <= ta + _TIME_TOL_S)
    out[4] = float(theta[before_impact].max() - theta[ia])
    rebound = window(ta + p.rebound_window_s[0]) & (tt <= ta + p.rebound_window_s[1])
    if rebound.any():
        out[5] = float(gy[rebound].max())
    end = window(t_end - p.end_average_s)
    out[6] = float(theta[end].mean() - theta[ia])
    after = tt >= ta - _TIME_TOL_S
    out[7] = float(fz[after].std())
    if np.count_nonzero(before) >= 2:
        out[8] = float(gy[after].std()) / max(float(gy[before].std()), _STD_FLOOR)
    return out


def wheel_risk_features(
    t: FloatArray,
    speed: FloatArray,
    effort: FloatArray,
    t_collision_s: float,
    params: RiskFeatureParams,
) -> FloatArray:
    """The wheel features (WHEEL_FEATURE_NAMES order, SI units) for a contact at
    ``t_collision_s``; the windows of :func:`risk_features` (``t_c = t_collision_s +
    contact_offset_s``, evaluation at ``t_end = t_c + horizon_s``, samples up to it only).

    Both wheels are averaged (a ridge across the path loads both). Pre-contact window:
    [t_c - pre_s, t_c - impact_lead_s); contact window: (t_c, t_end]; late window: the
    last ``late_window_s`` before ``t_end``.

    * ``effort_mean``: mean effort (motor torque at the wheel from the current) over the
      contact window, N m: the ridge's resistance the motors push against;
    * ``effort_rise``: ``effort_mean`` minus the pre-contact mean, N m (immune to the
      current sensor's offset and to the bed's rolling resistance);
    * ``effort_late``: mean effort over the late window, N m (a high-centred robot's
      wheels lose their load: the effort falls);
    * ``speed_mean``: mean encoder speed over the contact window, rad/s;
    * ``speed_ratio``: ``speed_mean`` over the pre-contact mean speed, 1 (the motor slows
      under load; its speed-torque line);
    * ``speed_late_ratio``: the same over the late window, 1.

    NaN for a feature whose window holds no sample.

    Args:
        t: sample times, s, shape (N,), increasing.
        speed: wheel speeds (left, right), rad/s, shape (N, 2).
        effort: wheel efforts (left, right), N m, shape (N, 2).
        t_collision_s: the detection's estimated contact time, s.
        params: the windows.
    """
    p = params
    tc, t_end = p.anchors(t_collision_s)
    t = np.asarray(t, dtype=float)
    w = np.asarray(speed, dtype=float).mean(axis=1)
    e = np.asarray(effort, dtype=float).mean(axis=1)
    out = np.full(len(WHEEL_FEATURE_NAMES), np.nan)
    pre = (t >= tc - p.pre_s - _TIME_TOL_S) & (t < tc - p.impact_lead_s - _TIME_TOL_S)
    contact = (t > tc + _TIME_TOL_S) & (t <= t_end + _TIME_TOL_S)
    late = (t > t_end - p.late_window_s + _TIME_TOL_S) & (t <= t_end + _TIME_TOL_S)
    if contact.any():
        out[0] = float(e[contact].mean())
        out[3] = float(w[contact].mean())
    if late.any():
        out[2] = float(e[late].mean())
    if pre.any():
        w_pre = max(float(w[pre].mean()), _SPEED_FLOOR)
        out[1] = out[0] - float(e[pre].mean())
        out[4] = out[3] / w_pre
        if late.any():
            out[5] = float(w[late].mean()) / w_pre
    return out


def _estimate(
    model: RiskModel,
    t: FloatArray,
    accel: FloatArray,
    gyro: FloatArray,
    tc: float,
    t_risk: float,
    wheels: tuple[FloatArray, FloatArray] | None = None,
) -> RiskEstimate:
    """The estimate of ``model`` (``wheels``: speed and effort arrays (N, 2), or None)."""
    values = risk_features(t, accel, gyro, tc, model.features)
    names: tuple[str, ...] = FEATURE_NAMES
    if model.uses_wheels:
        if wheels is None:
            extra = np.full(len(WHEEL_FEATURE_NAMES), np.nan)
        else:
            extra = wheel_risk_features(t, wheels[0], wheels[1], tc, model.features)
        values = np.concatenate((values, extra))
        names = ALL_FEATURE_NAMES
    return RiskEstimate(
        t_collision_s=tc,
        t_risk_s=t_risk,
        p_stranded=model.probability(values),
        features={n: float(v) for n, v in zip(names, values, strict=True)},
        uses_wheels=model.uses_wheels,
    )


def _due(model: RiskModel, det: Detection) -> float:
    """Earliest time at which the estimate for ``det`` can be made, s."""
    f = model.features
    return max(det.t_collision_s + f.contact_offset_s + f.horizon_s, det.t_decision_s)


class OnlineRisk:
    """Streaming stranding-risk estimator, fed the same samples as an online detector.

    ``push(t, accel, gyro, u_m, detections)`` with the detections the detector returned at
    this sample; returns the estimates made at this sample (for detections whose
    ``t_collision_s + horizon_s`` has now passed). ``latest`` holds the newest estimate.
    The sample buffer covers ``pre_s + horizon_s + buffer_s``; a detection decided later
    than that after its contact gets an estimate from the samples still held (fewer
    pre-contact samples than offline).
    """

    def __init__(self, dt: float, model: RiskModel, *, buffer_s: float = 20.0) -> None:
        """dt: sample interval, s; model: the risk model; buffer_s: extra history kept, s."""
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"OnlineRisk: dt must be finite and > 0 s, got {dt}")
        self.model = model
        self.dt = dt
        f = model.features
        self._maxlen = max(2, math.ceil((f.pre_s + f.horizon_s + buffer_s) / dt) + 1)
        self.reset()

    def reset(self) -> None:
        """Forget all samples, pending detections and estimates (a new run)."""
        self._t: deque[float] = deque(maxlen=self._maxlen)
        self._a: deque[FloatArray] = deque(maxlen=self._maxlen)
        self._g: deque[FloatArray] = deque(maxlen=self._maxlen)
        self._w: deque[tuple[float, float, float, float]] = deque(maxlen=self._maxlen)
        self._pending: list[Detection] = []
        self.latest: RiskEstimate | None = None
        self.estimates: list[RiskEstimate] = []

    def push(
        self,
        t: float,
        accel: FloatArray,
        gyro: FloatArray,
        u_m: float,
        detections: Sequence[Detection] = (),
        *,
        wheels: tuple[float, float, float, float] | None = None,
    ) -> list[RiskEstimate]:
        """Add one sample and the detections decided at it; return the estimates made now.

        Args:
            t: sample time, s.
            accel: specific force (X', Y', Z'), m/s^2, shape (3,).
            gyro: angular rate (X', Y', Z'), rad/s, shape (3,).
            u_m: motor command, 1 (not used by the current features; kept so the call
                mirrors ``OnlineDetecting.push``).
            detections: detections returned by the detector for this sample.
            wheels: ``(speed_left, speed_right, effort_left, effort_right)`` (rad/s, N m)
                of this sample, or None without wheel channels (a wheel model's wheel
                features are then NaN: use :func:`select_model`).
        """
        del u_m
        self._t.append(float(t))
        self._a.append(np.asarray(accel, dtype=float).copy())
        self._g.append(np.asarray(gyro, dtype=float).copy())
        nan = math.nan
        self._w.append(tuple(float(x) for x in wheels) if wheels is not None else (nan,) * 4)
        self._pending.extend(detections)
        made: list[RiskEstimate] = []
        keep: list[Detection] = []
        for det in self._pending:
            if float(t) >= _due(self.model, det) - _TIME_TOL_S:
                made.append(self._make(det, float(t)))
            else:
                keep.append(det)
        self._pending = keep
        if made:
            self.latest = made[-1]
            self.estimates.extend(made)
        return made

    def _make(self, det: Detection, t_now: float) -> RiskEstimate:
        t = np.fromiter(self._t, dtype=float, count=len(self._t))
        wheels = None
        if self.model.uses_wheels:
            w = np.array(self._w, dtype=float)
            wheels = None if np.isnan(w).all() else (w[:, :2], w[:, 2:])
        return _estimate(
            self.model, t, np.array(self._a), np.array(self._g), det.t_collision_s, t_now, wheels
        )


def risk_for_trace(
    trace: ImuTrace, detections: Sequence[Detection], model: RiskModel
) -> tuple[RiskEstimate | None, ...]:
    """The risk estimate of every detection on a whole trace (same order as ``detections``).

    Identical to :class:`OnlineRisk` fed the trace sample by sample: each estimate uses
    the samples up to ``t_collision_s + horizon_s`` and is dated at the first sample at or
    after its due time; None for a detection whose due time is after the trace's end.
    """
    t = np.asarray(trace.t, dtype=float)
    w = trace.wheels
    wheels = None if w is None else (np.asarray(w.velocity), np.asarray(w.effort))
    out: list[RiskEstimate | None] = []
    for det in detections:
        due = _due(model, det)
        k = int(np.searchsorted(t, due - _TIME_TOL_S, side="left"))
        if k >= t.size:
            out.append(None)
            continue
        est = _estimate(model, t, trace.accel, trace.gyro, det.t_collision_s, float(t[k]), wheels)
        out.append(est)
    return tuple(out)
