"""Red-noise (AR(1)) significance of wavelet power (Torrence & Compo 1998, sec. 4-5).

The background is a lag-1 autoregressive process x_n = alpha x_{n-1} + z_n with the
series' variance sigma^2. Its normalised discrete Fourier spectrum (T&C eq. 16) times
sigma^2 gives the expected wavelet power at each scale (evaluated at the scale's Fourier
period as in T&C, or weighted by the daughter's energy spectrum: ``background``), and
the power at one (scale, time) is distributed as that mean times chi^2_nu / nu (T&C
eq. 18), nu = 2 for complex wavelets (Paul, Morlet) and 1 for real ones (Mexican hat).

Units: periods and dt in s; power in signal units^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.stats import chi2

from detector.spectral.wavelets import CWTResult, band_mask, expected_power, require_finite

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Degrees of freedom of one wavelet power value (T&C sec. 4; dimensionless).
_DOF_COMPLEX = 2.0
_DOF_REAL = 1.0

#: Background models: "tc" evaluates T&C eq. 16 at each scale's Fourier period (the
#: paper's method); "filtered" weights eq. 16 by each daughter wavelet's energy
#: spectrum (:func:`detector.spectral.wavelets.expected_power`), exact for stationary AR(1)
#: noise away from the edges. They agree for slowly varying spectra; for strongly red
#: noise (alpha >= 0.8) "tc" underestimates the background of the broad Paul and
#: Mexican-hat wavelets (see docs/detector.md, "Wavelets").
BACKGROUND_MODELS: tuple[str, ...] = ("tc", "filtered")


def ar1_coefficient(x: ArrayLike) -> float:
    """Lag-1 autocorrelation alpha of a series (the AR(1) coefficient), dimensionless.

    Estimator: the sample (Yule-Walker) autocorrelation at lag 1,
    ``sum_n (x_n - xbar)(x_{n+1} - xbar) / sum_n (x_n - xbar)^2``. It is biased low by
    about (1 + 4 alpha) / N for an AR(1) process, i.e. slightly anti-conservative for
    short series. Raises ValueError for non-1-D, non-finite, constant or < 3 samples.
    """
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 1:
        raise ValueError(f"ar1_coefficient: series must be 1-D, got shape {a.shape}")
    if a.size < 3:
        raise ValueError(f"ar1_coefficient: need at least 3 samples, got {a.size}")
    require_finite(a, "ar1_coefficient: ")
    d = a - a.mean()
    denom = float(d @ d)
    if denom == 0.0:
        raise ValueError("ar1_coefficient: series is constant; its autocorrelation is undefined")
    return float(d[:-1] @ d[1:]) / denom


def _check_alpha(alpha: float) -> float:
    alpha = float(alpha)
    if not (math.isfinite(alpha) and -1.0 < alpha < 1.0):
        raise ValueError(f"AR(1) coefficient alpha must lie in (-1, 1), got {alpha}")
    return alpha


def _check_level(level: float) -> float:
    level = float(level)
    if not 0.0 < level < 1.0:
        raise ValueError(f"significance level must lie in (0, 1), got {level}")
    return level


def red_noise_spectrum(alpha: float, periods: ArrayLike, dt: float) -> FloatArray:
    """Normalised AR(1) Fourier spectrum P_k at the given periods, dimensionless.

    T&C eq. 16: P_k = (1 - alpha^2) / (1 + alpha^2 - 2 alpha cos(2 pi k / N)), with
    k / N = dt / period (periods and dt in s). P = 1 for white noise (alpha = 0).
    """
    alpha = _check_alpha(alpha)
    p = np.asarray(periods, dtype=np.float64)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be positive, got {dt}")
    if not np.all(p > 0.0):
        raise ValueError("periods must all be positive")
    return _ar1_spectrum(alpha, dt / p)  # normalised frequency k / N = dt / period


def _ar1_spectrum(alpha: float, freq: FloatArray) -> FloatArray:
    """T&C eq. 16 at normalised frequency ``freq`` (cycles per sample)."""
    return (1.0 - alpha**2) / (1.0 + alpha**2 - 2.0 * alpha * np.cos(2.0 * math.pi * freq))


def _background_factors(result: CWTResult, alpha: float, background: str) -> FloatArray:
    """Expected red-noise |W|^2 / sigma^2 per scale under the chosen model, (J+1,)."""
    if background == "tc":
        return red_noise_spectrum(alpha, result.periods, result.dt)
    if background == "filtered":
        return expected_power(result, lambda f: _ar1_spectrum(alpha, f))
    raise ValueError(
        f"unknown background model {background!r}; choose one of {', '.join(BACKGROUND_MODELS)}"
    )


def _dof_min(result: CWTResult) -> float:
    return _DOF_COMPLEX if result.wavelet.is_complex else _DOF_REAL


@dataclass(frozen=True, kw_only=True)
class PowerSignificance:
    """Per-scale significance of the local wavelet power (T&C eq. 18).

    Attributes:
        threshold: power exceeded by red noise with probability 1 - level, signal
            units^2, shape (J+1,).
        background: expected red-noise power sigma^2 P_k, signal units^2, shape (J+1,).
        dof: degrees of freedom of one power value (2 complex, 1 real wavelet).
        level: the confidence level (e.g. 0.95).
        alpha: the AR(1) coefficient used.
        variance: sigma^2 used, signal units^2.
        model: the background model ("tc" or "filtered").
    """

    threshold: FloatArray
    background: FloatArray
    dof: float
    level: float
    alpha: float
    variance: float
    model: str

    def ratio(self, power: FloatArray) -> FloatArray:
        """power / threshold per (scale, time); > 1 is significant. ``power`` (J+1, N)."""
        return np.asarray(power) / self.threshold[:, np.newaxis]


def power_significance(
    result: CWTResult,
    alpha: float,
    level: float = 0.95,
    *,
    variance: float | None = None,
    background: str = "tc",
) -> PowerSignificance:
    """Red-noise significance threshold of |W|^2 at every scale (T&C eqs. 16-18).

    Args:
        result: the transform.
        alpha: lag-1 autocorrelation of the background (e.g. :func:`ar1_coefficient`).
        level: confidence level in (0, 1).
        variance: sigma^2, signal units^2 (default: the variance of the transformed series).
        background: "tc" (T&C eq. 16 at the Fourier period) or "filtered"
            (see ``BACKGROUND_MODELS``).
    """
    alpha = _check_alpha(alpha)
    level = _check_level(level)
    sigma2 = result.variance if variance is None else float(variance)
    mean = sigma2 * _background_factors(result, alpha, background)
    dof = _dof_min(result)
    threshold = mean * chi2.ppf(level, dof) / dof  # T&C eq. 18
    return PowerSignificance(
        threshold=threshold,
        background=mean,
        dof=dof,
        level=level,
        alpha=alpha,
        variance=sigma2,
        model=background,
    )


@dataclass(frozen=True, kw_only=True)
class ScaleAverageSignificance:
    """Significance of the scale-averaged power over a period band (T&C eqs. 25-28).

    Attributes:
        threshold: Wbar^2 exceeded by red noise with probability 1 - level, signal units^2.
        background: expected red-noise Wbar^2, signal units^2.
        dof: degrees of freedom nu of the scale average (T&C eq. 28).
        n_scales: number of scales averaged, n_a.
        s_avg: S_avg = 1 / sum_j (1 / s_j), s (T&C eq. 25).
        s_mid: geometric mid-scale of the band, s.
        band: the period band (p_min, p_max), s.
        level: the confidence level.
        alpha: the AR(1) coefficient used.
        variance: sigma^2 used, signal units^2.
        model: the background model ("tc" or "filtered").
    """

    threshold: float
    background: float
    dof: float
    n_scales: int
    s_avg: float
    s_mid: float
    band: tuple[float, float]
    level: float
    alpha: float
    variance: float
    model: str


def scale_average_significance(
    result: CWTResult,
    alpha: float,
    band: tuple[float, float],
    level: float = 0.95,
    *,
    variance: float | None = None,
    background: str = "tc",
) -> ScaleAverageSignificance:
    """Red-noise significance of the scale-averaged power over ``band`` (T&C sec. 5b).

    The scale average (:func:`detector.spectral.wavelets.scale_average`, T&C eq. 24) of red noise
    is distributed as (dj dt / (C_delta S_avg)) sigma^2 Pbar chi^2_nu / nu (T&C eq. 26)
    with Pbar = S_avg sum_j P_j / s_j (eq. 27) and
    nu = nu_min n_a S_avg / S_mid sqrt(1 + (n_a dj / dj0)^2) (eq. 28), dj0 from T&C
    Table 2 and nu_min the per-value dof (2 complex, 1 real), as in T&C's own code.
    The chi^2 form with this nu is an empirical approximation (T&C sec. 5b).

    Args:
        result: the transform.
        alpha: lag-1 autocorrelation of the background.
        band: (p_min, p_max) Fourier-period band, s.
        level: confidence level in (0, 1).
        variance: sigma^2, signal units^2 (default: the series variance).
        background: "tc" (T&C eq. 16 at the Fourier period) or "filtered"
            (see ``BACKGROUND_MODELS``); it supplies the P_j of eq. 27.
    """
    alpha = _check_alpha(alpha)
    level = _check_level(level)
    sigma2 = result.variance if variance is None else float(variance)
    factors = _background_factors(result, alpha, background)
    mask = band_mask(result, band)
    scales = result.scales[mask]
    n_a = int(mask.sum())
    s_avg = 1.0 / float(np.sum(1.0 / scales))  # T&C eq. 25
    s_mid = math.sqrt(float(scales[0]) * float(scales[-1]))  # s0 2^(0.5 (j1 + j2) dj)
    dj = result.dj
    dof_min = _dof_min(result)
    dof = dof_min * n_a * s_avg / s_mid * math.sqrt(1.0 + (n_a * dj / result.wavelet.dj0) ** 2)
    # T&C eq. 28
    p_bar = s_avg * float(np.sum(factors[mask] / scales))  # T&C eq. 27
    scale_factor = dj * result.dt / (result.wavelet.c_delta * s_avg)
    mean = sigma2 * scale_factor * p_bar
    threshold = mean * chi2.ppf(level, dof) / dof  # T&C eq. 26
    return ScaleAverageSignificance(
        threshold=float(threshold),
        background=float(mean),
        dof=float(dof),
        n_scales=n_a,
        s_avg=s_avg,
        s_mid=s_mid,
        band=(float(band[0]), float(band[1])),
        level=level,
        alpha=alpha,
        variance=sigma2,
        model=background,
    )


@dataclass(frozen=True, kw_only=True)
class TimeAverageSignificance:
    """Significance of the time-averaged (global) wavelet power (T&C eqs. 22-23).

    Attributes:
        threshold: time-averaged power exceeded by red noise with probability
            1 - level, signal units^2, shape (J+1,).
        background: expected red-noise power sigma^2 P_k, signal units^2, shape (J+1,).
        dof: degrees of freedom per scale (T&C eq. 23), shape (J+1,).
        n_avg: number of time samples averaged, n_a.
        level: the confidence level.
        alpha: the AR(1) coefficient used.
        variance: sigma^2 used, signal units^2.
        model: the background model ("tc" or "filtered").
    """

    threshold: FloatArray
    background: FloatArray
    dof: FloatArray
    n_avg: int
    level: float
    alpha: float
    variance: float
    model: str


def time_average_significance(
    result: CWTResult,
    alpha: float,
    n_avg: int | None = None,
    level: float = 0.95,
    *,
    variance: float | None = None,
    background: str = "tc",
) -> TimeAverageSignificance:
    """Red-noise significance of power averaged over ``n_avg`` time samples (T&C sec. 5a).

    nu = nu_min sqrt(1 + (n_a dt / (gamma s))^2), at least nu_min (T&C eq. 23), with the
    time-decorrelation factor gamma from T&C Table 2. ``n_avg`` defaults to N (the
    global wavelet spectrum, T&C eq. 22). ``background`` as in :func:`power_significance`.
    """
    alpha = _check_alpha(alpha)
    level = _check_level(level)
    n_a = result.n if n_avg is None else int(n_avg)
    if n_a < 1:
        raise ValueError(f"n_avg must be >= 1, got {n_avg}")
    sigma2 = result.variance if variance is None else float(variance)
    dof_min = _dof_min(result)
    dof = dof_min * np.sqrt(1.0 + (n_a * result.dt / (result.wavelet.gamma * result.scales)) ** 2)
    dof = np.maximum(dof, dof_min)  # T&C eq. 23
    mean = sigma2 * _background_factors(result, alpha, background)
    threshold = mean * chi2.ppf(level, dof) / dof  # T&C eq. 23 with eq. 18
    return TimeAverageSignificance(
        threshold=threshold,
        background=mean,
        dof=dof,
        n_avg=n_a,
        level=level,
        alpha=alpha,
        variance=sigma2,
        model=background,
    )
