"""Fast online collision detector: logistic regression over causal window features.

Method ``"logistic"`` of :mod:`detector.pipeline`.  At every sample the
:class:`~detector.decision.features.WindowFeatures` of the IMU stream (lobe-cancelling baseline
differences and lobe-template residuals of X', Z', the gyro pitch rate and the
gyro-integrated pitch) are standardised and combined linearly into the log-odds of "a
ridge contact began within the last second":

    p = 1 / (1 + exp(-(w . (f - mean) / std + bias)))

An alarm is raised when p >= ``p_on`` for ``n_confirm`` consecutive samples while the
features exist (motor on, baseline long enough).  The collision-time estimate is the
alarm time minus ``lag_s`` (the median decision latency on the training trials).  After
an alarm the detector re-arms only once p has stayed below ``p_off`` for ``rearm_s``
(or the motor was switched off): a robot resting against the ridge is one collision.

The weights are fitted by :func:`fit_standardised_logistic` (L2-regularised maximum likelihood,
``scipy.optimize.minimize``) on simulated training trials (``experiments/tune_detector.py``);
the shipped values live in the detector profile.  Strictly causal: each decision uses
samples up to the current one only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize
from scipy.special import expit

from detector.decision import Detection
from detector.decision.baselines import CausalDetectorBase, check_ranges
from detector.decision.features import FeatureParams, WindowFeatures, feature_names
from detector.estimation.model import FloatArray, ModelParams
from detector.spectral.wavelets import DEFAULT_WAVELET
from detector.trace import MOTOR_ON_LEVEL


@dataclass(frozen=True, kw_only=True)
class LogisticParams:
    """Classifier weights and the alarm logic (weights: fitted; the rest: tuned).

    The code defaults carry no trained weights (a zero weight vector never alarms); a
    profile supplies them (``experiments/tune_detector.py``).
    """

    feature_names: tuple[str, ...] = ()  # names the weights belong to, in order
    mean: tuple[float, ...] = ()  # SI, feature means on the training samples
    std: tuple[float, ...] = ()  # SI, feature standard deviations on the training samples
    weights: tuple[float, ...] = ()  # 1, log-odds per standardised feature; fitted
    bias: float = -math.inf  # 1, log-odds offset; fitted (-inf: never alarms)
    p_on: float = 0.5  # 1, alarm probability threshold; tuned
    n_confirm: int = 1  # samples, consecutive samples above p_on; tuned
    p_off: float = 0.2  # 1, re-arm threshold; tuned
    rearm_s: float = 6.0  # s, p below p_off this long re-arms the detector; tuned
    lag_s: float = 0.3  # s, alarm time minus contact time (median on training); tuned

    def __post_init__(self) -> None:
        n = len(self.weights)
        if not (len(self.feature_names) == len(self.mean) == len(self.std) == n):
            raise ValueError(
                "LogisticParams: feature_names, mean, std and weights differ in length"
            )
        if not (0.0 < self.p_off <= self.p_on < 1.0):
            raise ValueError(
                f"LogisticParams needs 0 < p_off <= p_on < 1, got {self.p_off}, {self.p_on}"
            )
        if self.n_confirm < 1:
            raise ValueError(f"LogisticParams.n_confirm must be >= 1, got {self.n_confirm}")
        check_ranges(self, nonnegative=("rearm_s", "lag_s"))
        if not all(math.isfinite(s) and s > 0.0 for s in self.std):
            raise ValueError("LogisticParams.std must be finite and > 0")


def fit_standardised_logistic(
    features: FloatArray, labels: FloatArray, *, l2: float = 1e-2
) -> tuple[FloatArray, FloatArray, FloatArray, float]:
    """L2-regularised logistic regression on standardised features.

    L2 convention: it minimises the *mean* log-loss plus ``l2 |w|^2`` (the profile's
    logistic ``l2`` is in this convention); the toolkit's :func:`detector.stats.fit_logistic`
    minimises the summed log-loss plus ``l2 / 2 |w|^2`` and is kept apart on purpose (the
    reason in :mod:`detector.stats`).

    Args:
        features: (n, d) feature rows (SI units of :mod:`detector.decision.features`).
        labels: (n,) 0 or 1.
        l2: penalty on the squared weights (standardised units), 1.

    Returns:
        (mean, std, weights, bias) with ``p = expit(((f - mean) / std) @ weights + bias)``.
    """
    X = np.asarray(features, dtype=float)
    y = np.asarray(labels, dtype=float)
    mean = X.mean(axis=0)
    std = np.maximum(X.std(axis=0), 1e-12)
    Z = (X - mean) / std
    n = len(y)

    def loss(w: FloatArray) -> tuple[float, FloatArray]:
        s = Z @ w[1:] + w[0]
        r = expit(s) - y
        value = float(np.mean(np.logaddexp(0.0, s) - y * s) + l2 * np.sum(w[1:] ** 2))
        grad = np.concatenate([[np.mean(r)], Z.T @ r / n + 2.0 * l2 * w[1:]])
        return value, grad

    res = minimize(loss, np.zeros(Z.shape[1] + 1), jac=True, method="L-BFGS-B")
    return mean, std, res.x[1:], float(res.x[0])


class AlarmLogic:
    """The alarm state machine of :class:`OnlineLogistic` (also used by the tuning on
    precomputed probabilities, so both apply the same rule)."""

    def __init__(self, dt: float, params: LogisticParams) -> None:
        self.params = params
        self._dt = dt
        self._above = 0  # consecutive samples with p >= p_on
        self._armed = True
        self._below_s = 0.0  # s, time p has stayed below p_off since the last alarm

    def update(self, t: float, probability: float | None, u_m: float) -> Detection | None:
        """The detection decided at ``t`` (s) given p (None: no features yet), or None."""
        p = self.params
        if u_m <= MOTOR_ON_LEVEL:
            self._armed = True  # a new motor-on run: a new approach
        if probability is None:
            self._above = 0
            return None
        self._above = self._above + 1 if probability >= p.p_on else 0
        if not self._armed:
            self._below_s = self._below_s + self._dt if probability < p.p_off else 0.0
            self._armed = self._below_s >= p.rearm_s
            return None
        if self._above < p.n_confirm:
            return None
        self._armed, self._below_s = False, 0.0
        return Detection(t_collision_s=t - p.lag_s, t_decision_s=t, strength=probability)


def probability(features: FloatArray, params: LogisticParams) -> FloatArray:
    """p(contact within the last second) for feature rows (..., d), 1."""
    mean = np.array(params.mean, dtype=float)
    std = np.array(params.std, dtype=float)
    w = np.array(params.weights, dtype=float)
    return expit(((np.asarray(features, dtype=float) - mean) / std) @ w + params.bias)


class LogisticDecision:
    """The decision of both logistic methods on a feature vector: its probability under
    ``params`` and the alarm logic (:class:`AlarmLogic`); the feature windows are each
    method's own (``logistic``: IMU windows, ``wheel-logistic``: wheel residuals).

    ``names``: the feature names those windows make; ValueError with ``retune`` when the
    fitted weights name other features.
    """

    def __init__(
        self, dt: float, params: LogisticParams, names: tuple[str, ...], retune: str
    ) -> None:
        if params.weights and tuple(params.feature_names) != names:
            raise ValueError(retune)
        self.params = params
        self._alarm = AlarmLogic(dt, params)
        self.features: FloatArray | None = None  # the latest feature vector (None: not armed)
        self.probability = 0.0  # the latest p(contact within the last second)

    def decide(self, t: float, f: FloatArray | None, u_m: float) -> list[Detection]:
        """The detections at sample time ``t`` s given its feature vector ``f`` (None:
        not armed) and motor command ``u_m``."""
        self.features = f
        p = None
        if f is not None and self.params.weights:
            p = float(probability(f, self.params))
        self.probability = 0.0 if p is None else p
        det = self._alarm.update(t, p, u_m)
        return [] if det is None else [det]


class OnlineLogistic(LogisticDecision):
    """The causal logistic detector (one IMU sample per :meth:`push`)."""

    def __init__(self, dt: float, params: LogisticParams, features: FeatureParams) -> None:
        super().__init__(
            dt,
            params,
            feature_names(features),
            "LogisticParams were fitted on other features than FeatureParams make: "
            "re-tune the profile (experiments/tune_detector.py)",
        )
        self._features = WindowFeatures(dt, features)

    def push(self, t: float, accel: FloatArray, gyro: FloatArray, u_m: float) -> list[Detection]:
        """Add one sample (t s; accel m/s^2 and gyro rad/s in the sensor frame, (3,))."""
        return self.decide(t, self._features.push(accel, gyro, u_m), u_m)


class LogisticDetector(CausalDetectorBase):
    """Detector protocol wrapper (offline = the online detector over the whole trace).

    Subclasses name their own feature parameters (``feature_params``) and online
    detector (``online_type``, built as ``online_type(dt, params, features)``).
    """

    name = "logistic"
    feature_params: type = FeatureParams
    online_type: type = OnlineLogistic

    def __init__(
        self,
        *,
        params: LogisticParams | None = None,
        features: object | None = None,
        model: ModelParams | None = None,
        wavelet: str = DEFAULT_WAVELET,
        use_gyro: bool = False,
    ) -> None:
        super().__init__(model=model, wavelet=wavelet, use_gyro=use_gyro)
        self.params = params if params is not None else LogisticParams()
        self.features = features if features is not None else self.feature_params()

    def online(self, dt: float) -> LogisticDecision:
        """A fresh causal detector."""
        return self.online_type(dt, self.params, self.features)
