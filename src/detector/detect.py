"""The paper's collision decision (its Table 3), offline and online.

Rule (reconstructed from the paper's section 4.2, see ``docs/detector.md``): a
collision is a peak of the scale-averaged wavelet power of the estimated forward
acceleration a_x over the 2-8 s period band, away from the motor's start and stop
(a guard window), confirmed by a drop of the scale-averaged power of the estimated
collision force beta over the 0-1 s band across the peak. Powers are expressed
relative to the series variance, in dB (T&C sec. 3e), before thresholding.

Offline (:func:`detect_offline`): on a whole trace; every detection's decision time
is the end of the trace (the rule used the whole series).

Online (:class:`OnlineDetector`): causal; it runs the EKF sample by sample, keeps a
sliding past window and re-applies the rule on it, accepting a peak only once
``online_delay_s`` of data exist after it; the decision time is the sample time at
which it was accepted.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from scipy.signal import find_peaks

from detector.ekf import EkfConfig, EkfState, Estimates, estimate, initial_state, step
from detector.model import IAX, IBETA, FloatArray, ModelParams, measurements_from_arrays
from detector.trace import ImuTrace
from detector.wavelets import (
    DJ,
    J_MAX,
    S0_IN_DT,
    CWTResult,
    band_in_coi,
    band_mask,
    cwt,
    get_wavelet,
    scale_average,
)

_DB_FLOOR = 1e-30  # power ratio floor before log10 (a constant series has zero power)


@dataclass(frozen=True, kw_only=True)
class DecisionParams:
    """Thresholds and windows of the paper's decision rule (tuned on synthetic data).

    The paper gives the bands; the thresholds and windows are not in it: defaults are
    tuned on ``tests/_synthetic.py`` collision scenarios (see docs/detector.md) and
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
    # Lever A (issue 20): how peaks near a motor edge are kept out.  "fixed": no peak within
    # guard_s of an edge.  "coi": the accel band's power is averaged, at each time, over the
    # band's scales whose cone of influence (T&C sec. 3g: e-folding time coi_factor * s,
    # times coi_margin) does not reach the nearest motor edge, and a peak is accepted once
    # at least the band's shortest period is outside that cone (Paul: about 1 s after the
    # edge for the 2 s period, 4 s for the 8 s one): the motor edge is treated as a series
    # edge.  guard_s is then unused.
    guard: str = "fixed"
    coi_margin: float = 1.0  # 1, multiple of the e-folding time the "coi" guard keeps off
    # Lever B (issue 20): peaks closer than edge_window_s to a motor edge are decided with
    # their own thresholds (edge_peak_db, edge_drop_db; None: the free-driving ones); 0 s:
    # one threshold pair everywhere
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


@dataclass(frozen=True, kw_only=True)
class BandPowers:
    """Scale-averaged wavelet powers of the estimates (T&C eq. 24), in dB.

    Attributes:
        accel_db: a_x power over the accel band, dB re var(a_x), shape (N,).
        beta_db: beta power over the beta band, dB re var(beta), shape (N,).
        accel_in_coi: the accel band's largest period is edge-affected, (N,).
        beta_in_coi: the beta band's largest period is edge-affected, (N,).
        accel_rule_db: with the "coi" guard, the accel band's power from the scales whose
            cone of influence does not reach a motor edge (:func:`scale_average_off_edges`),
            dB re var(a_x), (N,): what the rule's peaks are found on; None for the "fixed"
            guard (the rule uses ``accel_db``, the paper's band power, which is kept for
            the figures and Table 3 in both cases).
        accel_usable: with the "coi" guard, True where the accel band's shortest period
            is outside the cone of influence of every motor edge (a peak may be accepted
            there), (N,); None for the "fixed" guard.
    """

    accel_db: FloatArray
    beta_db: FloatArray
    accel_in_coi: np.ndarray
    beta_in_coi: np.ndarray
    accel_rule_db: FloatArray | None = None
    accel_usable: np.ndarray | None = None

    @property
    def rule_db(self) -> FloatArray:
        """The accel band power the rule thresholds, dB re var(a_x), shape (N,)."""
        return self.accel_db if self.accel_rule_db is None else self.accel_rule_db


def _scales_needed(p_max: float, dt: float, fourier_factor: float, n: int) -> int:
    """Smallest J on the paper's scale grid (wavelets.S0_IN_DT, DJ) whose largest period
    reaches p_max, at most wavelets.J_MAX."""
    s0 = S0_IN_DT * dt  # T&C sec. 3f; paper 4.1
    per_octave = 1.0 / DJ
    j = math.ceil(per_octave * math.log2(max(p_max / (fourier_factor * s0), 1.0)))
    j_fit = math.floor(per_octave * math.log2(n * dt / s0)) if n * dt > s0 else 0
    if j > j_fit:
        raise ValueError(
            f"series of {n} samples ({n * dt:g} s) is too short for the {p_max:g} s band: "
            f"it needs at least {fourier_factor * s0 * 2.0 ** (j * DJ):.2f} s"
        )
    return min(j, J_MAX)


def _relative_db(result: CWTResult, band: tuple[float, float]) -> FloatArray:
    """Scale-averaged power over ``band`` in dB relative to the series variance."""
    power = scale_average(result, band)  # T&C eq. 24
    variance = result.variance if result.variance > 0.0 else 1.0
    return 10.0 * np.log10(np.maximum(power / variance, _DB_FLOOR))


def edge_distance(u: FloatArray, dt: float) -> FloatArray:
    """Time (s) from each sample to the nearest motor edge (:func:`motor_edges`: the first
    sample after a change of the command ``u``), shape (N,); +inf without an edge."""
    u = np.asarray(u, dtype=float)
    idx = np.flatnonzero(np.diff(u) != 0.0) + 1
    n = np.arange(len(u))
    if idx.size == 0:
        return np.full(len(u), np.inf)
    return dt * np.min(np.abs(n[:, None] - idx[None, :]), axis=1).astype(float)


def scale_average_off_edges(
    result: CWTResult, band: tuple[float, float], distance_s: FloatArray, margin: float
) -> tuple[FloatArray, np.ndarray]:
    """Scale-averaged power over ``band`` (T&C eq. 24) from the scales whose cone of
    influence does not reach a motor edge, and where the band's shortest period is usable.

    At sample n the scales s_j of the band with ``margin * coi_factor * s_j <=
    distance_s[n]`` (the e-folding time of the wavelet at s_j, T&C Table 1) are kept; their
    sum is scaled by the band's total weight over the kept weight (sum of 1/s_j), so that
    away from every edge it equals :func:`detector.wavelets.scale_average`.  Returns the
    power (signal units^2; 0 where no scale is kept) and the usable mask, each shape (N,).
    """
    mask = band_mask(result, band)
    W = result.W[mask]
    power = np.square(W.real) + np.square(W.imag)
    scales = result.scales[mask]
    weights = 1.0 / scales
    keep = (margin * result.wavelet.coi_factor * scales)[:, None] <= np.asarray(distance_s)[None, :]
    kept_w = weights @ keep
    total = (weights[:, None] * power * keep).sum(axis=0)
    usable = kept_w > 0.0
    scale = np.where(usable, weights.sum() / np.where(usable, kept_w, 1.0), 0.0)
    return (result.dj * result.dt / result.wavelet.c_delta) * total * scale, usable


def band_powers(
    a_x_hat: FloatArray,
    beta_hat: FloatArray,
    dt: float,
    *,
    wavelet: str = "paul",
    decision: DecisionParams | None = None,
    u: FloatArray | None = None,
) -> BandPowers:
    """Scale-averaged powers of the estimated a_x (m/s^2) and beta (1/s), dB re variance.

    Scales as in the paper (:data:`detector.wavelets.S0_IN_DT`, ``DJ``), up to the largest
    band period.  With the "coi" guard (``decision.guard``) the accel band keeps, at each
    time, only the scales whose cone of influence does not reach a change of the motor
    command ``u`` (shape (N,), required then): :func:`scale_average_off_edges`.
    """
    d = decision if decision is not None else DecisionParams()
    mother = get_wavelet(wavelet)
    n = len(a_x_hat)
    j_a = _scales_needed(d.accel_band[1], dt, mother.fourier_factor, n)
    j_b = _scales_needed(d.beta_band[1], dt, mother.fourier_factor, n)
    ra = cwt(a_x_hat, dt, dj=DJ, J=j_a, wavelet=mother)
    rb = cwt(beta_hat, dt, dj=DJ, J=j_b, wavelet=mother)
    usable = rule_db = None
    if d.guard == "coi":
        if u is None:
            raise ValueError("the 'coi' guard needs the motor command u to find the edges")
        power, usable = scale_average_off_edges(
            ra, d.accel_band, edge_distance(u, dt), d.coi_margin
        )
        variance = ra.variance if ra.variance > 0.0 else 1.0
        rule_db = 10.0 * np.log10(np.maximum(power / variance, _DB_FLOOR))
    return BandPowers(
        accel_db=_relative_db(ra, d.accel_band),
        beta_db=_relative_db(rb, d.beta_band),
        accel_in_coi=band_in_coi(ra, d.accel_band),
        beta_in_coi=band_in_coi(rb, d.beta_band),
        accel_rule_db=rule_db,
        accel_usable=usable,
    )


def motor_edges(t: FloatArray, u: FloatArray) -> FloatArray:
    """Times (s) where the motor command changes: the first sample after each change."""
    u = np.asarray(u, dtype=float)
    idx = np.flatnonzero(np.diff(u) != 0.0) + 1
    return np.asarray(t, dtype=float)[idx]


@dataclass(frozen=True, kw_only=True)
class Candidate:
    """A confirmed peak of the accel band power (before timing refinement).

    Attributes:
        t_peak: time of the 2-8 s band peak, s.
        height_db: peak height, dB re var(a_x).
        drop_db: mean beta band power before minus after the peak, dB.
    """

    t_peak: float  # s
    height_db: float  # dB
    drop_db: float  # dB


def _window_mean(t: FloatArray, x: FloatArray, a: float, b: float, min_len: int) -> float | None:
    sel = (t >= a) & (t < b)
    if np.count_nonzero(sel) < min_len:
        return None
    return float(np.mean(x[sel]))


def apply_rule(
    t: FloatArray,
    u: FloatArray,
    powers: BandPowers,
    decision: DecisionParams,
    *,
    t_last_peak: float | None = None,
    t_first_peak: float | None = None,
) -> list[Candidate]:
    """Confirmed peaks of the accel band power (the paper's Table 3 rule).

    Args:
        t: sample times, s, shape (N,).
        u: motor command, shape (N,).
        powers: band powers of the estimates at ``t``.
        decision: thresholds and windows.
        t_last_peak: ignore peaks after this time (online: now - delay), s.
        t_first_peak: ignore peaks before this time (online: window start + COI), s.
    """
    d = decision
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    edges = motor_edges(t, u)
    on = np.asarray(u) > 0.5
    if d.guard == "coi" and powers.accel_usable is None:
        raise ValueError("the 'coi' guard needs band powers computed with the motor command")
    lowest = min(d.thresholds_at(0.0)[0], d.accel_peak_db)
    power = powers.rule_db
    peaks, _ = find_peaks(power, height=lowest)
    min_len = max(1, round(d.min_window_s / dt))
    out: list[Candidate] = []
    for i in peaks:
        tp = float(t[i])
        if t_last_peak is not None and tp > t_last_peak:
            continue
        if t_first_peak is not None and tp < t_first_peak:
            continue
        to_edge = float(np.min(np.abs(edges - tp))) if edges.size else math.inf
        if not on[i]:
            continue
        if d.guard == "coi":
            if not powers.accel_usable[i]:  # type: ignore[index]
                continue
        elif to_edge < d.guard_s:
            continue
        peak_db, drop_db = d.thresholds_at(to_edge)
        if power[i] < peak_db:
            continue
        # before/after windows, clipped to the motor-on run that holds the peak
        earlier, later = edges[edges <= tp], edges[edges > tp]
        run_start = float(earlier.max()) if earlier.size else float(t[0])
        run_end = float(later.min()) if later.size else float(t[-1]) + dt
        a0 = max(tp - d.beta_gap_s - d.beta_window_s, run_start)
        b1 = min(tp + d.beta_gap_s + d.beta_window_s, run_end)
        before = _window_mean(t, powers.beta_db, a0, tp - d.beta_gap_s, min_len)
        after = _window_mean(t, powers.beta_db, tp + d.beta_gap_s, b1, min_len)
        if before is None or after is None:
            continue
        drop = before - after
        if drop >= drop_db:
            out.append(Candidate(t_peak=tp, height_db=float(power[i]), drop_db=drop))
    # merge candidates closer than min_separation_s: keep the highest peak
    merged: list[Candidate] = []
    for c in sorted(out, key=lambda c: -c.height_db):
        if all(abs(c.t_peak - m.t_peak) >= d.min_separation_s for m in merged):
            merged.append(c)
    return sorted(merged, key=lambda c: c.t_peak)


def collision_time(
    t: FloatArray, a_x_hat: FloatArray, t_peak: float, decision: DecisionParams
) -> float:
    """Contact time from a confirmed peak: the deepest smoothed deceleration near it.

    The 2-8 s band locates the event only to about +-0.5 s (its wavelets span
    seconds). The viscous contact makes the robot decelerate at once; the smoothed
    a_x (moving average over one lobe period, which cancels the 1.33 Hz lobe
    oscillation) reaches its minimum ``decel_lag_s`` after contact (the drive's
    response time). Search window: ``onset_search_s`` before/after the peak.
    With ``timing="steepest_rise"`` the largest slope of the smoothed a_x is taken instead
    (the nose-up step of a float riding up a soft ridge).  Uses samples up to
    t_peak + onset_search_s[1] + smooth_s / 2 (+ one sample for the slope) only.
    """
    d = decision
    dt = float(t[1] - t[0])
    k = max(1, round(d.smooth_s / dt))
    smooth = np.convolve(a_x_hat, np.ones(k) / k, mode="same")
    sel = np.flatnonzero((t >= t_peak - d.onset_search_s[0]) & (t <= t_peak + d.onset_search_s[1]))
    if sel.size == 0:
        return t_peak - d.decel_lag_s
    if d.timing == "steepest_rise":
        i = sel[np.argmax(np.gradient(smooth)[sel])]
    else:
        i = sel[np.argmin(smooth[sel])]
    return float(t[i]) - d.decel_lag_s


def detect_offline(
    t: FloatArray,
    u: FloatArray,
    a_x_hat: FloatArray,
    beta_hat: FloatArray,
    dt: float,
    *,
    wavelet: str = "paul",
    decision: DecisionParams | None = None,
) -> tuple[tuple[Detection, ...], BandPowers]:
    """The paper's rule on a whole trace; returns the detections and the band powers.

    Args:
        t: sample times, s, shape (N,); u: motor command, shape (N,).
        a_x_hat: estimated forward acceleration, m/s^2; beta_hat: estimated beta, 1/s.
        dt: sample interval, s.
    """
    d = decision if decision is not None else DecisionParams()
    powers = band_powers(a_x_hat, beta_hat, dt, wavelet=wavelet, decision=d, u=u)
    t_end = float(t[-1])
    found = apply_rule(t, u, powers, d)
    dets = tuple(
        Detection(
            t_collision_s=collision_time(t, a_x_hat, c.t_peak, d),
            t_decision_s=t_end,
            strength=c.height_db,
        )
        for c in found
    )
    return dets, powers


def run_filter(trace: ImuTrace, model: ModelParams, *, use_gyro: bool = False) -> Estimates:
    """Run the EKF over ``trace`` (which must carry the motor command)."""
    if trace.motor is None:
        raise ValueError(
            "the trace has no motor command u_m: give the motor start/stop times "
            "(the readers can infer them)"
        )
    y = measurements_from_arrays(trace.accel, trace.gyro, use_gyro=use_gyro)
    return estimate(y, trace.motor, trace.dt, model, use_gyro=use_gyro, t0=float(trace.t[0]))


def standard_series(trace: ImuTrace, est: Estimates, powers: BandPowers) -> dict[str, FloatArray]:
    """The series every :class:`DetectionResult` carries."""
    return {
        "t": np.asarray(trace.t, dtype=float),
        "a_x_meas": np.asarray(trace.accel[:, 0], dtype=float),
        "a_x_hat": est.a_x.copy(),
        "beta_hat": est.beta.copy(),
        "accel_band_power": powers.accel_db,
        "accel_band_power_rule": powers.rule_db,
        "beta_band_power": powers.beta_db,
        "accel_in_coi": powers.accel_in_coi.astype(float),
        "motor": np.asarray(trace.motor, dtype=float),
    }


class OnlineDetector:
    """The paper's rule, causal: one IMU sample per :meth:`push`.

    At every ``online_every``-th sample it recomputes the band powers over the last
    ``online_window_s`` of EKF estimates and applies :func:`apply_rule` to peaks that
    are at least ``online_delay_s`` old (so the after-window and the peak itself are
    settled) and outside the cone of influence of the window's start. A peak within
    ``min_separation_s`` of an already reported one is not reported again. Decision
    delay: between ``online_delay_s`` and ``online_delay_s + online_every * dt`` after
    the peak; the 2-8 s peak lies 0.5-1.5 s after contact, so decisions come
    ``online_delay_s`` + 0.5-1.5 s after contact (documented bound: + 1.5 s).
    """

    def __init__(
        self,
        dt: float,
        *,
        model: ModelParams | None = None,
        decision: DecisionParams | None = None,
        wavelet: str = "paul",
        use_gyro: bool = False,
    ) -> None:
        self.decision = decision if decision is not None else DecisionParams.for_wavelet(wavelet)
        self.wavelet = wavelet
        self.use_gyro = use_gyro
        self._mother = get_wavelet(wavelet)
        self._config = EkfConfig(
            params=model if model is not None else ModelParams(), dt=dt, use_gyro=use_gyro
        )
        self._state: EkfState = initial_state(self._config)
        n_win = max(2, round(self.decision.online_window_s / dt))
        self._t: deque[float] = deque(maxlen=n_win)
        self._u: deque[float] = deque(maxlen=n_win)
        self._ax: deque[float] = deque(maxlen=n_win)
        self._beta: deque[float] = deque(maxlen=n_win)
        self._count = 0
        self._reported: list[float] = []  # peak times already reported, s
        self._dt = dt
        self._powers: BandPowers | None = None

    @property
    def latest_powers(self) -> BandPowers | None:
        """Band powers of the last evaluation (over the sliding window, newest sample
        last), or None before the window covers the accel band."""
        return self._powers

    @property
    def state(self) -> EkfState:
        """The EKF's latest posterior."""
        return self._state

    def push(self, t: float, accel: FloatArray, gyro: FloatArray, u_m: float) -> list[Detection]:
        """Add one sample (t s; accel m/s^2 and gyro rad/s in the sensor frame, (3,))."""
        y = measurements_from_arrays(
            np.asarray(accel, dtype=float)[None, :],
            np.asarray(gyro, dtype=float)[None, :],
            use_gyro=self.use_gyro,
        )[0]
        self._state = step(self._state, y, float(u_m))
        self._t.append(float(t))
        self._u.append(float(u_m))
        self._ax.append(float(self._state.x[IAX]))
        self._beta.append(float(self._state.x[IBETA]))
        self._count += 1
        if self._count % self.decision.online_every:
            return []
        return self._evaluate()

    def _evaluate(self) -> list[Detection]:
        d = self.decision
        t = np.array(self._t)
        a_x = np.array(self._ax)
        try:
            powers = band_powers(
                a_x,
                np.array(self._beta),
                self._dt,
                wavelet=self.wavelet,
                decision=d,
                u=np.array(self._u),
            )
        except ValueError:
            return []  # window still shorter than the accel band needs
        self._powers = powers
        t_now = float(t[-1])
        # peaks near the window's start are edge-affected: skip the COI of the band's top
        coi_s = self._mother.coi_factor * d.accel_band[1] / self._mother.fourier_factor
        t_first = float(t[0]) + coi_s if t[0] > 0.0 else float(t[0])
        found = apply_rule(
            t,
            np.array(self._u),
            powers,
            d,
            t_last_peak=t_now - d.online_delay_s,
            t_first_peak=t_first,
        )
        new: list[Detection] = []
        for c in found:
            if any(abs(c.t_peak - r) < d.min_separation_s for r in self._reported):
                continue
            self._reported.append(c.t_peak)
            new.append(
                Detection(
                    t_collision_s=collision_time(t, a_x, c.t_peak, d),
                    t_decision_s=t_now,
                    strength=c.height_db,
                )
            )
        return new


def run_online(detector: OnlineDetecting, trace: ImuTrace) -> tuple[Detection, ...]:
    """Feed ``trace`` sample by sample to ``detector``; all detections in order."""
    if trace.motor is None:
        raise ValueError(
            "the trace has no motor command u_m: give the motor start/stop times "
            "(the readers can infer them)"
        )
    out: list[Detection] = []
    for k in range(trace.n):
        out.extend(
            detector.push(float(trace.t[k]), trace.accel[k], trace.gyro[k], float(trace.motor[k]))
        )
    return tuple(out)


class PaperDetector:
    """The paper's detector (EKF + wavelet band powers + Table 3 rule).

    ``name`` is the method name its results carry: "paper" (the paper's two-accelerometer
    filter, :mod:`detector.paper_filter`) or "paper-gyro" (the gyro-aided variant).
    """

    def __init__(
        self,
        *,
        model: ModelParams | None = None,
        decision: DecisionParams | None = None,
        wavelet: str = "paul",
        use_gyro: bool = False,
        name: str = "paper",
    ) -> None:
        get_wavelet(wavelet)  # validate the name early
        self.name = name
        self.model = model if model is not None else ModelParams()
        self.decision = decision if decision is not None else DecisionParams.for_wavelet(wavelet)
        self.wavelet = wavelet
        self.use_gyro = use_gyro

    def detect(self, trace: ImuTrace) -> DetectionResult:
        """Offline detection on a whole trace."""
        est = run_filter(trace, self.model, use_gyro=self.use_gyro)
        dets, powers = detect_offline(
            trace.t,
            trace.motor if trace.motor is not None else np.zeros(trace.n),
            est.a_x,
            est.beta,
            trace.dt,
            wavelet=self.wavelet,
            decision=self.decision,
        )
        return DetectionResult(
            method=self.name,
            wavelet=self.wavelet,
            mode="offline",
            detections=dets,
            estimates=est,
            series=standard_series(trace, est, powers),
        )

    def online(self, dt: float) -> OnlineDetector:
        """A fresh causal detector."""
        return OnlineDetector(
            dt,
            model=self.model,
            decision=self.decision,
            wavelet=self.wavelet,
            use_gyro=self.use_gyro,
        )
