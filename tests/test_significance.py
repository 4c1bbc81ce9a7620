"""Tests of detector.spectral.significance: AR(1) red-noise significance (T&C sec. 4-5)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import lfilter
from scipy.stats import chi2

from detector.spectral.significance import (
    ar1_coefficient,
    power_significance,
    red_noise_spectrum,
    scale_average_significance,
    time_average_significance,
)
from detector.spectral.wavelets import (
    MexicanHat,
    Morlet,
    MotherWavelet,
    Paul,
    band_in_coi,
    band_mask,
    cwt,
    in_coi,
    scale_average,
)

DT = 0.05  # s
MOTHERS: tuple[MotherWavelet, ...] = (Paul(), Morlet(), MexicanHat())
MOTHER_IDS = [m.name for m in MOTHERS]
# AR(1) coefficient of the test noise: clearly red (P_k varies by a factor of 9 between
# the lowest and the Nyquist frequency) yet inside the range where T&C's point
# evaluation of eq. 16 at the wavelet's Fourier period is accurate for all three
# mothers (at alpha = 0.8 the broad Paul and Mexican-hat wavelets see up to 10 %
# exceedances in the 0-1 s band; see docs/detector.md, "Wavelets").
ALPHA = 0.5
N_SAMPLES = 4096
N_SERIES = 8
BURN_IN = 200  # samples discarded so the AR(1) recursion forgets its zero start


def _red_noise(rng: np.random.Generator, alpha: float, n: int) -> np.ndarray:
    """AR(1) series x_n = alpha x_{n-1} + z_n, z_n ~ N(0, 1)."""
    z = rng.standard_normal(n + BURN_IN)
    return lfilter([1.0], [1.0, -alpha], z)[BURN_IN:]


def test_ar1_coefficient_recovers_alpha(rng: np.random.Generator) -> None:
    for alpha in (0.0, 0.5, 0.9):
        x = _red_noise(rng, alpha, 20_000)
        # standard error sqrt((1 - alpha^2) / N) <= 0.007; the estimator's bias is
        # about -(1 + 4 alpha) / N <= 0.0003
        assert ar1_coefficient(x) == pytest.approx(alpha, abs=0.025)


@pytest.mark.parametrize(
    ("x", "message"),
    [
        (np.zeros((4, 4)), "must be 1-D"),
        (np.array([1.0, 2.0]), "at least 3 samples"),
        (np.array([1.0, np.nan, 2.0, 3.0]), r"non-finite value \(nan\) at index 1"),
        (np.full(10, 3.0), "constant"),
    ],
)
def test_ar1_coefficient_bad_input(x: np.ndarray, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ar1_coefficient(x)


def test_red_noise_spectrum_values() -> None:
    """T&C eq. 16: white for alpha = 0; (1+a)/(1-a) at low and (1-a)/(1+a) at Nyquist."""
    periods = np.array([2 * DT, 1.0, 1e9])
    np.testing.assert_allclose(red_noise_spectrum(0.0, periods, DT), 1.0)
    a = 0.7
    spectrum = red_noise_spectrum(a, periods, DT)
    assert spectrum[0] == pytest.approx((1 - a) / (1 + a))
    assert spectrum[-1] == pytest.approx((1 + a) / (1 - a))
    assert spectrum[0] < spectrum[1] < spectrum[2]


def test_red_noise_spectrum_is_normalised() -> None:
    """The mean of P_k over the discrete frequencies k/N, k = 0..N-1, is 1 (unit variance)."""
    n = 1024
    k = np.arange(1, n)
    with np.errstate(divide="ignore"):
        periods = n * DT / k
    for alpha in (0.3, 0.9):
        p = red_noise_spectrum(alpha, periods, DT)
        p0 = (1 + alpha) / (1 - alpha)  # k = 0
        assert (p.sum() + p0) / n == pytest.approx(1.0, rel=1e-9)


@pytest.mark.parametrize(
    ("alpha", "message"),
    [(1.0, r"alpha must lie in \(-1, 1\)"), (-1.5, "alpha"), (float("nan"), "alpha")],
)
def test_bad_alpha(alpha: float, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        red_noise_spectrum(alpha, np.array([1.0]), DT)


def test_power_significance_dof_and_threshold() -> None:
    """T&C eq. 18: threshold = sigma^2 P_k chi2_nu(level) / nu, nu = 2 complex, 1 real."""
    x = np.sin(np.arange(512) * 0.37)
    for mother, dof in ((Paul(), 2.0), (Morlet(), 2.0), (MexicanHat(), 1.0)):
        result = cwt(x, DT, wavelet=mother)
        sig = power_significance(result, 0.3, level=0.9)
        assert sig.dof == dof
        p_k = red_noise_spectrum(0.3, result.periods, DT)
        np.testing.assert_allclose(
            sig.threshold, result.variance * p_k * chi2.ppf(0.9, dof) / dof, rtol=1e-12
        )
        np.testing.assert_allclose(sig.background, result.variance * p_k, rtol=1e-12)
    with pytest.raises(ValueError, match="level"):
        power_significance(result, 0.3, level=1.0)


@pytest.mark.parametrize("mother", MOTHERS, ids=MOTHER_IDS)
def test_red_noise_exceeds_the_95_line_5_percent(
    mother: MotherWavelet, rng: np.random.Generator
) -> None:
    """About 5 % of the power values outside the COI exceed the 95 % line (3-8 %).

    8 AR(1) series of 4096 samples; the significance uses the true alpha and sigma^2
    of each series' sample variance, as an analysis of real data would.
    """
    exceed = 0
    total = 0
    for _ in range(N_SERIES):
        result = cwt(_red_noise(rng, ALPHA, N_SAMPLES), DT, wavelet=mother)
        sig = power_significance(result, ALPHA)
        outside = ~in_coi(result)
        exceed += int(np.count_nonzero((sig.ratio(result.power) > 1.0) & outside))
        total += int(np.count_nonzero(outside))
    assert 0.03 <= exceed / total <= 0.08


@pytest.mark.parametrize("mother", MOTHERS, ids=MOTHER_IDS)
@pytest.mark.parametrize("band", [(2.0, 8.0), (0.0, 1.0)], ids=["2-8s", "0-1s"])
def test_scale_average_exceeds_the_95_line_5_percent(
    mother: MotherWavelet, band: tuple[float, float], rng: np.random.Generator
) -> None:
    """About 5 % of the scale-averaged values outside the COI exceed the 95 % line.

    Looser band (2-10 %) than for single values, for two reasons: the chi-square law with
    the dof of T&C eq. 28 is an empirical approximation (the decorrelation factor dj0 of
    T&C Table 2 is a Monte Carlo fit), and the scale average is correlated over about a
    band period in time, so 8 x 4096 samples hold only a few thousand independent values
    of the 2-8 s average (sampling spread about +-1 % in the fraction).
    """
    exceed = 0
    total = 0
    for _ in range(N_SERIES):
        result = cwt(_red_noise(rng, ALPHA, N_SAMPLES), DT, wavelet=mother)
        sig = scale_average_significance(result, ALPHA, band)
        usable = ~band_in_coi(result, band)
        exceed += int(np.count_nonzero((scale_average(result, band) > sig.threshold) & usable))
        total += int(np.count_nonzero(usable))
    assert 0.02 <= exceed / total <= 0.10


def test_scale_average_significance_formulas() -> None:
    """T&C eqs. 25-28 written out for one band."""
    result = cwt(np.sin(np.arange(1000) * 0.21), DT, wavelet=Morlet())
    band = (2.0, 8.0)
    sig = scale_average_significance(result, 0.4, band, level=0.95)
    scales = result.scales[band_mask(result, band)]
    n_a = scales.size
    s_avg = 1.0 / np.sum(1.0 / scales)  # eq. 25
    s_mid = result.scales[0] * 2.0 ** (
        0.5 * (np.flatnonzero(band_mask(result, band))[[0, -1]].sum()) * result.dj
    )
    dof = 2.0 * n_a * s_avg / s_mid * math.sqrt(1.0 + (n_a * result.dj / 0.60) ** 2)  # eq. 28
    p_bar = s_avg * np.sum(red_noise_spectrum(0.4, scales * Morlet().fourier_factor, DT) / scales)
    mean = result.variance * result.dj * DT / (0.776 * s_avg) * p_bar  # eqs. 26-27
    assert sig.n_scales == n_a
    assert sig.s_avg == pytest.approx(s_avg)
    assert sig.s_mid == pytest.approx(s_mid)
    assert sig.dof == pytest.approx(dof)
    assert sig.background == pytest.approx(mean)
    assert sig.threshold == pytest.approx(mean * chi2.ppf(0.95, dof) / dof)


def test_white_noise_scale_average_background_is_the_eq24_mean() -> None:
    """For alpha = 0 the background equals the white-noise mean (dj dt/C_delta) s2 sum 1/s_j."""
    result = cwt(np.sin(np.arange(1000) * 0.21), DT, wavelet=Paul())
    for band in ((2.0, 8.0), (0.0, 1.0)):
        sig = scale_average_significance(result, 0.0, band, variance=2.0)
        scales = result.scales[band_mask(result, band)]
        expected = result.dj * DT / Paul().c_delta * 2.0 * np.sum(1.0 / scales)
        assert sig.background == pytest.approx(expected)


@pytest.mark.parametrize("mother", MOTHERS, ids=MOTHER_IDS)
def test_time_average_exceeds_the_95_line_5_percent(
    mother: MotherWavelet, rng: np.random.Generator
) -> None:
    """Power averaged over 64 samples exceeds its 95 % line (eq. 23, gamma) 2-10 % of the time.

    Non-overlapping 64-sample windows outside the COI at 6 scales (0.2-1.6 s) of white
    noise. The band is loose because eq. 23's dof is an approximation whose gamma is a
    Monte Carlo fit (T&C Table 2) and because windows at the larger scales are few.
    """
    n_avg = 64
    exceed = 0
    total = 0
    for _ in range(N_SERIES):
        result = cwt(rng.standard_normal(N_SAMPLES), DT, wavelet=mother, J=96)
        sig = time_average_significance(result, 0.0, n_avg, variance=1.0)
        outside = ~in_coi(result)
        for j in range(24, 97, 12):
            values = result.power[j, outside[j]]
            k = values.size // n_avg
            window_means = values[: k * n_avg].reshape(k, n_avg).mean(axis=1)
            exceed += int(np.count_nonzero(window_means > sig.threshold[j]))
            total += k
    assert 0.02 <= exceed / total <= 0.10


def test_time_average_dof_follows_eq23() -> None:
    result = cwt(np.sin(np.arange(1000) * 0.21), DT, wavelet=MexicanHat())
    sig = time_average_significance(result, 0.2)
    expected = np.maximum(
        1.0 * np.sqrt(1.0 + (1000 * DT / (1.43 * result.scales)) ** 2), 1.0
    )  # eq. 23, nu_min = 1 for the real Mexican hat
    np.testing.assert_allclose(sig.dof, expected)
    assert sig.n_avg == 1000
    with pytest.raises(ValueError, match="n_avg"):
        time_average_significance(result, 0.2, 0)


@pytest.mark.parametrize("mother", MOTHERS, ids=MOTHER_IDS)
def test_filtered_background_holds_for_strongly_red_noise(
    mother: MotherWavelet, rng: np.random.Generator
) -> None:
    """alpha = 0.9 (the regime of 20 Hz estimates): the "filtered" model keeps 3-8 %.

    Local values and both of the paper's band averages (2-10 %, as above). T&C's point
    evaluation ("tc") gives 6-13 % here for the broad wavelets (docs/detector.md, "Wavelets").
    """
    alpha = 0.9
    local = [0, 0]
    bands = {(2.0, 8.0): [0, 0], (0.0, 1.0): [0, 0]}
    for _ in range(N_SERIES):
        result = cwt(_red_noise(rng, alpha, N_SAMPLES), DT, wavelet=mother)
        sig = power_significance(result, alpha, background="filtered")
        assert sig.model == "filtered"
        outside = ~in_coi(result)
        local[0] += int(np.count_nonzero((sig.ratio(result.power) > 1.0) & outside))
        local[1] += int(np.count_nonzero(outside))
        for band, counts in bands.items():
            avg = scale_average_significance(result, alpha, band, background="filtered")
            usable = ~band_in_coi(result, band)
            counts[0] += int(
                np.count_nonzero((scale_average(result, band) > avg.threshold) & usable)
            )
            counts[1] += int(np.count_nonzero(usable))
    assert 0.03 <= local[0] / local[1] <= 0.08
    for band, (exceed, total) in bands.items():
        assert 0.02 <= exceed / total <= 0.10, band


def test_background_models_agree_for_white_noise_at_resolved_scales() -> None:
    """alpha = 0: "filtered" is the wavelet's energy on the FFT grid, 1 away from Nyquist."""
    result = cwt(np.sin(np.arange(2048) * 0.21), DT, wavelet=Paul())
    tc = power_significance(result, 0.0, background="tc")
    filtered = power_significance(result, 0.0, background="filtered")
    resolved = result.periods > 1.0  # well above the Nyquist period 2 dt
    np.testing.assert_allclose(filtered.background[resolved], tc.background[resolved], rtol=0.02)
    with pytest.raises(ValueError, match="unknown background model 'pink'; choose one of tc"):
        power_significance(result, 0.0, background="pink")
