"""The wheel disturbance (momentum) observer: the baseline every wheel-aware detector
must beat.

Proprioceptive collision detection on manipulators and legged robots is judged against
a momentum observer: the torque the actuators deliver minus the torque the robot's own
model needs for the motion it makes.  Here, per wheel ``w`` (left, right) and sample ``k``:

    r_w = effort_w - J * d(omega_w)/dt - baseline_w(phi_w)        N m

``effort_w``: the motor torque at the wheel from the measured current; ``omega_w``: the
encoder speed; ``J``: the wheel and reflected rotor inertia; ``phi_w``: the **lobe
phase**, ``n_lobes`` times the wheel angle (the angle is the encoder's speed integrated:
the encoder count); ``baseline_w``: the free-driving load torque as a function of the
lobe phase, a Fourier series of ``n_harmonics`` harmonics learnt by recursive least
squares (forgetting time ``forget_s``) from the trial's own free driving: while the motor
is on, past ``settle_s`` after motor start, for ``learn_s`` whatever the residual (the
prior can be off by more than the threshold: the perturbed gearbox friction is +-50 %),
then while no push is suspected (the residual under half the threshold).  It starts
from the profile's free-running effort (``effort_free``, training trials), so it
predicts before it has learnt; a free-driving torque off that prior by more than half
the threshold is then learnt only from its low samples (``learn_s`` = 0, the validated
choice: the residual stays high and alarms early, a false alarm of the baseline).

The residual of both wheels, ``r = r_left + r_right``, is averaged over the trailing
``smooth_s``; an alarm is raised when it exceeds ``max(k_sigma * sigma, min_residual)``,
``sigma`` the running standard deviation of the smoothed residual over the learnt free
driving (starting from ``sigma_free``), at least ``guard_s`` after motor start; then no
learning until the motor stops (the push has begun) and no second alarm within
``refractory_s`` (re-armed once the residual is back under half the threshold).
Collision-time estimate: the last time the smoothed residual was under half the
threshold.  Without wheel channels it never alarms.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from detector.decision import Detection, DetectionResult
from detector.decision.baselines import CausalDetectorBase, check_ranges, motor_is_on
from detector.estimation.model import FloatArray, ModelParams
from detector.spectral.wavelets import DEFAULT_WAVELET
from detector.trace import ImuTrace

#: The recording has no wheel channels: the observer has nothing to observe.
NO_WHEELS_WARNING = "wheel-dob needs the wheel channels (encoders, motor current); none recorded"


@dataclass(frozen=True, kw_only=True)
class WheelDobParams:
    """The wheel disturbance observer (module docstring)."""

    n_lobes: int = 8  # lobes per star wheel [paper 2.1]
    n_harmonics: int = 2  # lobe-phase harmonics of the baseline [design]
    # kg m^2, wheel plus reflected rotor inertia about the axle [sheet: the motor's
    # armature 0.005 kg m^2 through the gearbox dominates a 90 g wheel's ~0.0004]
    inertia: float = 0.0054
    # N m per wheel, free-running effort: the prior baseline [cal: median over the free
    # driving of the training trials 14900-14921 / 19900-19921]
    effort_free: float = 0.436
    # N m, prior std of the smoothed residual of both wheels [cal: the same trials, at
    # the tuned smooth_s]
    sigma_free: float = 0.09
    settle_s: float = 0.5  # s after motor start before learning: the start transient [design]
    # samples the prior free-running effort weighs in the baseline, and the harmonics' zero
    # prior (RLS's unit noise: the prior constant known to 0.1 N m, the harmonics to 0.3 N m
    # against a per-sample effort std of ~0.2 N m would be 4 and 0.44; a weaker prior was
    # measured worse on validation, docs/notes/detector.md) [design]
    prior_samples: float = 100.0
    harmonic_prior_samples: float = 100.0 / 9.0
    # s after motor start before an alarm may be raised (and not before settle_s +
    # learn_s); tuned
    guard_s: float = 1.0
    learn_s: float = 0.0  # s of learning after settle_s whatever the residual; tuned
    forget_s: float = 10.0  # s, forgetting time of the baseline's least squares [design]
    smooth_s: float = 1.0  # s, trailing average of the residual; tuned
    k_sigma: float = 3.0  # 1, threshold in units of sigma; tuned
    min_residual: float = 0.1  # N m, the threshold's floor; tuned
    refractory_s: float = 30.0  # s, no second alarm within this time; tuned
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("n_lobes", "n_harmonics"):
            value = getattr(self, name)
            if int(value) != value or value < (1 if name == "n_lobes" else 0):
                raise ValueError(f"WheelDobParams.{name} must be a whole number, got {value}")
        check_ranges(
            self,
            positive=(
                "sigma_free",
                "forget_s",
                "smooth_s",
                "k_sigma",
                "prior_samples",
                "harmonic_prior_samples",
            ),
            nonnegative=(
                "inertia",
                "effort_free",
                "settle_s",
                "guard_s",
                "learn_s",
                "min_residual",
                "refractory_s",
            ),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON form (the profile's ``wheel_dob`` section)."""
        from dataclasses import asdict

        return asdict(self)


class LobeBaseline:
    """One wheel's free-driving effort as a Fourier series of the lobe phase, learnt by
    exponentially weighted recursive least squares.

    Args:
        n_harmonics: harmonics of the lobe phase (0: a constant).
        prior: the constant term's starting value, N m.
        forgetting: the RLS forgetting factor per sample, in (0, 1].
        prior_samples: how many samples (of unit noise variance, RLS's scale) the prior
            constant weighs.
        harmonic_prior_samples: ... and the harmonics' zero prior.
    """

    def __init__(
        self,
        n_harmonics: int,
        prior: float,
        forgetting: float,
        prior_samples: float = 100.0,
        harmonic_prior_samples: float = 100.0 / 9.0,
    ) -> None:
        n = 1 + 2 * n_harmonics
        self._h = np.arange(1, n_harmonics + 1, dtype=float)
        self.theta = np.zeros(n)
        self.theta[0] = prior
        # prior covariance in units of the effort's per-sample variance (RLS's unit noise):
        # the inverse of the number of samples each prior is worth
        self._p = np.diag([1.0 / prior_samples] + [1.0 / harmonic_prior_samples] * (n - 1))
        self._lam = forgetting

    def _regressor(self, phase: float) -> FloatArray:
        return np.concatenate(([1.0], np.cos(self._h * phase), np.sin(self._h * phase)))

    def predict(self, phase: float) -> float:
        """The baseline effort at lobe phase ``phase`` (rad), N m."""
        return float(self._regressor(phase) @ self.theta)

    def learn(self, phase: float, effort: float) -> None:
        """One RLS update with the effort ``effort`` (N m) seen at ``phase`` (rad)."""
        x = self._regressor(phase)
        px = self._p @ x
        gain = px / (self._lam + float(x @ px))
        self.theta = self.theta + gain * (effort - float(x @ self.theta))
        self._p = (self._p - np.outer(gain, px)) / self._lam


class OnlineWheelDob:
    """Causal wheel disturbance observer; see :class:`WheelDobParams`."""

    def __init__(self, dt: float, params: WheelDobParams) -> None:
        self.params = params
        self._dt = dt
        self._forgetting = math.exp(-dt / params.forget_s)
        self._smooth: deque[float] = deque(maxlen=max(1, round(params.smooth_s / dt)))
        self._reset_run()
        self._t_last_alarm = -math.inf

    def _reset_run(self) -> None:
        """A new motor run: the baseline starts again from the prior."""
        p = self.params
        self._t_start: float | None = None
        self._baselines = [
            LobeBaseline(
                p.n_harmonics,
                p.effort_free,
                self._forgetting,
                p.prior_samples,
                p.harmonic_prior_samples,
            )
            for _ in range(2)
        ]
        self._angle = np.zeros(2)
        self._speed_prev: FloatArray | None = None
        self._t_prev: float | None = None
        self._n = 0  # Welford's count, mean and sum of squares of the learnt residuals
        self._mean = 0.0
        self._m2 = 0.0
        self._learning = True
        self._armed = True
        self._t_below = 0.0  # last time the smoothed residual was under half the threshold
        self._smooth.clear()
        self.residual = 0.0  # N m, the last smoothed residual (for inspection)

    def sigma(self) -> float:
        """The smoothed residual's free-driving std, N m (the prior until 20 samples)."""
        if self._n < 20:
            return self.params.sigma_free
        return math.sqrt(self._m2 / (self._n - 1))

    def threshold(self) -> float:
        """The alarm threshold now, N m."""
        return max(self.params.k_sigma * self.sigma(), self.params.min_residual)

    def push(
        self,
        t: float,
        accel: FloatArray,
        gyro: FloatArray,
        u_m: float,
        wheels: tuple[float, float, float, float] | None = None,
    ) -> list[Detection]:
        """Add one sample (t s; the IMU is not used; ``wheels``: speed left, right rad/s,
        effort left, right N m)."""
        if not motor_is_on(u_m):
            if self._t_start is not None:
                self._reset_run()
            return []
        if wheels is None:
            return []
        p = self.params
        speed = np.array(wheels[:2], dtype=float)
        effort = np.array(wheels[2:], dtype=float)
        if self._t_start is None:
            self._t_start = t
        dt = self._dt if self._t_prev is None else t - self._t_prev
        self._angle += speed * dt  # the encoder angle (count x resolution)
        accel_w = np.zeros(2) if self._speed_prev is None else (speed - self._speed_prev) / dt
        self._speed_prev, self._t_prev = speed, t
        phases = p.n_lobes * self._angle
        raw = [
            float(effort[w] - p.inertia * accel_w[w] - self._baselines[w].predict(phases[w]))
            for w in range(2)
        ]
        self._smooth.append(raw[0] + raw[1])
        r = float(np.mean(self._smooth))
        self.residual = r
        since = t - self._t_start
        threshold = self.threshold()
        settled = since >= p.settle_s
        free = r < 0.5 * threshold or since < p.settle_s + p.learn_s
        if self._learning and settled and free:
            for w in range(2):
                self._baselines[w].learn(phases[w], float(effort[w] - p.inertia * accel_w[w]))
            if len(self._smooth) == self._smooth.maxlen:
                self._n += 1
                delta = r - self._mean
                self._mean += delta / self._n
                self._m2 += delta * (r - self._mean)
        if r < 0.5 * threshold:
            self._t_below = t
            self._armed = True
        # no alarm before the baseline has had its unconditional learning (guard_s alone
        # let a prior off by more than the threshold alarm at guard_s: measured on the
        # perturbed training trials, gearbox friction x1.25-1.5)
        start = max(p.guard_s, p.settle_s + p.learn_s)
        allowed = since >= start and t - self._t_last_alarm >= p.refractory_s
        if not (allowed and self._armed) or r < threshold:
            return []
        self._t_last_alarm = t
        self._armed = False
        self._learning = False
        return [Detection(t_collision_s=self._t_below, t_decision_s=t, strength=r)]


class WheelDobDetector(CausalDetectorBase):
    """The wheel disturbance observer as a detection method ("wheel-dob"); ``params``:
    :class:`WheelDobParams` (the profile's ``wheel_dob`` section, else the code defaults)."""

    name = "wheel-dob"

    def __init__(
        self,
        *,
        params: WheelDobParams | None = None,
        model: ModelParams | None = None,
        wavelet: str = DEFAULT_WAVELET,
        use_gyro: bool = False,
    ) -> None:
        super().__init__(model=model, wavelet=wavelet, use_gyro=use_gyro)
        self.params = params if params is not None else WheelDobParams()

    def online(self, dt: float) -> OnlineWheelDob:
        """A fresh causal observer."""
        return OnlineWheelDob(dt, self.params)

    def detect(self, trace: ImuTrace) -> DetectionResult:
        """Offline = online (causal); a warning when the trace has no wheel channels."""
        result = super().detect(trace)
        if trace.wheels is None:
            return replace(result, warnings=(*result.warnings, NO_WHEELS_WARNING))
        return result
