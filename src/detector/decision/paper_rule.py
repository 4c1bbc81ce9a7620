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
from dataclasses import dataclass

import numpy as np
from scipy.signal import find_peaks

from detector.decision import DecisionParams, Detection, DetectionResult, motor_edges
from detector.decision.band_power import BandPowers, band_powers
from detector.estimation.ekf import EkfConfig, EkfState, Estimates, estimate, initial_state, step
from detector.estimation.model import (
    IAX,
    IBETA,
    FloatArray,
    ModelParams,
    measurement_of_sample,
    measurements_from_arrays,
)
from detector.spectral.wavelets import DEFAULT_WAVELET, get_wavelet
from detector.trace import MOTOR_ON_LEVEL, ImuTrace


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
    on = np.asarray(u) > MOTOR_ON_LEVEL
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
    wavelet: str = DEFAULT_WAVELET,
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


def offline_result(
    method: str,
    wavelet: str,
    trace: ImuTrace,
    est: Estimates,
    detections: tuple[Detection, ...],
    powers: BandPowers,
) -> DetectionResult:
    """The :class:`DetectionResult` of an offline detection on ``trace`` (its batch EKF
    ``est`` and band powers ``powers``), with the :func:`standard_series`."""
    return DetectionResult(
        method=method,
        wavelet=wavelet,
        mode="offline",
        detections=detections,
        estimates=est,
        series=standard_series(trace, est, powers),
    )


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
        wavelet: str = DEFAULT_WAVELET,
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
        y = measurement_of_sample(accel, gyro, use_gyro=self.use_gyro)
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


class PaperDetector:
    """The paper's detector (EKF + wavelet band powers + Table 3 rule).

    ``name`` is the method name its results carry: "paper" (the paper's two-accelerometer
    filter, :mod:`detector.decision.paper_filter`) or "paper-gyro" (the gyro-aided variant).
    """

    def __init__(
        self,
        *,
        model: ModelParams | None = None,
        decision: DecisionParams | None = None,
        wavelet: str = DEFAULT_WAVELET,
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
        return offline_result(self.name, self.wavelet, trace, est, dets, powers)

    def online(self, dt: float) -> OnlineDetector:
        """A fresh causal detector."""
        return OnlineDetector(
            dt,
            model=self.model,
            decision=self.decision,
            wavelet=self.wavelet,
            use_gyro=self.use_gyro,
        )
