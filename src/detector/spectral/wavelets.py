"""Continuous wavelet transform in the convention of Torrence & Compo (1998).

Reference: C. Torrence and G. P. Compo, "A practical guide to wavelet analysis",
Bull. Amer. Meteor. Soc. 79(1), 61-78, 1998 ("T&C" below; equation and table
numbers refer to that paper).

Conventions:
- Time in s, angular frequency in rad/s, scales and Fourier periods in s.
- The transform is computed in Fourier space (T&C eq. 4) with the daughter wavelets
  normalised to unit energy (T&C eq. 6 and 8), so that for white noise of variance
  sigma^2 the expected wavelet power ``|W|^2`` is sigma^2 at every scale.
- The input's mean is subtracted and the series is zero-padded to the next power of two
  (at least N) before the FFT; the padding is removed from the result.
- Only the signal's own axis (time) is involved; no robot frame enters this module.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Protocol, runtime_checkable

import numpy as np
import scipy.fft
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
BoolArray = NDArray[np.bool_]

#: Largest filter bank (complex values, (J+1) x padded length) kept in the cache:
#: 2^21 values = 32 MiB; larger banks are rebuilt per call (memory bound, not a source).
_CACHE_MAX_VALUES = 1 << 21

#: Relative tolerance on band edges, so a band edge given as a grid period still
#: selects that scale despite floating-point rounding (dimensionless).
_BAND_EDGE_RTOL = 1e-9


@runtime_checkable
class MotherWavelet(Protocol):
    """A mother wavelet psi_0 with its T&C Table 1 and Table 2 constants.

    All quantities are dimensionless: times are in units of the scale s, angular
    frequencies in units of 1/s.
    """

    @property
    def name(self) -> str:
        """Short lower-case name accepted by :func:`get_wavelet`."""
        ...

    @property
    def fourier_factor(self) -> float:
        """Equivalent Fourier period / scale (T&C Table 1, sec. 3h)."""
        ...

    @property
    def c_delta(self) -> float:
        """Reconstruction factor C_delta (T&C Table 2)."""
        ...

    @property
    def coi_factor(self) -> float:
        """e-folding time of the edge response / scale (T&C Table 1, sec. 3g)."""
        ...

    @property
    def gamma(self) -> float:
        """Decorrelation factor for time averaging (T&C Table 2, eq. 23)."""
        ...

    @property
    def dj0(self) -> float:
        """Decorrelation factor delta j_0 for scale averaging (T&C Table 2, eq. 28)."""
        ...

    @property
    def psi0_at_zero(self) -> float:
        """psi_0(0), used by the reconstruction (T&C Table 2, eq. 11)."""
        ...

    @property
    def is_complex(self) -> bool:
        """True for complex wavelets (2 degrees of freedom per power value, else 1)."""
        ...

    def psi_hat(self, s_omega: FloatArray) -> ComplexArray:
        """Normalised Fourier transform psi_hat_0(s omega) (T&C Table 1, eq. 8)."""
        ...

    def psi(self, t: FloatArray) -> ComplexArray:
        """Time-domain mother wavelet psi_0(eta), eta = t / s (T&C Table 1)."""
        ...


@dataclass(frozen=True, kw_only=True)
class Paul:
    """Paul wavelet of order m (T&C Table 1); only m = 4 has tabulated constants."""

    m: int = 4  # order, dimensionless (T&C Table 2 tabulates m = 4; the paper uses it)

    def __post_init__(self) -> None:
        if self.m != 4:
            raise ValueError(f"Paul: T&C Table 2 gives the constants only for m=4, got m={self.m}")

    @property
    def name(self) -> str:
        return "paul"

    @property
    def fourier_factor(self) -> float:
        return 4.0 * math.pi / (2 * self.m + 1)  # T&C Table 1

    @property
    def c_delta(self) -> float:
        return 1.132  # T&C Table 2

    @property
    def coi_factor(self) -> float:
        return 1.0 / math.sqrt(2.0)  # T&C Table 1: e-folding time s / sqrt(2)

    @property
    def gamma(self) -> float:
        return 1.17  # T&C Table 2

    @property
    def dj0(self) -> float:
        return 1.5  # T&C Table 2

    @property
    def psi0_at_zero(self) -> float:
        return float(abs(self.psi(np.zeros(1))[0]))  # 1.079 (T&C Table 2)

    @property
    def is_complex(self) -> bool:
        return True

    def psi_hat(self, s_omega: FloatArray) -> ComplexArray:
        """T&C Table 1: 2^m / sqrt(m (2m-1)!) H(s w) (s w)^m exp(-s w)."""
        m = self.m
        u = np.asarray(s_omega, dtype=np.float64)
        norm = 2.0**m / math.sqrt(m * math.factorial(2 * m - 1))
        positive = np.maximum(u, 0.0)  # Heaviside step H(s w)
        return (norm * positive**m * np.exp(-positive) * (u > 0)).astype(np.complex128)

    def psi(self, t: FloatArray) -> ComplexArray:
        """T&C Table 1: 2^m i^m m! / sqrt(pi (2m)!) (1 - i eta)^-(m+1)."""
        m = self.m
        eta = np.asarray(t, dtype=np.float64)
        norm = 2.0**m * 1j**m * math.factorial(m) / math.sqrt(math.pi * math.factorial(2 * m))
        return np.asarray(norm * (1.0 - 1j * eta) ** (-(m + 1)), dtype=np.complex128)


@dataclass(frozen=True, kw_only=True)
class Morlet:
    """Morlet wavelet with non-dimensional frequency omega0 (T&C Table 1)."""

    omega0: float = 6.0  # non-dimensional centre frequency (T&C sec. 3b; Table 2 uses 6)

    def __post_init__(self) -> None:
        if self.omega0 != 6.0:
            raise ValueError(
                f"Morlet: T&C Table 2 gives the constants only for omega0=6, got {self.omega0}"
            )

    @property
    def name(self) -> str:
        return "morlet"

    @property
    def fourier_factor(self) -> float:
        return 4.0 * math.pi / (self.omega0 + math.sqrt(2.0 + self.omega0**2))  # T&C Table 1

    @property
    def c_delta(self) -> float:
        return 0.776  # T&C Table 2

    @property
    def coi_factor(self) -> float:
        return math.sqrt(2.0)  # T&C Table 1: e-folding time sqrt(2) s

    @property
    def gamma(self) -> float:
        return 2.32  # T&C Table 2

    @property
    def dj0(self) -> float:
        return 0.60  # T&C Table 2

    @property
    def psi0_at_zero(self) -> float:
        return math.pi**-0.25  # T&C Table 2

    @property
    def is_complex(self) -> bool:
        return True

    def psi_hat(self, s_omega: FloatArray) -> ComplexArray:
        """T&C Table 1: pi^(-1/4) H(s w) exp(-(s w - omega0)^2 / 2)."""
        u = np.asarray(s_omega, dtype=np.float64)
        return (math.pi**-0.25 * np.exp(-0.5 * (u - self.omega0) ** 2) * (u > 0)).astype(
            np.complex128
        )

    def psi(self, t: FloatArray) -> ComplexArray:
        """T&C Table 1: pi^(-1/4) exp(i omega0 eta) exp(-eta^2 / 2)."""
        eta = np.asarray(t, dtype=np.float64)
        return np.asarray(
            math.pi**-0.25 * np.exp(1j * self.omega0 * eta) * np.exp(-0.5 * eta**2),
            dtype=np.complex128,
        )


@dataclass(frozen=True, kw_only=True)
class MexicanHat:
    """Mexican hat: the derivative-of-Gaussian wavelet with m = 2 (T&C Table 1, DOG)."""

    m: int = field(default=2, init=False)  # DOG order, fixed at 2 (T&C Table 1, "Marr")

    @property
    def name(self) -> str:
        return "mexhat"

    @property
    def fourier_factor(self) -> float:
        return 2.0 * math.pi / math.sqrt(self.m + 0.5)  # T&C Table 1

    @property
    def c_delta(self) -> float:
        return 3.541  # T&C Table 2

    @property
    def coi_factor(self) -> float:
        return math.sqrt(2.0)  # T&C Table 1: e-folding time sqrt(2) s

    @property
    def gamma(self) -> float:
        return 1.43  # T&C Table 2

    @property
    def dj0(self) -> float:
        return 1.4  # T&C Table 2

    @property
    def psi0_at_zero(self) -> float:
        return 1.0 / math.sqrt(math.gamma(self.m + 0.5))  # 0.867 (T&C Table 2)

    @property
    def is_complex(self) -> bool:
        return False

    def psi_hat(self, s_omega: FloatArray) -> ComplexArray:
        """T&C Table 1: -i^m / sqrt(Gamma(m + 1/2)) (s w)^m exp(-(s w)^2 / 2); real for m=2."""
        u = np.asarray(s_omega, dtype=np.float64)
        norm = -(1j**self.m) / math.sqrt(math.gamma(self.m + 0.5))
        return np.asarray(norm * u**self.m * np.exp(-0.5 * u**2), dtype=np.complex128)

    def psi(self, t: FloatArray) -> ComplexArray:
        """T&C Table 1 for m = 2: (1 - eta^2) exp(-eta^2 / 2) / sqrt(Gamma(5/2))."""
        eta = np.asarray(t, dtype=np.float64)
        return np.asarray(
            self.psi0_at_zero * (1.0 - eta**2) * np.exp(-0.5 * eta**2), dtype=np.complex128
        )


_WAVELETS: dict[str, type[Paul] | type[Morlet] | type[MexicanHat]] = {
    "paul": Paul,
    "morlet": Morlet,
    "mexhat": MexicanHat,
}

#: Names accepted by :func:`get_wavelet` (the one list of mother-wavelet names).
WAVELET_NAMES: tuple[str, ...] = tuple(_WAVELETS)
#: The mother wavelet used when none is named: the paper's choice (sec. 4.2, "the Paul
#: wavelet was selected"), the default of every command, profile section and detector.
DEFAULT_WAVELET = "paul"

#: The paper's scale grid (section 4.1; T&C sec. 3f), the defaults of :func:`cwt`:
S0_IN_DT = 2.0  # smallest scale s0 in sample intervals, 1
DJ = 1.0 / 24.0  # scale spacing, octaves
J_MAX = 168  # number of scales minus one (169 scales, 0.1-12.8 s at dt = 0.05 s)


def get_wavelet(name: str) -> MotherWavelet:
    """Return the mother wavelet called ``name`` ("paul", "morlet" or "mexhat")."""
    try:
        cls = _WAVELETS[name.lower()]
    except (KeyError, AttributeError):
        raise ValueError(
            f"unknown wavelet {name!r}; choose one of {', '.join(WAVELET_NAMES)}"
        ) from None
    return cls()


@dataclass(frozen=True, kw_only=True)
class CWTResult:
    """A continuous wavelet transform (T&C eq. 4) with its scale grid and cone.

    Attributes:
        W: wavelet coefficients, complex, shape (J+1, N), units of the signal
            (real up to rounding for the real Mexican hat).
        scales: s_j, s, shape (J+1,) (T&C eq. 9).
        periods: equivalent Fourier periods fourier_factor * s_j, s, shape (J+1,).
        coi: cone of influence per time sample, s, shape (N,): the Fourier period at
            which the edge response has decayed by e^-2 at the distance to the nearer
            end (T&C sec. 3g); periods above it are edge-affected.
        dt: sample interval, s.
        dj: scale spacing, octaves (T&C eq. 10).
        wavelet: the mother wavelet used.
        variance: variance of the input series (population, ddof = 0), signal units^2.
    """

    W: ComplexArray
    scales: FloatArray
    periods: FloatArray
    coi: FloatArray
    dt: float
    dj: float
    wavelet: MotherWavelet
    variance: float

    @property
    def power(self) -> FloatArray:
        """Wavelet power |W|^2, signal units^2, shape (J+1, N) (T&C sec. 3e)."""
        return np.square(self.W.real) + np.square(self.W.imag)

    @property
    def n(self) -> int:
        """Number of time samples N."""
        return int(self.W.shape[1])


def scale_grid(s0: float, dj: float, J: int) -> FloatArray:
    """Scales s_j = s0 2^(j dj), j = 0..J, s (T&C eq. 9); s0 in s, dj in octaves."""
    return s0 * 2.0 ** (np.arange(J + 1) * dj)  # T&C eq. 9


def angular_frequencies(n_pad: int, dt: float) -> FloatArray:
    """FFT angular frequencies omega_k, rad/s, shape (n_pad,) in FFT order (T&C eq. 5)."""
    return 2.0 * math.pi * scipy.fft.fftfreq(n_pad, d=dt)  # T&C eq. 5


def _filter_bank(
    n_pad: int, dt: float, s0: float, dj: float, J: int, wavelet: MotherWavelet
) -> ComplexArray:
    """conj(psi_hat(s_j omega_k)) sqrt(2 pi s_j / dt), shape (J+1, n_pad), read-only.

    Banks up to ``_CACHE_MAX_VALUES`` values are cached on (n_pad, dt, s0, dj, J, wavelet).
    """
    if n_pad * (J + 1) <= _CACHE_MAX_VALUES:
        return _cached_filter_bank(n_pad, dt, s0, dj, J, wavelet)
    return _build_filter_bank(n_pad, dt, s0, dj, J, wavelet)


@lru_cache(maxsize=16)
def _cached_filter_bank(
    n_pad: int, dt: float, s0: float, dj: float, J: int, wavelet: MotherWavelet
) -> ComplexArray:
    return _build_filter_bank(n_pad, dt, s0, dj, J, wavelet)


def _build_filter_bank(
    n_pad: int, dt: float, s0: float, dj: float, J: int, wavelet: MotherWavelet
) -> ComplexArray:
    scales = scale_grid(s0, dj, J)
    omega = angular_frequencies(n_pad, dt)
    s_omega = scales[:, np.newaxis] * omega[np.newaxis, :]
    norm = np.sqrt(2.0 * math.pi * scales / dt)[:, np.newaxis]  # T&C eq. 6
    bank = np.conj(wavelet.psi_hat(s_omega)) * norm
    bank.setflags(write=False)
    return bank


def _next_pow2(n: int) -> int:
    """Smallest power of two >= n."""
    return 1 << max(n - 1, 0).bit_length()


def cone_of_influence(n: int, dt: float, wavelet: MotherWavelet) -> FloatArray:
    """Cone of influence as a Fourier period per sample, s, shape (n,) (T&C sec. 3g).

    At a distance d (s) from the nearer end of the series the edge response of scale s
    has decayed by e^-2 when d equals the e-folding time ``coi_factor * s``; the COI
    is the corresponding period ``fourier_factor / coi_factor * d``. It is zero at the
    first and last sample, rises linearly from each end and is symmetric.
    """
    index = np.arange(n, dtype=np.float64)
    distance = np.minimum(index, (n - 1) - index) * dt
    return (wavelet.fourier_factor / wavelet.coi_factor) * distance


def require_finite(a: FloatArray, prefix: str) -> None:
    """Raise ValueError ``"<prefix>non-finite value (<value>) at index <i>"`` naming the
    first NaN or infinity of the 1-D array ``a``; nothing when every value is finite."""
    finite = np.isfinite(a)
    if not finite.all():
        bad = int(np.argmin(finite))
        raise ValueError(f"{prefix}non-finite value ({a[bad]}) at index {bad}")


def _validate_signal(signal: ArrayLike) -> FloatArray:
    if np.iscomplexobj(signal):
        raise ValueError("cwt: signal must be real-valued, got a complex array")
    x = np.asarray(signal, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError(f"cwt: signal must be 1-D, got shape {x.shape}")
    if x.size < 2:
        raise ValueError(f"cwt: signal needs at least 2 samples, got {x.size}")
    require_finite(x, "cwt: signal has a ")
    return x


def cwt(
    signal: ArrayLike,
    dt: float,
    *,
    s0: float | None = None,
    dj: float = DJ,
    J: int = J_MAX,
    wavelet: MotherWavelet | None = None,
) -> CWTResult:
    """Continuous wavelet transform of a uniformly sampled series (T&C eqs. 3-6).

    Args:
        signal: the series x_n, any unit, shape (N,); its mean is subtracted first.
        dt: sample interval, s (> 0).
        s0: smallest scale, s (default 2 dt, T&C sec. 3f).
        dj: scale spacing, octaves (default 1/24, the paper's value).
        J: number of scales minus one (default 168: 169 scales, 0.1-12.8 s at dt = 0.05 s).
        wavelet: mother wavelet (default :class:`Paul` m = 4).

    Returns:
        A :class:`CWTResult`; ``W`` has shape (J+1, N).

    Raises:
        ValueError: non-1-D or non-finite input, dt <= 0, bad s0/dj/J, or a series
            whose duration N dt is shorter than the largest scale s_J.
    """
    x = _validate_signal(signal)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"cwt: dt must be a positive finite number of seconds, got {dt}")
    if s0 is None:
        s0 = S0_IN_DT * dt  # T&C sec. 3f
    if not (math.isfinite(s0) and s0 > 0.0):
        raise ValueError(f"cwt: s0 must be positive, got {s0}")
    if not (math.isfinite(dj) and dj > 0.0):
        raise ValueError(f"cwt: dj must be positive, got {dj}")
    if int(J) != J or J < 0:
        raise ValueError(f"cwt: J must be a non-negative integer, got {J}")
    J = int(J)
    if wavelet is None:
        wavelet = Paul()
    n = x.size
    s_max = s0 * 2.0 ** (J * dj)  # T&C eq. 10
    duration = n * dt
    if duration < s_max:
        if duration >= s0:
            j_fit = math.floor(math.log2(duration / s0) / dj)
            advice = f"use a smaller J (at most {j_fit} with s0={s0:g} s, dj={dj:g})"
        else:
            advice = f"even s0 = {s0:g} s exceeds it; use a smaller s0"
        raise ValueError(
            f"cwt: series of {n} samples ({duration:g} s) is shorter than the largest "
            f"scale s_J = {s_max:g} s; {advice} or a longer series"
        )

    variance = float(np.var(x))
    n_pad = _next_pow2(n)
    bank = _filter_bank(n_pad, float(dt), float(s0), float(dj), J, wavelet)
    x_hat = scipy.fft.fft(x - x.mean(), n=n_pad)  # T&C eq. 3 (times N), zero-padded
    W = scipy.fft.ifft(bank * x_hat, axis=1, overwrite_x=True)[:, :n]  # T&C eq. 4

    scales = scale_grid(s0, dj, J)
    return CWTResult(
        W=W,
        scales=scales,
        periods=wavelet.fourier_factor * scales,
        coi=cone_of_influence(n, dt, wavelet),
        dt=float(dt),
        dj=float(dj),
        wavelet=wavelet,
        variance=variance,
    )


def band_mask(result: CWTResult, band: tuple[float, float]) -> BoolArray:
    """Scales whose Fourier period p satisfies p_min <= p <= p_max, shape (J+1,).

    ``band`` is (p_min, p_max) in s; (0, 1) means every scale with period up to 1 s.
    Raises ValueError for a malformed band or one that holds no scale.
    """
    p_min, p_max = (float(v) for v in band)
    if not (math.isfinite(p_min) and math.isfinite(p_max)) or p_min < 0.0 or p_max <= p_min:
        raise ValueError(f"band must be (p_min, p_max) s with 0 <= p_min < p_max, got {band}")
    periods = result.periods
    mask = (periods >= p_min * (1.0 - _BAND_EDGE_RTOL)) & (
        periods <= p_max * (1.0 + _BAND_EDGE_RTOL)
    )
    if not mask.any():
        raise ValueError(
            f"band ({p_min:g}, {p_max:g}) s holds no scale: the periods span "
            f"{periods[0]:.4g}-{periods[-1]:.4g} s"
        )
    return mask


def scale_average(result: CWTResult, band: tuple[float, float]) -> FloatArray:
    """Scale-averaged wavelet power over a period band, signal units^2, shape (N,).

    T&C eq. 24: Wbar^2(t) = (dj dt / C_delta) sum_j |W(s_j, t)|^2 / s_j over the scales
    with p_min <= fourier_factor * s_j <= p_max (``band`` in s).
    """
    mask = band_mask(result, band)
    W = result.W[mask]
    power = np.square(W.real) + np.square(W.imag)
    weights = 1.0 / result.scales[mask]
    return (result.dj * result.dt / result.wavelet.c_delta) * (weights @ power)  # T&C eq. 24


def in_coi(result: CWTResult) -> BoolArray:
    """True where a (scale, time) value is inside the cone of influence (edge-affected).

    Shape (J+1, N): ``periods[j] > coi[n]`` (T&C sec. 3g).
    """
    return result.periods[:, np.newaxis] > result.coi[np.newaxis, :]


def band_in_coi(result: CWTResult, band: tuple[float, float]) -> BoolArray:
    """True where the band's largest period is inside the cone (edge-affected), shape (N,)."""
    mask = band_mask(result, band)
    return result.coi < result.periods[mask].max()


def expected_power(result: CWTResult, spectrum: Callable[[FloatArray], FloatArray]) -> FloatArray:
    """Expected |W|^2 / sigma^2 per scale for stationary noise of a given spectrum, (J+1,).

    ``spectrum`` maps normalised frequency f (cycles per sample, in [-0.5, 0.5)) to the
    noise's discrete power spectrum normalised to unit mean over f (1 for white noise;
    T&C eq. 16 for AR(1)). The expectation is the spectrum weighted by each daughter
    wavelet's energy spectrum on the padded FFT grid, (1/M) sum_k |psi_hat_j(w_k)|^2 P(f_k)
    (T&C eqs. 4 and 6, away from the edges); unlike T&C's evaluation of P at the
    Fourier period, it accounts for the wavelet's bandwidth and the Nyquist cut.
    """
    n_pad = _next_pow2(result.n)
    J = result.scales.size - 1
    bank = _filter_bank(n_pad, result.dt, float(result.scales[0]), result.dj, J, result.wavelet)
    f = scipy.fft.fftfreq(n_pad)
    energy = np.square(bank.real) + np.square(bank.imag)
    return (energy @ np.asarray(spectrum(f), dtype=np.float64)) / n_pad
