"""Baseline collision detectors, with the same interface as the paper's detector.

* :class:`AccelThresholdDetector` - the conventional approach: a threshold on the
  deceleration seen in the raw X' specific force (a short moving average removes
  the 1.33 Hz lobe oscillation; a running baseline removes the gravity offset).
* :class:`BetaThresholdDetector` - the authors' previous study: a threshold on the
  EKF's estimated collision-force magnitude beta.
* :class:`CusumDetector` - a one-sided CUSUM (Page 1954) on the EKF's normalised
  X' innovations (a collision makes the robot decelerate more than the drive model
  predicts: negative innovations until beta has adapted).
* :class:`ClockDetector` - the negative control: it senses nothing and alarms once,
  ``delay_s`` after motor start (the median contact delay of the training trials).  A
  method is worth what it adds over this clock on the same trials (docs/detector.md "The
  clock (`clock`): the negative control every method must beat").

All are causal: offline detection feeds the trace through the online detector,
so a detection's decision time is the sample at which the alarm was raised. All
decide only while the motor is on and at least ``guard_s`` (the clock: ``delay_s``)
after motor start.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from detector.decision import Detection, DetectionResult, OnlineDetecting, run_online
from detector.decision.band_power import band_powers
from detector.decision.paper_rule import offline_result, run_filter
from detector.estimation.ekf import EkfConfig, EkfState, Estimates, initial_state, step
from detector.estimation.model import IBETA, FloatArray, ModelParams, measurement_of_sample
from detector.spectral.wavelets import DEFAULT_WAVELET
from detector.trace import MOTOR_ON_LEVEL, ImuTrace


@dataclass(frozen=True, kw_only=True)
class AccelThresholdParams:
    """Raw X' acceleration threshold (tuned on synthetic seeds 100-109)."""

    threshold_mps2: float = 0.13  # m/s^2, deceleration below the baseline; tuned
    smooth_s: float = 0.75  # s, trailing moving average: one lobe period (paper 2.2)
    baseline_s: float = 2.0  # s, trailing baseline window, ending smooth_s before now
    guard_s: float = 2.5  # s, no alarm this soon after motor start; tuned
    refractory_s: float = 3.0  # s, no second alarm within this time

    def __post_init__(self) -> None:
        check_ranges(
            self,
            positive=("threshold_mps2", "smooth_s", "baseline_s"),
            nonnegative=("guard_s", "refractory_s"),
        )


@dataclass(frozen=True, kw_only=True)
class BetaThresholdParams:
    """Threshold on the EKF's beta (tuned on synthetic seeds 100-109)."""

    threshold_per_s: float = 5.5  # 1/s, smoothed beta above this raises an alarm; tuned
    smooth_s: float = 0.75  # s, trailing moving average: one lobe period (paper 2.2)
    guard_s: float = 2.5  # s, no alarm this soon after motor start; tuned
    refractory_s: float = 3.0  # s, no second alarm within this time

    def __post_init__(self) -> None:
        check_ranges(
            self,
            positive=("threshold_per_s", "smooth_s"),
            nonnegative=("guard_s", "refractory_s"),
        )


#: The clock's code default delay, s: the median of (first contact - motor start) over the
#: 60 training trials with contact of experiments/tune_detector.py (seeds 11006-11035 and
#: 16006-16035, the fixed 0.3 m run-up; 10-90 %: 3.09-3.68 s); its ``tune_clock`` re-measures it.
CLOCK_DELAY_S = 3.283


@dataclass(frozen=True, kw_only=True)
class ClockParams:
    """The clock baseline: one alarm ``delay_s`` after motor start, whatever the IMU says."""

    delay_s: float = CLOCK_DELAY_S  # s after motor start; median contact delay (training)
    provenance: str = (
        "code default (detector.decision.baselines.CLOCK_DELAY_S)"  # how delay_s was set
    )

    def __post_init__(self) -> None:
        if not (isinstance(self.delay_s, (int, float)) and math.isfinite(self.delay_s)):
            raise ValueError(f"ClockParams.delay_s must be a finite time, got {self.delay_s!r}")
        if self.delay_s < 0.0:
            raise ValueError(f"ClockParams.delay_s must be >= 0 s, got {self.delay_s}")


@dataclass(frozen=True, kw_only=True)
class CusumParams:
    """One-sided CUSUM on the normalised X' innovation (tuned on seeds 100-109)."""

    drift: float = 0.5  # 1 (innovation std), allowance k of the CUSUM; Page (1954)
    threshold: float = 9.0  # 1 (innovation std), decision interval h; tuned
    guard_s: float = 2.5  # s, no alarm this soon after motor start; tuned
    refractory_s: float = 3.0  # s, no second alarm within this time

    def __post_init__(self) -> None:
        check_ranges(
            self, positive=("threshold",), nonnegative=("drift", "guard_s", "refractory_s")
        )


def check_ranges(
    params: object, *, positive: tuple[str, ...] = (), nonnegative: tuple[str, ...] = ()
) -> None:
    """Raise ValueError naming the first field of ``params`` that is not finite and > 0
    (``positive``) or finite and >= 0 (``nonnegative``)."""
    cls = type(params).__name__
    for name in positive:
        value = getattr(params, name)
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{cls}.{name} must be finite and > 0, got {value}")
    for name in nonnegative:
        value = getattr(params, name)
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{cls}.{name} must be finite and >= 0, got {value}")


def motor_is_on(u_m: float) -> bool:
    """Whether the motor command ``u_m`` (0 off, 1 on) has the motor on."""
    return u_m > MOTOR_ON_LEVEL


def motor_start_s(t: FloatArray, u_m: FloatArray) -> float | None:
    """Time of the first sample with the motor on, s (None: the motor is never on).

    Args:
        t: sample times, s, shape (N,).
        u_m: motor command per sample, shape (N,).
    """
    on = np.flatnonzero(np.asarray(u_m, dtype=float) > MOTOR_ON_LEVEL)
    return float(np.asarray(t, dtype=float)[on[0]]) if on.size else None


class _MotorClock:
    """Tracks motor-on time: whether an alarm is allowed at the current sample."""

    def __init__(self, guard_s: float, refractory_s: float) -> None:
        self.guard_s = guard_s
        self.refractory_s = refractory_s
        self._t_start: float | None = None
        self._t_last_alarm = -math.inf

    def allowed(self, t: float, u_m: float) -> bool:
        if not motor_is_on(u_m):
            self._t_start = None
            return False
        if self._t_start is None:
            self._t_start = t
        return (t - self._t_start >= self.guard_s) and (t - self._t_last_alarm >= self.refractory_s)

    def alarm(self, t: float) -> None:
        self._t_last_alarm = t


@dataclass(frozen=True)
class _Posterior:
    """The parts of an EKF state the baselines read: posterior x, innovation y, its S."""

    x: FloatArray
    innovation: FloatArray | None
    S: FloatArray | None


class _EkfFeed:
    """The EKF run sample by sample (shared by the EKF-based baselines).

    Given the whole trace's batch estimates (``replay``:
    :func:`detector.estimation.ekf.estimate`, whose arithmetic is
    :func:`detector.estimation.ekf.step`'s), it hands them out sample by sample instead of
    running the filter again: offline detection runs the EKF once.
    """

    def __init__(
        self, dt: float, model: ModelParams, use_gyro: bool, replay: Estimates | None = None
    ) -> None:
        self.use_gyro = use_gyro
        self._replay = replay
        self._k = 0
        self.state: EkfState | _Posterior = initial_state(
            EkfConfig(params=model, dt=dt, use_gyro=use_gyro)
        )

    def push(self, accel: FloatArray, gyro: FloatArray, u_m: float) -> EkfState | _Posterior:
        if self._replay is not None:
            est, k = self._replay, self._k
            self._k += 1
            self.state = _Posterior(x=est.x[k], innovation=est.innovations[k], S=est.S[k])
            return self.state
        y = measurement_of_sample(accel, gyro, use_gyro=self.use_gyro)
        self.state = step(self.state, y, float(u_m))
        return self.state


class OnlineAccelThreshold:
    """Causal raw-acceleration threshold; see :class:`AccelThresholdParams`."""

    def __init__(self, dt: float, params: AccelThresholdParams) -> None:
        self.params = params
        self._clock = _MotorClock(params.guard_s, params.refractory_s)
        self._n_smooth = max(1, round(params.smooth_s / dt))
        self._n_base = max(1, round(params.baseline_s / dt))
        self._n_keep = self._n_smooth + self._n_base
        self._x: deque[float] = deque(maxlen=self._n_keep)

    def push(self, t: float, accel: FloatArray, gyro: FloatArray, u_m: float) -> list[Detection]:
        """Add one sample (t s; accel m/s^2 and gyro rad/s in the sensor frame, (3,))."""
        self._x.append(float(accel[0]))
        allowed = self._clock.allowed(t, u_m)
        if len(self._x) < self._n_keep or not allowed:
            return []
        x = np.array(self._x)
        recent = float(np.mean(x[-self._n_smooth :]))
        baseline = float(np.mean(x[: self._n_base]))
        drop = baseline - recent
        if drop < self.params.threshold_mps2:
            return []
        self._clock.alarm(t)
        return [
            Detection(t_collision_s=t - 0.5 * self.params.smooth_s, t_decision_s=t, strength=drop)
        ]


class _EkfOnline:
    """What an EKF baseline's causal detector starts with: its parameters, the EKF fed
    sample by sample (:class:`_EkfFeed`, ``replay``: the batch estimates to hand out) and
    the motor clock; :meth:`_start` then sets the detector's own state."""

    def __init__(
        self,
        dt: float,
        params: BetaThresholdParams | CusumParams,
        model: ModelParams,
        use_gyro: bool,
        replay: Estimates | None = None,
    ) -> None:
        self.params = params
        self._feed = _EkfFeed(dt, model, use_gyro, replay)
        self._clock = _MotorClock(params.guard_s, params.refractory_s)
        self._start(dt)

    def _start(self, dt: float) -> None:
        """Set the detector's own state (``dt``: the sample interval, s)."""
        raise NotImplementedError


class OnlineBetaThreshold(_EkfOnline):
    """Causal threshold on the EKF's beta; see :class:`BetaThresholdParams`.

    After an alarm it re-arms only once the smoothed beta has fallen below half the
    threshold (or the motor stopped); the collision-time estimate is the last time
    the smoothed beta was below half the threshold.
    """

    params: BetaThresholdParams

    def _start(self, dt: float) -> None:
        self._beta: deque[float] = deque(maxlen=max(1, round(self.params.smooth_s / dt)))
        self._t_below = 0.0  # last time the smoothed beta was below half the threshold
        self._armed = True  # re-armed once beta falls below half the threshold (hysteresis)

    def push(self, t: float, accel: FloatArray, gyro: FloatArray, u_m: float) -> list[Detection]:
        """Add one sample (t s; accel m/s^2 and gyro rad/s in the sensor frame, (3,))."""
        state = self._feed.push(accel, gyro, u_m)
        self._beta.append(float(state.x[IBETA]))
        beta = float(np.mean(self._beta))
        allowed = self._clock.allowed(t, u_m)
        if beta < 0.5 * self.params.threshold_per_s or not motor_is_on(u_m):
            self._t_below = t
            self._armed = True
        if not (allowed and self._armed) or beta < self.params.threshold_per_s:
            return []
        self._clock.alarm(t)
        self._armed = False
        return [Detection(t_collision_s=self._t_below, t_decision_s=t, strength=beta)]


class OnlineCusum(_EkfOnline):
    """Causal one-sided CUSUM on the normalised X' innovation; see :class:`CusumParams`."""

    params: CusumParams

    def _start(self, dt: float) -> None:
        self._g = 0.0
        self._t_zero = 0.0  # last time the statistic was zero: the change-time estimate

    def push(self, t: float, accel: FloatArray, gyro: FloatArray, u_m: float) -> list[Detection]:
        """Add one sample (t s; accel m/s^2 and gyro rad/s in the sensor frame, (3,))."""
        state = self._feed.push(accel, gyro, u_m)
        assert state.innovation is not None and state.S is not None
        s00 = float(state.S[0, 0])
        # whitened X' innovation; a filter that lost positive definiteness (diverged) gives
        # no evidence rather than a crash
        e = float(state.innovation[0]) / math.sqrt(s00) if s00 > 0.0 else 0.0
        if not self._clock.allowed(t, u_m):
            self._g, self._t_zero = 0.0, t
            return []
        self._g = max(0.0, self._g - e - self.params.drift)  # Page's CUSUM, negative shift
        if self._g == 0.0:
            self._t_zero = t
        if self._g < self.params.threshold:
            return []
        self._clock.alarm(t)
        det = Detection(t_collision_s=self._t_zero, t_decision_s=t, strength=self._g)
        self._g, self._t_zero = 0.0, t
        return [det]


class OnlineClock:
    """One alarm at the first sample ``delay_s`` or more after motor start (senses nothing).

    Collision time = decision time = that sample's time (motor start + ``delay_s``, to
    within one sample).  Only once per trace: a second motor run raises no alarm.
    """

    def __init__(self, dt: float, params: ClockParams) -> None:
        self.params = params
        self._clock = _MotorClock(params.delay_s, math.inf)

    def push(self, t: float, accel: FloatArray, gyro: FloatArray, u_m: float) -> list[Detection]:
        """Add one sample (t s; accel and gyro are ignored; u_m the motor command)."""
        if not self._clock.allowed(t, u_m):
            return []
        self._clock.alarm(t)
        return [Detection(t_collision_s=t, t_decision_s=t, strength=self.params.delay_s)]


class CausalDetectorBase:
    """Offline = the online detector run over the whole trace, plus standard series.

    Causal: its offline detections are its online ones (``causal``), so
    :func:`detector.pipeline.detect` in online mode does not run it a second time; and an
    EKF-based one replays the offline EKF's estimates instead of filtering again.
    """

    name = ""
    #: offline detections = online detections (the decision is causal)
    causal = True

    def __init__(self, *, model: ModelParams | None, wavelet: str, use_gyro: bool) -> None:
        self.model = model if model is not None else ModelParams()
        self.wavelet = wavelet
        self.use_gyro = use_gyro

    def online(self, dt: float) -> OnlineDetecting:
        """A fresh causal detector (each subclass returns its own)."""
        raise NotImplementedError

    def replaying(self, dt: float, estimates: Estimates) -> OnlineDetecting:
        """A fresh causal detector fed ``estimates`` (the trace's batch EKF) instead of
        running its own filter; the same detections as :meth:`online` on that trace."""
        return self.online(dt)

    def detect(self, trace: ImuTrace) -> DetectionResult:
        """Offline detection (decision times are the alarm times: the rule is causal)."""
        est = run_filter(trace, self.model, use_gyro=self.use_gyro)
        dets = run_online(self.replaying(trace.dt, est), trace)
        powers = band_powers(est.a_x, est.beta, trace.dt, wavelet=self.wavelet)
        return offline_result(self.name, self.wavelet, trace, est, dets, powers)


class _ParamsDetector(CausalDetectorBase):
    """A baseline with its own parameters: its causal detector takes (dt, params)."""

    _online_type: Any = None  # the causal detector's class
    _params_type: Any = None  # its parameters' class (the default: the code's)

    def __init__(
        self,
        *,
        params: Any = None,
        model: ModelParams | None = None,
        wavelet: str = DEFAULT_WAVELET,
        use_gyro: bool = False,
    ) -> None:
        super().__init__(model=model, wavelet=wavelet, use_gyro=use_gyro)
        self.params = params if params is not None else self._params_type()

    def online(self, dt: float) -> Any:
        """A fresh causal detector."""
        return self._online_type(dt, self.params)


class AccelThresholdDetector(_ParamsDetector):
    """Conventional raw X' acceleration threshold; ``params``: :class:`AccelThresholdParams`."""

    name = "accel-threshold"
    _online_type = OnlineAccelThreshold
    _params_type = AccelThresholdParams


class _EkfBaselineDetector(_ParamsDetector):
    """An EKF baseline: its causal detector takes (dt, params, model, use_gyro[, replay])."""

    def online(self, dt: float) -> Any:
        """A fresh causal detector."""
        return self._online_type(dt, self.params, self.model, self.use_gyro)

    def replaying(self, dt: float, estimates: Estimates) -> Any:
        """A fresh causal detector on the batch EKF's estimates."""
        return self._online_type(dt, self.params, self.model, self.use_gyro, estimates)


class BetaThresholdDetector(_EkfBaselineDetector):
    """Threshold on the EKF's beta (the authors' previous study); ``params``:
    :class:`BetaThresholdParams`."""

    name = "beta-threshold"
    _online_type = OnlineBetaThreshold
    _params_type = BetaThresholdParams


class CusumDetector(_EkfBaselineDetector):
    """CUSUM on the EKF's normalised X' innovations; ``params``: :class:`CusumParams`."""

    name = "cusum"
    _online_type = OnlineCusum
    _params_type = CusumParams


class ClockDetector(_ParamsDetector):
    """The clock: one alarm ``delay_s`` after motor start (the negative control);
    ``params``: :class:`ClockParams`."""

    name = "clock"
    _online_type = OnlineClock
    _params_type = ClockParams
