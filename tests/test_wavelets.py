"""Tests of detector.spectral.wavelets: the Torrence & Compo (1998) CWT."""

from __future__ import annotations

import math

import numpy as np
import pytest
import pywt
from scipy.integrate import quad

from detector.spectral.wavelets import (
    WAVELET_NAMES,
    MexicanHat,
    Morlet,
    MotherWavelet,
    Paul,
    band_in_coi,
    band_mask,
    cone_of_influence,
    cwt,
    expected_power,
    get_wavelet,
    in_coi,
    scale_average,
)

DT = 0.05  # s, the HWT905 sample interval used throughout the project
MOTHERS: tuple[MotherWavelet, ...] = (Paul(), Morlet(), MexicanHat())
MOTHER_IDS = [m.name for m in MOTHERS]


@pytest.mark.parametrize("mother", MOTHERS, ids=MOTHER_IDS)
@pytest.mark.parametrize("period", [0.5, 1.33, 4.0])
def test_sine_peaks_at_its_period(mother: MotherWavelet, period: float) -> None:
    """The time-averaged power of a sine (outside the COI) peaks at its period (±3 %)."""
    t = np.arange(2000) * DT
    result = cwt(np.sin(2.0 * math.pi * t / period), DT, wavelet=mother)
    outside = ~in_coi(result)
    mean_power = np.array(
        [result.power[j, outside[j]].mean() if outside[j].any() else 0.0 for j in range(169)]
    )
    peak = result.periods[int(np.argmax(mean_power))]
    assert peak == pytest.approx(period, rel=0.03)


@pytest.mark.parametrize("mother", MOTHERS, ids=MOTHER_IDS)
def test_white_noise_scale_average_mean(mother: MotherWavelet, rng: np.random.Generator) -> None:
    """E[Wbar^2] of white noise = (dj dt / C_delta) sigma^2 sum_j 1/s_j (T&C eq. 24).

    Derivation: with the unit-energy normalisation (T&C eq. 6, 8) the expected power of
    white noise of variance sigma^2 is E|W(s_j, t)|^2 = sigma^2 at every resolved scale,
    so the expectation of eq. 24 is (dj dt / C_delta) sigma^2 sum_j 1/s_j over the band.
    8 series of 8192 samples (3277 s) give a standard error of about 2.5 % for the
    2-8 s band (measured over 40 seeds), so the 10 % tolerance is about 4 standard
    errors. The (0, 1) band includes s0 = 2 dt, where the Morlet spectrum is cut at the
    Nyquist frequency (about 35 % of its energy lost at s0); that costs ~3 % of the band
    mean, still inside the tolerance.
    """
    sigma = 0.3  # m/s^2, any value: the expectation scales with sigma^2
    bands = ((2.0, 8.0), (0.5, 2.0), (0.0, 1.0))
    ratios: dict[tuple[float, float], list[float]] = {band: [] for band in bands}
    for _ in range(8):
        result = cwt(sigma * rng.standard_normal(8192), DT, wavelet=mother)
        for band in bands:
            sel = band_mask(result, band)
            expected = result.dj * DT / mother.c_delta * sigma**2 * np.sum(1.0 / result.scales[sel])
            usable = ~band_in_coi(result, band)
            ratios[band].append(float(scale_average(result, band)[usable].mean() / expected))
    for band in bands:
        assert np.mean(ratios[band]) == pytest.approx(1.0, abs=0.10), band


def _test_signal(rng: np.random.Generator, n: int) -> np.ndarray:
    """A red-noise walk plus a 1.3 s sine: broadband but with a clear peak."""
    t = np.arange(n) * DT
    return 0.1 * np.cumsum(rng.standard_normal(n)) + np.sin(2.0 * math.pi * t / 1.3)


# Scales compared with PyWavelets. Two PyWavelets implementation details are avoided
# rather than modelled: (1) below about 10 samples its sampled, sample-averaged
# time-domain wavelet departs from the continuous one (our Fourier-space wavelets are
# exact up to the Nyquist cut); (2) it trims its full convolution with floor/ceil of
# half the excess length, so at some scales its output is offset by half a sample.
# The offset is measured, not assumed: the power response to a unit impulse must be
# centred on the impulse (|centroid offset| < 0.1 sample). At the remaining scales the
# comparison is exact in shape.
_MIN_SCALE_SAMPLES = 10.0
_MAX_OFFSET_SAMPLES = 0.1


def _aligned_picks(scales_samples: np.ndarray, pywt_name: str) -> np.ndarray:
    """Indices of scales (in samples) where PyWavelets' output is centred like ours."""
    n = 4001
    impulse = np.zeros(n)
    impulse[n // 2] = 1.0
    candidates = np.flatnonzero(scales_samples >= _MIN_SCALE_SAMPLES)
    coef, _ = pywt.cwt(impulse, scales_samples[candidates], pywt_name)
    weight = np.abs(coef) ** 2
    centroid = weight @ np.arange(n) / weight.sum(axis=1)
    picks = candidates[np.abs(centroid - n // 2) < _MAX_OFFSET_SAMPLES]
    assert picks.size >= 5  # enough scales to make the comparison meaningful
    return picks


def _compare(ours: np.ndarray, theirs: np.ndarray, usable: np.ndarray) -> tuple[float, float]:
    """Correlation of the real parts and RMS amplitude ratio over the usable samples."""
    a, b = ours[usable], theirs[usable]
    corr = float(np.corrcoef(a.real, b.real)[0, 1])
    ratio = float(np.sqrt(np.sum(np.abs(a) ** 2) / np.sum(np.abs(b) ** 2)))
    return corr, ratio


_CMOR = f"cmor2.0-{6.0 / (2.0 * math.pi)!r}"


def test_morlet_matches_pywavelets_cmor(rng: np.random.Generator) -> None:
    """Our Morlet equals PyWavelets' complex Morlet ``cmor2.0-(6/2pi)`` up to a constant.

    Conversion: PyWavelets' ``cmorB-C`` is psi(t) = (pi B)^(-1/2) exp(-t^2/B)
    exp(i 2 pi C t); with B = 2 and C = omega0 / (2 pi) it has our shape
    pi^(-1/4) exp(i omega0 t) exp(-t^2/2). PyWavelets' scale a is in samples and its
    coefficients are a^(-1/2) sum_n x_n psi*((n - b)/a), which is T&C eq. 2 with
    s = a dt. So W_ours = sqrt(2) pi^(1/4) W_pywt (the amplitude ratio
    pi^(-1/4) / (2 pi)^(-1/2)), same phase, for s = a dt. Compared outside the COI,
    at the scales chosen by ``_aligned_picks``.
    """
    x = _test_signal(rng, 1200)
    result = cwt(x, DT, wavelet=Morlet(), J=150)
    picks = _aligned_picks(result.scales / DT, _CMOR)
    coef, _ = pywt.cwt(x - x.mean(), result.scales[picks] / DT, _CMOR)
    amplitude = math.sqrt(2.0) * math.pi**0.25
    outside = ~in_coi(result)
    for row, j in enumerate(picks):
        corr, ratio = _compare(result.W[j], coef[row], outside[j])
        assert corr > 0.99, result.scales[j]
        assert ratio == pytest.approx(amplitude, rel=0.03), result.scales[j]


def test_mexican_hat_matches_pywavelets_mexh(rng: np.random.Generator) -> None:
    """Our DOG m=2 equals PyWavelets' ``mexh`` with s = a dt and amplitude factor 1.

    Conversion: ``mexh`` is psi(t) = 2 / (sqrt(3) pi^(1/4)) (1 - t^2) exp(-t^2/2), and
    T&C's DOG m=2 is (1 - t^2) exp(-t^2/2) / sqrt(Gamma(5/2)) with sqrt(Gamma(5/2)) =
    sqrt(3) pi^(1/4) / 2: the same function, same sign. With PyWavelets' a^(-1/2)
    normalisation and scale a in samples, W_ours = W_pywt for s = a dt (both real).
    """
    x = _test_signal(rng, 1200)
    result = cwt(x, DT, wavelet=MexicanHat(), J=120)
    picks = _aligned_picks(result.scales / DT, "mexh")
    coef, _ = pywt.cwt(x - x.mean(), result.scales[picks] / DT, "mexh")
    outside = ~in_coi(result)
    for row, j in enumerate(picks):
        corr, ratio = _compare(result.W[j], coef[row], outside[j])
        assert corr > 0.99, result.scales[j]
        assert ratio == pytest.approx(1.0, rel=0.03), result.scales[j]
    assert np.max(np.abs(result.W.imag)) < 1e-9 * np.max(np.abs(result.W.real))


@pytest.mark.parametrize("mother", MOTHERS, ids=MOTHER_IDS)
@pytest.mark.parametrize("n", [400, 401])
def test_cone_of_influence_shape(mother: MotherWavelet, n: int) -> None:
    """Zero at both ends, linear with slope fourier_factor / coi_factor, symmetric."""
    coi = cone_of_influence(n, DT, mother)
    assert coi[0] == 0.0
    assert coi[-1] == 0.0
    np.testing.assert_allclose(coi, coi[::-1], rtol=0, atol=1e-12)
    slope = mother.fourier_factor / mother.coi_factor  # period per second of distance
    rising = coi[: (n - 1) // 2 + 1]  # from the first sample to the centre
    np.testing.assert_allclose(np.diff(rising), slope * DT)
    assert int(np.argmax(coi)) in {(n - 1) // 2, n // 2}
    result = cwt(np.sin(np.arange(n) * 0.3), DT, wavelet=mother)
    np.testing.assert_array_equal(result.coi, coi)


@pytest.mark.parametrize("mother", MOTHERS, ids=MOTHER_IDS)
def test_coi_factor_is_the_e_folding_time(mother: MotherWavelet) -> None:
    """The power of a spike's response falls by e^-2 at coi_factor * s (T&C sec. 3g).

    This checks the COI constants independently of their formula: the COI period at
    distance d is fourier_factor * d / coi_factor.
    """
    n = 2001
    spike = np.zeros(n)
    spike[n // 2] = 1.0
    result = cwt(spike, DT, wavelet=mother, J=96)
    j = 72  # s = 0.1 * 2^3 = 0.8 s: well resolved and far from the ends
    s = result.scales[j]
    offset = round(mother.coi_factor * s / DT)
    assert offset * DT == pytest.approx(mother.coi_factor * s, rel=0.03)
    drop = result.power[j, n // 2 + offset] / result.power[j, n // 2]
    assert drop == pytest.approx(math.exp(-2.0), rel=0.12)
    assert result.power[j, n // 2 - offset] == pytest.approx(result.power[j, n // 2 + offset])


@pytest.mark.parametrize("mother", MOTHERS, ids=MOTHER_IDS)
def test_psi_hat_is_normalised_and_matches_psi(mother: MotherWavelet) -> None:
    """int |psi_hat|^2 dw = 1 (T&C eq. 8) and psi_hat = (2 pi)^-1/2 int psi e^{-iwt} dt."""
    energy = quad(lambda w: abs(mother.psi_hat(np.array([w]))[0]) ** 2, -40, 40, limit=200)[0]
    assert energy == pytest.approx(1.0, rel=1e-3)
    t = np.linspace(-60.0, 60.0, 240_001)
    psi = mother.psi(t)
    assert np.trapezoid(np.abs(psi) ** 2, t) == pytest.approx(1.0, rel=1e-3)
    for w in (0.5, 2.0, 4.0, 6.0):
        numeric = np.trapezoid(psi * np.exp(-1j * w * t), t) / math.sqrt(2.0 * math.pi)
        expected = mother.psi_hat(np.array([w]))[0]
        assert abs(numeric - expected) < 2e-3 * max(1.0, abs(expected)), w
    assert abs(mother.psi(np.zeros(1))[0]) == pytest.approx(mother.psi0_at_zero)


@pytest.mark.parametrize("mother", MOTHERS, ids=MOTHER_IDS)
def test_reconstruction_with_c_delta(mother: MotherWavelet) -> None:
    """T&C eq. 11 rebuilds a band-limited series from W: checks eq. 6 and C_delta."""
    t = np.arange(4096) * DT
    x = (
        np.sin(2 * math.pi * t / 0.7)
        + 0.5 * np.cos(2 * math.pi * t / 2.3)
        + 0.3 * np.sin(2 * math.pi * t / 5.1)
    )
    s0 = 2.0 * DT / mother.fourier_factor  # smallest period 2 dt (T&C sec. 3f)
    dj = 1.0 / 24.0
    J = int(math.log2(100.0 / s0) / dj)  # up to s = 100 s
    result = cwt(x, DT, s0=s0, dj=dj, J=J, wavelet=mother)
    rebuilt = (
        dj
        * math.sqrt(DT)
        / (mother.c_delta * mother.psi0_at_zero)
        * (result.W.real / np.sqrt(result.scales)[:, np.newaxis]).sum(axis=0)
    )  # T&C eq. 11
    middle = slice(1000, -1000)
    np.testing.assert_allclose(rebuilt[middle], (x - x.mean())[middle], atol=0.03)


def test_defaults_follow_the_paper() -> None:
    """s0 = 2 dt, dj = 1/24, J = 168: 169 scales from 0.1 s to 12.8 s; W is (J+1, N)."""
    result = cwt(np.sin(np.arange(400) * 0.4), DT)
    assert result.wavelet == Paul()
    assert result.W.shape == (169, 400)
    assert result.scales[0] == pytest.approx(0.1)
    assert result.scales[-1] == pytest.approx(12.8)
    np.testing.assert_allclose(np.diff(np.log2(result.scales)), 1.0 / 24.0)
    np.testing.assert_allclose(result.periods, result.scales * 4 * math.pi / 9)
    assert result.power.shape == (169, 400)
    assert result.dt == DT


def test_mean_is_removed_and_variance_reported(rng: np.random.Generator) -> None:
    x = rng.standard_normal(512)
    a = cwt(x, DT, wavelet=Morlet())
    b = cwt(x + 7.5, DT, wavelet=Morlet())
    np.testing.assert_allclose(a.W, b.W, atol=1e-12)
    assert b.variance == pytest.approx(float(np.var(x)))


def test_fourier_factors_match_design_notes() -> None:
    assert Paul().fourier_factor == pytest.approx(1.3963, abs=1e-4)
    assert Morlet().fourier_factor == pytest.approx(1.0330, abs=1e-4)
    assert MexicanHat().fourier_factor == pytest.approx(3.9738, abs=1e-4)


def test_get_wavelet() -> None:
    assert WAVELET_NAMES == ("paul", "morlet", "mexhat")
    for name in WAVELET_NAMES:
        assert get_wavelet(name).name == name
        assert isinstance(get_wavelet(name), MotherWavelet)  # satisfies the Protocol
    assert get_wavelet("Paul") == Paul()
    with pytest.raises(ValueError, match=r"unknown wavelet 'haar'; choose one of paul, morlet"):
        get_wavelet("haar")


def test_untabulated_parameters_are_refused() -> None:
    with pytest.raises(ValueError, match="only for m=4"):
        Paul(m=6)
    with pytest.raises(ValueError, match="only for omega0=6"):
        Morlet(omega0=5.0)


def test_nan_input_names_the_index() -> None:
    x = np.zeros(400)
    x[123] = np.nan
    with pytest.raises(ValueError, match=r"non-finite value \(nan\) at index 123"):
        cwt(x, DT)
    x[123] = np.inf
    with pytest.raises(ValueError, match=r"non-finite value \(inf\) at index 123"):
        cwt(x, DT)


def test_short_input_is_refused_with_advice() -> None:
    """200 samples at 20 Hz = 10 s < s_J = 12.8 s: say so and suggest J."""
    with pytest.raises(
        ValueError, match=r"shorter than the largest scale s_J = 12.8 s; use a smaller J"
    ) as info:
        cwt(np.ones(200), DT)
    j_fit = int(str(info.value).split("at most ")[1].split(" ")[0])
    cwt(np.sin(np.arange(200.0)), DT, J=j_fit)  # the suggested J works
    with pytest.raises(ValueError, match="shorter than the largest scale"):
        cwt(np.sin(np.arange(200.0)), DT, J=j_fit + 1)


@pytest.mark.parametrize(
    ("signal", "dt", "message"),
    [
        (np.zeros((20, 20)), DT, "must be 1-D"),
        (np.zeros(400, dtype=complex), DT, "must be real-valued"),
        (np.zeros(400), 0.0, "dt must be a positive"),
        (np.zeros(400), -0.05, "dt must be a positive"),
        (np.zeros(400), float("nan"), "dt must be a positive"),
    ],
)
def test_bad_input(signal: np.ndarray, dt: float, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        cwt(signal, dt)


def test_band_selection_and_errors() -> None:
    result = cwt(np.sin(np.arange(400) * 0.4), DT)
    low = band_mask(result, (0.0, 1.0))
    assert low[0]  # (0, 1) s: every scale with period up to 1 s, from s0 on
    assert np.all(result.periods[low] <= 1.0)
    assert np.all(result.periods[~low] > 1.0)
    mid = band_mask(result, (2.0, 8.0))
    assert np.all((result.periods[mid] >= 2.0) & (result.periods[mid] <= 8.0))
    edge = band_mask(result, (result.periods[10], result.periods[20]))
    assert edge.sum() == 11  # band edges given as grid periods include those scales
    with pytest.raises(ValueError, match="holds no scale"):
        scale_average(result, (0.01, 0.05))
    with pytest.raises(ValueError, match="holds no scale"):
        scale_average(result, (100.0, 200.0))
    with pytest.raises(ValueError, match="0 <= p_min < p_max"):
        scale_average(result, (8.0, 2.0))


def test_scale_average_matches_the_sum(rng: np.random.Generator) -> None:
    """Eq. 24 written out directly over the selected scales."""
    result = cwt(rng.standard_normal(600), DT, wavelet=Morlet())
    sel = band_mask(result, (2.0, 8.0))
    direct = np.zeros(600)
    for j in np.flatnonzero(sel):
        direct += np.abs(result.W[j]) ** 2 / result.scales[j]
    direct *= result.dj * DT / Morlet().c_delta
    np.testing.assert_allclose(scale_average(result, (2.0, 8.0)), direct, rtol=1e-12)


def test_band_in_coi_agrees_with_in_coi() -> None:
    result = cwt(np.sin(np.arange(800) * 0.4), DT)
    sel = band_mask(result, (2.0, 8.0))
    largest = int(np.flatnonzero(sel)[-1])
    np.testing.assert_array_equal(band_in_coi(result, (2.0, 8.0)), in_coi(result)[largest])
    edge = band_in_coi(result, (2.0, 8.0))
    assert edge[0] and edge[-1] and not edge[400]
    # 8 s periods are edge-affected within about 4 s (Paul) of either end (design notes).
    first_clear = int(np.argmin(edge)) * DT
    paul = Paul()
    assert first_clear == pytest.approx(
        result.periods[largest] * paul.coi_factor / paul.fourier_factor, abs=DT
    )
    assert first_clear == pytest.approx(4.0, abs=0.1)


@pytest.mark.parametrize("mother", MOTHERS, ids=MOTHER_IDS)
def test_expected_power_matches_white_noise(
    mother: MotherWavelet, rng: np.random.Generator
) -> None:
    """expected_power(P = 1) predicts the mean white-noise power per scale, Nyquist cut included.

    Scales 0.1-0.4 s (J = 48), where the Morlet loses part of its spectrum beyond the
    Nyquist frequency. 8 series of 16384 samples hold > 10^4 independent values per scale
    (decorrelation time gamma s), a standard error <= 1.5 % even for the real Mexican
    hat's chi-square(1) values, so the 5 % tolerance is over 3 standard errors.
    """
    J = 48
    sums = np.zeros(J + 1)
    counts = np.zeros(J + 1)
    for _ in range(8):
        result = cwt(rng.standard_normal(16384), DT, wavelet=mother, J=J)
        outside = ~in_coi(result)
        sums += np.where(outside, result.power, 0.0).sum(axis=1) / result.variance
        counts += outside.sum(axis=1)
    predicted = expected_power(result, np.ones_like)
    np.testing.assert_allclose(sums / counts, predicted, rtol=0.05)
    if isinstance(mother, Morlet):
        assert predicted[0] < 0.8  # much of the s0 = 2 dt Morlet lies beyond Nyquist
    assert predicted[J] == pytest.approx(1.0, rel=0.01)  # resolved scale: T&C eq. 8
