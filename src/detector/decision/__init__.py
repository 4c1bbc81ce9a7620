"""The collision decision's types: the paper rule's parameters (:class:`DecisionParams`), a
detection and a detector's result, the detector protocols (with :func:`accepts_wheels`,
which tells whether a ``push`` takes the wheel channels), and the driver that feeds a
causal detector a trace sample by sample (:func:`run_online`).

Every method of :mod:`detector.pipeline` (the paper's rule, the baselines, the logistic
detector) returns these; times in s from the first sample.

The package holds the decision methods beside these types: the paper's rule
(:mod:`~detector.decision.paper_rule`, on the band powers of
:mod:`~detector.decision.band_power` and the filter configuration of
:mod:`~detector.decision.paper_filter`), the baselines (:mod:`~detector.decision.baselines`)
and the logistic detector (:mod:`~detector.decision.logistic`, on the window features of
:mod:`~detector.decision.features`).  The types live here, in ``detector.decision``
itself, so that pickled detections (the studies' detection caches) keep their class path.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from detector.estimation.ekf import Estimates
from detector.estimation.model import FloatArray
from detector.spectral.wavelets import get_wavelet
from detector.trace import ImuTrace


@dataclass(frozen=True, kw_only=True)
class DecisionParams:
    """Thresholds and windows of the paper's decision rule (tuned on synthetic data).

    The paper gives the bands; the thresholds and windows are not in it: defaults are
    tuned on ``src/detector/estimation/synthetic.py`` collision scenarios (see docs/detector.md) and
    are to be re-tuned on simulated trials, then evaluated on held-out seeds.
    """

    accel_band: tuple[float, float] = (2.0, 8.0)  # s, period band of a_x; paper 4.2
    beta_band: tuple[float, float] = (0.0, 1.0)  # s, period band of beta; paper 4.2
    accel_peak_db: float = -12.0  # dB re var(a_x), minimum peak height; tuned
    guard_s: float = 3.0  # s, no peak this close to a motor edge; tuned (8 s COI ~4 s)
    beta_window_s: float = 2.0  # s, length of the before/after windows; tuned
    beta_gap_s: float = 0.5  # s, gap between the peak and each window; tuned
    beta_drop_db: float = 6.0  # dB, minimum drop of mean beta power (before - after); tuned
    min_window_s: float = 1.0  # s, shortest usable before/after window after clipping
    smooth_s: float = 0.75  # s, moving average of a_x for timing: one lobe period (paper 2.2)
    onset_search_s: tuple[float, float] = (2.0, 0.5)  # s, search before/after the peak; tuned
    decel_lag_s: float = 0.32  # s, deepest deceleration minus contact time; tuned
    # timing feature: "deepest_deceleration" (minimum of the smoothed a_x, the default) or
    # "steepest_rise" (maximum slope of the smoothed a_x: the nose-up step that a soft
    # ridge's ride-up puts into a_x through gravity, docs/detector.md); tuned
    timing: str = "deepest_deceleration"
    min_separation_s: float = 3.0  # s, detections closer than this are merged
    online_window_s: float = 16.0  # s, sliding past window of the online detector
    online_delay_s: float = 3.0  # s, data needed after a peak before it is accepted
    online_every: int = 1  # samples between re-evaluations of the online rule
    # Lever A (docs/detector.md "The paper's rule: guard and per-event thresholds"): how
    # peaks near a motor edge are kept out.  "fixed": no peak within guard_s of an edge.
    # "coi": the accel band's power is averaged, at each time, over the band's scales whose
    # cone of influence (T&C sec. 3g: e-folding time coi_factor * s, times coi_margin) does
    # not reach the nearest motor edge, and a peak is accepted once at least the band's
    # shortest period is outside that cone (Paul: about 1 s after the edge for the 2 s
    # period, 4 s for the 8 s one): the motor edge is treated as a series edge.  guard_s
    # is then unused.
    guard: str = "fixed"
    coi_margin: float = 1.0  # 1, multiple of the e-folding time the "coi" guard keeps off
    # Lever B (the same section): peaks closer than edge_window_s to a motor edge are
    # decided with their own thresholds (edge_peak_db, edge_drop_db; None: the
    # free-driving ones); 0 s: one threshold pair everywhere
    edge_window_s: float = 0.0  # s
    edge_peak_db: float | None = None  # dB re var(a_x), peak threshold in the edge windows
    edge_drop_db: float | None = None  # dB, beta drop threshold in the edge windows

    def thresholds_at(self, edge_distance_s: float) -> tuple[float, float]:
        """(peak threshold dB, beta drop threshold dB) for a peak ``edge_distance_s`` (s)
        from the nearest motor edge: the edge-window pair (lever B) closer than
        ``edge_window_s``, else the free-driving pair."""
        if edge_distance_s < self.edge_window_s:
            peak = self.accel_peak_db if self.edge_peak_db is None else self.edge_peak_db
            drop = self.beta_drop_db if self.edge_drop_db is None else self.edge_drop_db
            return peak, drop
        return self.accel_peak_db, self.beta_drop_db

    @classmethod
    def for_wavelet(cls, wavelet: str) -> DecisionParams:
        """Defaults tuned per mother wavelet (tuning seeds 100-109, docs/detector.md).

        The Paul defaults are the class defaults; the real Mexican hat's power
        oscillates, so it needs a higher peak and a clearer drop; the Morlet's 2-8 s
        power is smoother and lower at the collision.
        """
        name = get_wavelet(wavelet).name
        overrides = _WAVELET_OVERRIDES.get(name, {})
        return cls(**overrides)

    def __post_init__(self) -> None:
        for name in ("guard_s", "beta_window_s", "beta_gap_s", "min_window_s"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"DecisionParams.{name} must be >= 0, got {getattr(self, name)}")
        if self.online_delay_s < self.beta_gap_s + self.min_window_s:
            raise ValueError(
                "DecisionParams.online_delay_s must cover beta_gap_s + min_window_s "
                f"({self.beta_gap_s + self.min_window_s} s), got {self.online_delay_s}"
            )
        if self.online_every < 1:
            raise ValueError(f"DecisionParams.online_every must be >= 1, got {self.online_every}")
        for name in ("accel_band", "beta_band"):
            lo, hi = getattr(self, name)
            if not (0.0 <= lo < hi):
                raise ValueError(f"DecisionParams.{name} must be 0 <= low < high s, got {lo}, {hi}")
        if not (self.smooth_s > 0.0 and self.online_window_s > 0.0 and self.min_separation_s >= 0):
            raise ValueError(
                "DecisionParams needs smooth_s > 0, online_window_s > 0, min_separation_s >= 0"
            )
        if self.guard not in GUARDS:
            raise ValueError(
                f"DecisionParams.guard must be one of {', '.join(GUARDS)}, got {self.guard!r}"
            )
        if not self.coi_margin > 0.0 or self.edge_window_s < 0.0:
            raise ValueError(
                "DecisionParams needs coi_margin > 0 and edge_window_s >= 0, "
                f"got {self.coi_margin}, {self.edge_window_s}"
            )
        if self.timing not in TIMING_FEATURES:
            raise ValueError(
                f"DecisionParams.timing must be one of {', '.join(TIMING_FEATURES)}, "
                f"got {self.timing!r}"
            )


TIMING_FEATURES = ("deepest_deceleration", "steepest_rise")
#: How the rule keeps peaks off the motor edges (DecisionParams.guard).
GUARDS = ("fixed", "coi")


_WAVELET_OVERRIDES: dict[str, dict[str, float]] = {
    "paul": {},
    "morlet": {"accel_peak_db": -16.0, "beta_drop_db": 4.0},  # dB; tuned
    "mexhat": {"accel_peak_db": -6.0, "beta_drop_db": 7.0},  # dB; tuned
}


#: The unit of each method's detection ``strength`` (what the number is), by the name of
#: its :data:`detector.pipeline.METHODS` entry.
STRENGTH_UNITS = {
    "paper": "dB (accel band-power peak re the series variance)",
    "paper-gyro": "dB (accel band-power peak re the series variance)",
    "beta-threshold": "1/s (mean collision parameter beta)",
    "accel-threshold": "m/s^2 (drop of the smoothed a_x)",
    "cusum": "1 (CUSUM statistic)",
    "logistic": "1 (probability)",
    "wheel-logistic": "1 (probability)",
    "clock": "s (the clock's delay)",
    "wheel-dob": "N m (smoothed wheel torque residual, both wheels)",
}


@dataclass(frozen=True, kw_only=True)
class Detection:
    """One detected collision.

    Attributes:
        t_collision_s: estimated collision (contact) time, s from the trace start.
        t_decision_s: time at which the detector had decided, s (>= t_collision_s
            for online detectors; the end of the trace for offline ones).
        strength: detector-specific score (the paper's rule: peak height, dB).
    """

    t_collision_s: float
    t_decision_s: float
    strength: float


@dataclass(frozen=True, kw_only=True)
class DetectionResult:
    """What every detector returns (see :func:`detector.pipeline.detect`).

    Attributes:
        method: one of :data:`detector.pipeline.METHODS`.
        wavelet: mother wavelet name used for the series ("paul", ...).
        mode: "offline" or "online".
        detections: detected collisions in time order.
        estimates: the EKF's estimates, or None when none were computed.
        series: named time series for plots and scoring, each shape (N,): at least
            "t" (s), "a_x_hat" (m/s^2), "beta_hat" (1/s), "accel_band_power" and
            "beta_band_power" (dB re the series variance); the paper's rule adds
            "accel_band_power_rule" (the accel power its peaks are found on: with the
            "coi" guard, from the scales outside the motor edges' cone of influence).
        warnings: non-fatal problems found on the way.
    """

    method: str
    wavelet: str
    mode: str
    detections: tuple[Detection, ...]
    estimates: Estimates | None
    series: dict[str, FloatArray] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()


@runtime_checkable
class OnlineDetecting(Protocol):
    """A causal detector fed one IMU sample at a time."""

    def push(self, t: float, accel: FloatArray, gyro: FloatArray, u_m: float) -> list[Detection]:
        """Add the sample at ``t`` (s; accel m/s^2 and gyro rad/s, sensor frame, (3,));
        return the detections decided at this sample."""
        ...


#: The keyword a ``push`` (an online detector's, a plug-in's, a risk estimator's) declares
#: to receive the wheel channels ``(speed_left, speed_right, effort_left, effort_right)``
#: (rad/s, rad/s, N m, N m; :meth:`detector.wheels.WheelChannels.sample`), or None.
WHEELS_KEYWORD = "wheels"
_ACCEPTING = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)


def accepts_wheels(push: Callable[..., Any]) -> bool:
    """True when ``push`` declares a ``wheels`` parameter (positional-or-keyword or
    keyword-only; a bare ``**kwargs`` does not count, so an :class:`OnlineDetecting` that
    predates the wheel channels keeps its four-argument call)."""
    try:
        parameters = inspect.signature(push).parameters
    except (TypeError, ValueError):  # no signature (a builtin or C callable): the old call
        return False
    p = parameters.get(WHEELS_KEYWORD)
    return p is not None and p.kind in _ACCEPTING


@runtime_checkable
class Detector(Protocol):
    """A collision detector with an offline and an online mode."""

    name: str

    def detect(self, trace: ImuTrace) -> DetectionResult:
        """Offline detection on a whole trace (``trace.motor`` must be set)."""
        ...

    def online(self, dt: float) -> OnlineDetecting:
        """A fresh causal detector for samples ``dt`` seconds apart."""
        ...


def edge_distance(u: FloatArray, dt: float) -> FloatArray:
    """Time (s) from each sample to the nearest motor edge (:func:`motor_edges`: the first
    sample after a change of the command ``u``), shape (N,); +inf without an edge."""
    u = np.asarray(u, dtype=float)
    idx = np.flatnonzero(np.diff(u) != 0.0) + 1
    n = np.arange(len(u))
    if idx.size == 0:
        return np.full(len(u), np.inf)
    # O(N log E): the nearest edge is the first at or after each sample or the one before
    # (a flickering command has thousands of edges; an N x E table needs gigabytes)
    after = np.searchsorted(idx, n)
    right = idx[np.minimum(after, idx.size - 1)]
    left = idx[np.maximum(after - 1, 0)]
    nearest = np.minimum(np.abs(n - right), np.abs(n - left))
    return dt * nearest.astype(float)


def motor_edges(t: FloatArray, u: FloatArray) -> FloatArray:
    """Times (s) where the motor command changes: the first sample after each change."""
    u = np.asarray(u, dtype=float)
    idx = np.flatnonzero(np.diff(u) != 0.0) + 1
    return np.asarray(t, dtype=float)[idx]


def run_online(detector: OnlineDetecting, trace: ImuTrace) -> tuple[Detection, ...]:
    """Feed ``trace`` sample by sample to ``detector``; all detections in order (a
    ``push`` that declares ``wheels``, :func:`accepts_wheels`, also gets each sample's
    wheel channels when the trace has them)."""
    if trace.motor is None:
        raise ValueError(
            "the trace has no motor command u_m: give the motor start/stop times "
            "(the readers can infer them)"
        )
    out: list[Detection] = []
    # a push that declares ``wheels`` gets the wheel channels (when recorded); every other
    # keeps its four-argument call
    wheels = trace.wheels if trace.wheels is not None and accepts_wheels(detector.push) else None
    for k in range(trace.n):
        args = (float(trace.t[k]), trace.accel[k], trace.gyro[k], float(trace.motor[k]))
        if wheels is None:
            out.extend(detector.push(*args))
        else:
            out.extend(detector.push(*args, wheels=wheels.sample(k)))  # type: ignore[call-arg]
    return tuple(out)
