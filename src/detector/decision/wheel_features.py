"""Causal wheel-aware features: IMU and wheel channels with the lobe-phase pattern removed.

Each star wheel has ``lobes`` lobes, so the robot's pitch rocking, its X' and Z' specific
force and the motors' effort and speed repeat with the wheel angle: the encoder's angle
*is* the lobe phase.  :class:`LobeBaseline` learns that pattern from the run's own free
driving, as a harmonic series in the phase (exponentially forgetting recursive least
squares, one shared regressor for every signal), and predicts each signal sample by
sample from the phase alone; the residual (signal minus prediction) is what a ridge adds.

A sample enters the baseline only ``gap_s`` after it was taken, so a contact's first
``gap_s`` is never learnt as free driving.  The phase comes from the encoder speeds
integrated over the sample interval (the encoder position: count differences summed),
as a plug-in receives them (``(speed_left, speed_right, effort_left, effort_right)``).

Features (:func:`wheel_feature_names`, in this order), at every sample once the baseline
has learnt ``min_learn_s`` of the run:

* ``<signal>_<w>``: the mean residual of ``signal`` over the last w s, SI units, for the
  signals ``pitch`` (gyro-integrated, rad, theta > 0 nose down), ``ax`` and ``az``
  (m/s^2), ``gyro`` (rad/s), ``effort`` (sum of both wheels, N m) and ``speed`` (mean of
  both wheels, rad/s); the ridge's load shows as effort up and speed down.

Frames: the IMU's sensor frame; each wheel's angle about its own axle (positive forward).
Strictly causal: a feature at sample k uses samples up to k only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from detector.estimation.model import FloatArray
from detector.trace import MOTOR_ON_LEVEL

#: The residual signals, in the order of the features.
WHEEL_SIGNALS = ("pitch", "ax", "az", "gyro", "effort", "speed")


@dataclass(frozen=True, kw_only=True)
class WheelFeatureParams:
    """The lobe-phase baseline and the feature windows (lengths in s)."""

    lobes: int = 8  # 1, lobes per star wheel [design: models/robot.xml, 8 lobes]
    cycle_lobes: int = 1  # 1, lobes per phase cycle (2: the every-other-lobe pattern too)
    harmonics: tuple[int, ...] = (1, 2)  # 1, harmonics of the phase cycle fitted; tuned
    tau_s: float = 2.0  # s, forgetting time constant of the baseline fit; tuned
    # 1, prior variance of the harmonic weights over the residual noise's (ridge
    # shrinkage: with a fraction of a cycle learnt the baseline stays near the mean)
    prior_var: float = 0.1  # tuned
    mean_prior_var: float = 1e4  # 1, the same for the mean (a weak prior)
    gap_s: float = 0.6  # s, a sample enters the baseline this long after it was taken
    start_skip_s: float = 0.3  # s, drive start transient kept out of the baseline [design]
    min_learn_s: float = 0.5  # s, free driving learnt before features exist [design]
    windows_s: tuple[float, ...] = (0.15, 0.3, 0.6)  # s, residual means; <= gap_s

    def __post_init__(self) -> None:
        if self.lobes < 1 or self.cycle_lobes < 1:
            raise ValueError("WheelFeatureParams.lobes and cycle_lobes must be >= 1")
        if not self.harmonics or min(self.harmonics) < 1:
            raise ValueError(f"WheelFeatureParams.harmonics must be >= 1, got {self.harmonics}")
        if not self.windows_s or min(self.windows_s) <= 0.0:
            raise ValueError(f"WheelFeatureParams.windows_s must be > 0, got {self.windows_s}")
        if max(self.windows_s) > self.gap_s:
            raise ValueError("WheelFeatureParams.gap_s must cover the longest window")
        for name in ("tau_s", "prior_var", "mean_prior_var", "min_learn_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"WheelFeatureParams.{name} must be finite and > 0, got {value}")
        if not (math.isfinite(self.start_skip_s) and self.start_skip_s >= 0.0):
            raise ValueError("WheelFeatureParams.start_skip_s must be finite and >= 0")

    @property
    def cycle_rad(self) -> float:
        """Wheel angle of one phase cycle, rad."""
        return 2.0 * math.pi * self.cycle_lobes / self.lobes


def wheel_feature_names(params: WheelFeatureParams) -> tuple[str, ...]:
    """Names of the features :class:`WheelFeatures` computes, in order."""
    return tuple(f"{s}_{w:g}" for s in WHEEL_SIGNALS for w in params.windows_s)


def phase_regressor(angle: float, params: WheelFeatureParams) -> FloatArray:
    """The baseline's regressor at wheel angle ``angle`` (rad): 1, then cos and sin of each
    harmonic of the phase cycle, shape (1 + 2 len(harmonics),)."""
    phi = 2.0 * math.pi * angle / params.cycle_rad
    out = [1.0]
    for h in params.harmonics:
        out.extend((math.cos(h * phi), math.sin(h * phi)))
    return np.array(out)


class LobeBaseline:
    """Phase-locked baseline of several signals: exponentially forgetting RLS on
    :func:`phase_regressor` (one gain for every signal, so one update per sample).

    Args:
        n_signals: how many signals share the regressor.
        params: the harmonics, the forgetting time constant and the prior.
        dt: sample interval, s (sets the forgetting factor exp(-dt / tau_s)).
    """

    def __init__(self, n_signals: int, params: WheelFeatureParams, dt: float) -> None:
        self.params = params
        d = 1 + 2 * len(params.harmonics)
        self._lam = math.exp(-dt / params.tau_s)
        self._P0 = np.diag([params.mean_prior_var] + [params.prior_var] * (d - 1))
        self._P = self._P0.copy()
        self.weights = np.zeros((d, n_signals))  # harmonic weights per signal (SI)
        self.n_learnt = 0  # samples learnt

    def reset(self) -> None:
        """Forget everything learnt (a new motor-on run)."""
        self._P = self._P0.copy()
        self.weights[:] = 0.0
        self.n_learnt = 0

    def predict(self, angle: float) -> FloatArray:
        """The signals predicted at wheel angle ``angle`` (rad), shape (n_signals,)."""
        return phase_regressor(angle, self.params) @ self.weights

    def learn(self, angle: float, values: FloatArray) -> None:
        """Learn one sample: the signals ``values`` (n_signals,) seen at ``angle`` (rad)."""
        x = phase_regressor(angle, self.params)
        Px = self._P @ x
        gain = Px / (self._lam + x @ Px)
        err = np.asarray(values, dtype=float) - x @ self.weights
        self.weights += np.outer(gain, err)
        self._P = (self._P - np.outer(gain, Px)) / self._lam
        self.n_learnt += 1


class WheelFeatures:
    """Causal wheel-aware feature extractor: one sample per :meth:`push`.

    The baseline belongs to the current motor-on run (it is reset at motor start); the
    samples from ``start_skip_s`` after motor start on enter it ``gap_s`` after they were
    taken.  Features are None while the motor is off or fewer than ``min_learn_s`` of
    samples were learnt.
    """

    def __init__(self, dt: float, params: WheelFeatureParams | None = None) -> None:
        self.params = params if params is not None else WheelFeatureParams()
        p = self.params
        self.names = wheel_feature_names(p)
        self._dt = dt
        self._n_win = [max(1, round(w / dt)) for w in p.windows_s]
        self._n_gap = max(max(self._n_win), round(p.gap_s / dt))
        self._n_skip = round(p.start_skip_s / dt)
        self._n_min = max(1, round(p.min_learn_s / dt))
        n = len(WHEEL_SIGNALS)
        self._baseline = LobeBaseline(n, p, dt)
        self._keep = self._n_gap + 1
        self._values = np.zeros((self._keep, n))  # ring buffers of the last samples
        self._angles = np.zeros(self._keep)
        self._resid = np.zeros((self._keep, n))
        self._k = 0  # samples pushed
        self._n_on = 0  # samples since motor start (0: motor off)
        self._theta = 0.0  # rad, gyro-integrated pitch
        self._angle = 0.0  # rad, mean wheel angle from the integrated encoder speeds

    @property
    def armed(self) -> bool:
        """True when the baseline has learnt enough of the run for features."""
        return self._n_on > 0 and self._baseline.n_learnt >= self._n_min

    def push(
        self,
        accel: FloatArray,
        gyro: FloatArray,
        u_m: float,
        wheels: tuple[float, float, float, float],
    ) -> FloatArray | None:
        """Add one sample (accel m/s^2, gyro rad/s, sensor frame, (3,); u_m; wheels
        ``(speed_left, speed_right, effort_left, effort_right)``, rad/s and N m); the
        features or None."""
        v_l, v_r, e_l, e_r = (float(w) for w in wheels)
        rate = float(gyro[1])
        self._theta += rate * self._dt
        self._angle += 0.5 * (v_l + v_r) * self._dt
        values = np.array(
            (self._theta, float(accel[0]), float(accel[2]), rate, e_l + e_r, 0.5 * (v_l + v_r))
        )
        if u_m > MOTOR_ON_LEVEL:
            if self._n_on == 0:
                self._baseline.reset()
            self._n_on += 1
        else:
            self._n_on = 0
        i = self._k % self._keep
        self._values[i] = values
        self._angles[i] = self._angle
        self._k += 1
        if self._n_on == 0:
            return None
        # the sample taken gap samples ago enters the baseline (when past the start skip)
        if self._n_on - self._n_gap > self._n_skip:
            j = (self._k - 1 - self._n_gap) % self._keep
            self._baseline.learn(self._angles[j], self._values[j])
        self._resid[i] = values - self._baseline.predict(self._angle)
        if not self.armed:
            return None
        n_ready = min(self._n_on, self._keep)
        out = np.empty(len(self.names))
        m = len(self._n_win)
        idx = (self._k - 1 - np.arange(max(self._n_win))) % self._keep
        recent = self._resid[idx]  # newest first
        for w, k in enumerate(self._n_win):
            out[w::m] = recent[: min(k, n_ready)].mean(axis=0)
        return out
