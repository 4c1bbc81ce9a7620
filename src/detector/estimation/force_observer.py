"""The force observer: the ridge's push on the robot from the wheels' torque balance.

Each wheel's torque balance about its axle, ``J d(omega)/dt = tau_motor - tau_ground -
tau_gear``, holds whether the wheel grips or slips: the torque the motor delivers
(measured by its current) is what the bed and the ridge take, the gearbox's losses and
the tiny inertia aside.  So the *extra* torque over free driving is the push (the
robot's weight, buoyancy and the bed's rolling resistance are in the free-driving
load; the ridge's push adds to it), and slip does not enter it: the encoder speed is
used only as the motor servo's own torque measurement (the wheel's speed, not the
ground's), never as the robot's speed.  Per sample ``k`` and wheel ``w``:

    tau_w = (1 - alpha) * effort_w + alpha * (a_w + b_w * omega_w)          N m
    F = sum_w (tau_w - tau0_w) / lever  -  [use_accel] m * a_x
        + drag * (v_free - v)                                             N

``effort_w``: the torque from the measured current; ``a_w + b_w omega_w``: the speed
servo's torque-speed law (a velocity servo with a torque limit: less speed, more torque),
learnt by least squares over the trial's own free driving, so the encoder's nearly
noise-free speed carries the torque too; ``alpha``: the weight of that second measurement
(inverse-variance, measured on training trials: the current's noise, 0.05 of the stall
current, against the law's residual); ``tau0_w``: the free-driving torque (its mean over
the same free driving); ``lever``: extra wheel torque per newton of push (the effective
rolling radius under load, calibrated on training trials); ``m a_x``: the robot's mass
times its forward acceleration from the accelerometer (X' and Z' rotated by the fused
pitch, gravity removed; used when ``use_accel``: measured to add nothing over one second
of averaging, docs/notes/detector.md); ``drag (v_free - v)``: the water drag the robot no
longer feels when the push slows it (``v = r_eff * omega``, the encoders' speed; a
few tenths of a newton at most).

Free driving is learnt causally: from ``settle_s`` after motor start, unconditionally
for ``learn_s`` (the priors may be off by more than a push), then while the observer's
own smoothed estimate is under ``freeze_n`` (a push stops the learning; it resumes after
``resume_s`` under half of it; a sample is learnt only ``learn_delay_s`` later, if no
push was found meanwhile), with exponential forgetting (``forget_s``); the
profile's priors (``effort_free``, ``free_speed_radps``, ``servo_slope``) weigh
``prior_samples`` samples.  A push that starts within ``settle_s + learn_delay_s +
learn_s`` of motor start is partly learnt as free driving (a run-up under ~0.2 m).

The output is the estimate per sample (it carries the lobe-impact spikes, as the true
force does); its trailing ``smooth_s`` average (:attr:`ForceObserver.smoothed`, the
``/force_observer/push`` topic of ``paddysim detect --write-mcap``) is the force a user
can act on.  0 with the motor off; NaN without wheel channels.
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
class ForceObserverParams:
    """The force observer (module docstring)."""

    # m, extra wheel torque per N of push [cal: training trials 14900-14921 / 19900-19921,
    # experiments/tune_force_observer.py]
    lever_m: float = 0.0806
    servo_weight: float = 0.75  # 1, alpha: weight of the servo-law torque; tuned
    # N m per rad/s per wheel, prior slope of the servo's torque-speed law [cal]
    servo_slope: float = -1.39
    effort_free: float = 0.425  # N m per wheel, prior free-driving torque [cal]
    free_speed_radps: float = 1.068  # rad/s, prior free-driving wheel speed [cal]
    wheel_radius_m: float = 0.0827  # m, effective rolling radius (wheel -> ground speed) [cal]
    drag_n_per_mps: float = 0.7  # N s/m, water drag per speed at cruise [cal]
    mass_kg: float = 3.45  # kg, the robot [paper 2.1]
    use_accel: bool = False  # subtract m a_x from the accelerometer [chosen on validation]
    settle_s: float = 1.0  # s after motor start before learning: the start transient [design]
    # s of learning after settle_s that no estimate stops (the priors can be off by more
    # than freeze_n: the perturbed gearbox friction is +-50 %, +-4 N of push); tuned
    learn_s: float = 0.5
    prior_samples: float = 5.0  # samples the priors weigh in the free-driving statistics
    # s a sample waits before it is learnt: a push found within this long is not learnt
    # as free driving [design: the smoothed estimate's lag, smooth_s]
    learn_delay_s: float = 1.0
    forget_s: float = 20.0  # s, forgetting time of the free-driving statistics [design]
    smooth_s: float = 1.0  # s, trailing average of the output [design: the target's 1 s]
    freeze_n: float = 2.5  # N, smoothed estimate above which learning stops; tuned
    resume_s: float = 2.0  # s under half freeze_n before learning resumes; tuned
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("lever_m", "wheel_radius_m", "mass_kg", "forget_s", "smooth_s", "freeze_n"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"ForceObserverParams.{name} must be finite and > 0, got {value}")
        for name in (
            "drag_n_per_mps",
            "effort_free",
            "free_speed_radps",
            "settle_s",
            "learn_s",
            "prior_samples",
            "learn_delay_s",
            "resume_s",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"ForceObserverParams.{name} must be finite and >= 0, got {value}")
        if not (0.0 <= self.servo_weight <= 1.0):
            raise ValueError(
                f"ForceObserverParams.servo_weight must be in [0, 1], got {self.servo_weight}"
            )
        if not math.isfinite(self.servo_slope):
            raise ValueError(
                f"ForceObserverParams.servo_slope must be finite, got {self.servo_slope}"
            )

    def to_dict(self) -> dict[str, Any]:
        """JSON form (the profile's ``force_observer`` section)."""
        return asdict(self)


class _FreeStats:
    """Exponentially weighted moments of one wheel's (speed, effort) over free driving:
    the servo law's least-squares line and the free-driving torque.

    Starts from a prior worth ``prior_weight`` samples: effort ``effort0`` at speed
    ``speed0`` with slope ``slope0`` (a speed spread of 0.1 rad/s).
    """

    def __init__(
        self, effort0: float, speed0: float, slope0: float, prior_weight: float, lam: float
    ) -> None:
        var0 = 0.01  # (rad/s)^2, prior speed variance (the lobes' scatter of the speed)
        self.w = prior_weight
        self.m_s, self.m_e = speed0, effort0
        self.c_ss = var0
        self.c_se = slope0 * var0
        self._lam = lam

    def learn(self, speed: float, effort: float) -> None:
        """Add one free-driving sample (rad/s, N m)."""
        w = self._lam * self.w + 1.0
        f = 1.0 / w
        ds, de = speed - self.m_s, effort - self.m_e
        self.m_s += f * ds
        self.m_e += f * de
        self.c_ss = (1.0 - f) * (self.c_ss + f * ds * ds)
        self.c_se = (1.0 - f) * (self.c_se + f * ds * de)
        self.w = w

    @property
    def slope(self) -> float:
        """The servo law's slope, N m per rad/s."""
        return self.c_se / self.c_ss if self.c_ss > 0.0 else 0.0

    def servo_torque(self, speed: float) -> float:
        """The servo law's torque at ``speed`` (rad/s), N m."""
        return self.m_e + self.slope * (speed - self.m_s)


class ForceObserver:
    """The force observer fed one sample at a time (module docstring).

    Args:
        dt: sample interval, s.
        params: the observer's parameters.
    """

    def __init__(self, dt: float, params: ForceObserverParams) -> None:
        self.params = params
        self._dt = dt
        self._lam = math.exp(-dt / params.forget_s)
        self._smooth: deque[float] = deque(maxlen=max(1, round(params.smooth_s / dt)))
        self._delay = max(0, round(params.learn_delay_s / dt))
        self._pending: deque[tuple[float, float, float, float]] = deque()
        self._reset_run()

    def _reset_run(self) -> None:
        p = self.params
        self._stats = [
            _FreeStats(p.effort_free, p.free_speed_radps, p.servo_slope, p.prior_samples, self._lam)
            for _ in range(2)
        ]
        self._t_start: float | None = None
        self._learning = True
        self._t_quiet: float | None = None
        self._smooth.clear()
        self._pending.clear()
        self.smoothed = 0.0  # N, the trailing smooth_s average of the estimate

    def push(
        self,
        t: float,
        accel: FloatArray,
        u_m: float,
        wheels: tuple[float, float, float, float] | None,
        pitch: float | None = None,
    ) -> float:
        """Add one sample; the force estimate at it, N (0 with the motor off, NaN without
        wheel channels); :attr:`smoothed` is its trailing ``smooth_s`` average.

        Args:
            t: time, s.
            accel: specific force in the sensor frame, m/s^2, (3,).
            u_m: the motor command.
            wheels: (speed left, right rad/s, effort left, right N m), or None.
            pitch: fused pitch, rad (REP-103: > 0 nose down), or None (no m a_x term).
        """
        if wheels is None:
            return math.nan
        if u_m <= MOTOR_ON_LEVEL:
            if self._t_start is not None:
                self._reset_run()
            return 0.0
        p = self.params
        if self._t_start is None:
            self._t_start = t
        speed = (float(wheels[0]), float(wheels[1]))
        effort = (float(wheels[2]), float(wheels[3]))
        excess = 0.0
        for w in range(2):
            s = self._stats[w]
            tau = (1.0 - p.servo_weight) * effort[w] + p.servo_weight * s.servo_torque(speed[w])
            excess += tau - s.m_e
        force = excess / p.lever_m
        v = p.wheel_radius_m * 0.5 * (speed[0] + speed[1])
        v_free = p.wheel_radius_m * 0.5 * (self._stats[0].m_s + self._stats[1].m_s)
        force += p.drag_n_per_mps * (v_free - v)
        if p.use_accel and pitch is not None:
            c, sn = math.cos(pitch), math.sin(pitch)
            a_x = float(accel[0]) * c + float(accel[2]) * sn  # level-frame X specific force
            force -= p.mass_kg * a_x  # gravity has no level-frame X component
        self._smooth.append(force)
        smoothed = float(np.mean(self._smooth))
        since = t - self._t_start
        if since >= p.settle_s + p.learn_delay_s + p.learn_s:  # learn_s of samples learnt
            self._update_learning(t, smoothed)
        if not self._learning:
            self._pending.clear()  # the push may have begun within the delay: not free
        elif since >= p.settle_s:
            self._pending.append((speed[0], speed[1], effort[0], effort[1]))
            while len(self._pending) > self._delay:
                old = self._pending.popleft()
                for w in range(2):
                    self._stats[w].learn(old[w], old[2 + w])
        self.smoothed = smoothed
        return force

    def _update_learning(self, t: float, smoothed: float) -> None:
        """Stop learning above ``freeze_n``; resume after ``resume_s`` under half of it."""
        p = self.params
        if smoothed > p.freeze_n:
            self._learning = False
            self._t_quiet = None
        elif not self._learning:
            if smoothed < 0.5 * p.freeze_n:
                self._t_quiet = t if self._t_quiet is None else self._t_quiet
                if t - self._t_quiet >= p.resume_s:
                    self._learning = True
            else:
                self._t_quiet = None


def estimate_force(trace: ImuTrace, params: ForceObserverParams) -> FloatArray:
    """The force observer over a whole trace (causal: sample ``k`` sees samples up to
    ``k``): the smoothed push of the ridge on the robot, N, shape (N,); NaN throughout
    without wheel channels."""
    if trace.wheels is None:
        return np.full(trace.n, np.nan)
    obs = ForceObserver(trace.dt, params)
    u = np.zeros(trace.n) if trace.motor is None else np.asarray(trace.motor, dtype=float)
    pitch = None if trace.angles is None else np.asarray(trace.angles, dtype=float)[:, 1]
    out = np.empty(trace.n)
    for k in range(trace.n):
        out[k] = obs.push(
            float(trace.t[k]),
            trace.accel[k],
            float(u[k]),
            trace.wheels.sample(k),
            None if pitch is None else float(pitch[k]),
        )
    return out


def trailing_mean(x: FloatArray, n: int) -> FloatArray:
    """The trailing ``n``-sample moving average of ``x`` (the first samples average what
    there is), shape of ``x``."""
    x = np.asarray(x, dtype=float)
    c = np.cumsum(np.concatenate(([0.0], x)))
    k = np.arange(1, x.size + 1)
    lo = np.maximum(k - n, 0)
    return (c[k] - c[lo]) / (k - lo)


def smoothed_force(estimate: FloatArray, dt: float, params: ForceObserverParams) -> FloatArray:
    """The trailing ``smooth_s`` average of a force estimate (N, samples ``dt`` s apart):
    the force a user can act on, N."""
    return trailing_mean(estimate, max(1, round(params.smooth_s / dt)))
