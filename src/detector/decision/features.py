"""Causal window features of the IMU stream around a soft-ridge contact.

What a soft ridge does to the robot (measured on simulated trials, docs/detector.md):
the front float rides up (nose-up pitch, seen by the gyro's pitch rate and as gravity on
X': 5 degrees nose-up is +0.85 m/s^2), the robot decelerates, and the star-wheel lobe
rocking (1.1-1.33 Hz, +-0.15 rad) changes or stops.  The lobe rocking is periodic, so
every feature compares a *recent* window with a *baseline* window of the same motor-on
run that ends ``baseline_gap_s`` before now and spans about two lobe periods: the
periodic part averages out of both and only a change of state remains.

Features (``FEATURE_NAMES``, in this order), at every sample while the baseline exists:

* ``dx_<w>``: mean X' specific force over the last w s minus its baseline mean, m/s^2
  (nose-up and deceleration);
* ``dz_<w>``: the same for Z', m/s^2;
* ``dpitch_<w>``: mean gyro-integrated pitch over the last w s minus its baseline mean,
  rad (theta > 0 nose down, so a nose-up climb is negative);
* ``lgyro_<w>``: log of the gyro pitch-rate RMS (about its window mean) over the last w s
  over the baseline's, 1 (the lobe rocking stops: negative);
* ``lx_<w>``: the same for X', 1.

Everything uses past samples only (sensor frame, SI units).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from detector.estimation.model import FloatArray
from detector.trace import MOTOR_ON_LEVEL

_RMS_FLOOR = 1e-6  # SI, floor of an RMS before the log ratio (a constant signal)


@dataclass(frozen=True, kw_only=True)
class FeatureParams:
    """Windows of the causal features (lengths in s)."""

    recent_s: tuple[float, ...] = (0.5, 1.0)  # s, recent windows; ~half and one lobe period
    baseline_s: float = 2.0  # s, baseline length: about two lobe periods [design, 1.1 Hz]
    baseline_gap_s: float = 1.0  # s, baseline ends this long before now: covers recent_s
    start_skip_s: float = 0.5  # s, drive start transient left out of the baseline [design]
    min_baseline_s: float = 0.5  # s, shortest baseline before features exist [design]
    comb_s: tuple[float, ...] = (0.25, 0.5)  # s, windows of the lobe-template residuals
    lobe_period_s: tuple[float, float] = (0.6, 1.3)  # s, search range of the lobe period
    # ^ [design]: 1.1-1.33 Hz nominal lobe rocking, +-15 % motor speed, margin
    comb_cycles: int = 2  # 1, past lobe periods averaged into the template [design]

    def __post_init__(self) -> None:
        if not self.recent_s or min(self.recent_s) <= 0.0:
            raise ValueError(f"FeatureParams.recent_s must be positive, got {self.recent_s}")
        if self.baseline_gap_s < max(self.recent_s):
            raise ValueError("FeatureParams.baseline_gap_s must cover the longest recent window")
        if not (0.0 < self.min_baseline_s <= self.baseline_s):
            raise ValueError("FeatureParams.min_baseline_s must be in (0, baseline_s]")


def feature_names(params: FeatureParams) -> tuple[str, ...]:
    """Names of the features :class:`WindowFeatures` computes, in order."""
    names: list[str] = []
    for kind in ("dx", "dz", "dpitch", "lgyro", "lx"):
        names.extend(f"{kind}_{w:g}" for w in params.recent_s)
    for kind in ("rx", "rz", "rpitch", "rgyro"):
        names.extend(f"{kind}_{w:g}" for w in params.comb_s)
    return tuple(names)


def _rms(x: FloatArray) -> float:
    return max(float(np.std(x)), _RMS_FLOOR)


def lobe_period(rate: FloatArray, lags: range) -> int:
    """The lag (samples) in ``lags`` that maximises the normalised autocorrelation of ``rate``.

    ``rate`` is the gyro pitch rate over the baseline (rad/s); the star-wheel rocking makes
    it periodic with the lobe period.  Lags that leave fewer than two overlapping samples
    are skipped; returns the largest lag of ``lags`` when none fits.
    """
    x = rate - np.mean(rate)
    n = x.size
    lo, hi = lags.start, min(lags.stop, n - 1)
    if hi <= lo:
        return lags.stop - 1
    full = np.correlate(x, x, mode="full")[n - 1 + lo : n - 1 + hi]  # sum x[k+lag] x[k]
    c2 = np.concatenate(([0.0], np.cumsum(x * x)))
    lag = np.arange(lo, hi)
    tail = c2[n] - c2[lag]  # sum of x[lag:]^2
    head = c2[n - lag]  # sum of x[:-lag]^2
    r = full / np.sqrt(np.maximum(tail * head, _RMS_FLOOR))
    return int(lag[int(np.argmax(r))])


class WindowFeatures:
    """Causal feature extractor: one sample per :meth:`push`.

    The baseline belongs to the current motor-on run: it starts ``start_skip_s`` after
    motor start and is ``baseline_s`` long at most, ending ``baseline_gap_s`` before now.
    The lobe period T is re-estimated at every sample from the baseline's gyro rate
    (:func:`lobe_period`); the template of a signal at t is the mean of its values at
    t - T, ..., t - ``comb_cycles`` T, and the ``r*`` features are the recent means of
    the residual (signal minus template): the periodic lobe part cancels without a lag.
    Features are None while the motor is off or the baseline is shorter than
    ``min_baseline_s``.  History: one (4, 2 n_keep) buffer of X', Z', gyro rate and pitch,
    shifted down when full (no per-sample allocation of the history).
    """

    def __init__(self, dt: float, params: FeatureParams | None = None) -> None:
        self.params = params if params is not None else FeatureParams()
        self.names = feature_names(self.params)
        p = self.params
        self._dt = dt
        self._n_recent = [max(2, round(w / dt)) for w in p.recent_s]
        self._n_comb = [max(2, round(w / dt)) for w in p.comb_s]
        self._n_gap = max(self._n_recent[-1], round(p.baseline_gap_s / dt))
        self._n_base = max(2, round(p.baseline_s / dt))
        self._n_min = max(2, round(p.min_baseline_s / dt))
        self._n_skip = round(p.start_skip_s / dt)
        lag_lo = max(1, round(p.lobe_period_s[0] / dt))
        self._lags = range(lag_lo, round(p.lobe_period_s[1] / dt) + 1)
        self._n_keep = max(
            self._n_gap + self._n_base, p.comb_cycles * self._lags.stop + max(self._n_comb)
        )
        self._buf = np.zeros((4, 2 * self._n_keep))  # rows: X', Z', gyro rate, pitch
        self._end = 0  # samples in the buffer
        self._theta = 0.0  # rad, gyro-integrated pitch since the first sample
        self._n_on = 0  # samples since motor start (0: motor off)
        self.period_s = math.nan  # s, the latest lobe-period estimate

    @property
    def armed(self) -> bool:
        """True when the baseline is long enough for features."""
        return self._n_on - self._n_skip - self._n_gap >= self._n_min

    def _append(self, x: float, z: float, rate: float) -> None:
        if self._end == self._buf.shape[1]:
            self._buf[:, : self._n_keep] = self._buf[:, self._end - self._n_keep : self._end]
            self._end = self._n_keep
        self._theta += rate * self._dt
        self._buf[:, self._end] = (x, z, rate, self._theta)
        self._end += 1

    def push(self, accel: FloatArray, gyro: FloatArray, u_m: float) -> FloatArray | None:
        """Add one sample (accel m/s^2, gyro rad/s, sensor frame, (3,)); the features or None."""
        self._append(float(accel[0]), float(accel[2]), float(gyro[1]))
        self._n_on = self._n_on + 1 if u_m > MOTOR_ON_LEVEL else 0
        if not self.armed:
            return None
        n = self._end
        S = self._buf
        n_base = min(self._n_base, self._n_on - self._n_skip - self._n_gap)
        base = S[:, n - self._n_gap - n_base : n - self._n_gap]
        b_mean = base.mean(axis=1)
        b_rms = np.maximum(base.std(axis=1), _RMS_FLOOR)
        means = [S[(0, 1, 3), n - k : n].mean(axis=1) - b_mean[[0, 1, 3]] for k in self._n_recent]
        rms = [np.maximum(S[(2, 0), n - k : n].std(axis=1), _RMS_FLOOR) for k in self._n_recent]
        out = np.empty(len(self.names))
        m = len(self._n_recent)
        for j, row in enumerate((0, 1, 2)):  # dx, dz, dpitch (rows X', Z', pitch of means)
            out[j * m : (j + 1) * m] = [v[row] for v in means]
        out[3 * m : 4 * m] = [math.log(v[0] / b_rms[2]) for v in rms]  # lgyro
        out[4 * m : 5 * m] = [math.log(v[1] / b_rms[0]) for v in rms]  # lx
        out[5 * m :] = self._template_residuals(n, base[2], b_rms[2])
        return out

    def _template_residuals(self, n: int, g_base: FloatArray, g_rms_b: float) -> FloatArray:
        """Recent means of signal minus its lobe template (X', Z', pitch), then the gyro's
        residual RMS over the baseline gyro RMS (log); the current run's samples only."""
        lag = lobe_period(g_base, self._lags)
        self.period_s = lag * self._dt
        cycles = max(1, min(self.params.comb_cycles, (self._n_on - max(self._n_comb)) // lag))
        S = self._buf
        c = len(self._n_comb)
        out = np.empty(4 * c)
        for i, k in enumerate(self._n_comb):
            template = sum(S[:, n - k - j * lag : n - j * lag] for j in range(1, cycles + 1))
            resid = S[:, n - k : n] - template / cycles
            r = resid.mean(axis=1)
            out[[i, c + i, 2 * c + i]] = r[[0, 1, 3]]
            out[3 * c + i] = math.log(max(float(resid[2].std()), _RMS_FLOOR) / g_rms_b)
        return out
