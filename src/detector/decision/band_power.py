"""Band-averaged wavelet power of the estimates (T&C eq. 24), in dB relative to the series
variance (T&C sec. 3e): the 2-8 s band of the estimated a_x and the 0-1 s band of beta
(paper sec. 4.2), on the paper's scale grid, with the cone of influence of the motor
edges when the rule's guard asks for it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from detector.decision import DecisionParams, edge_distance
from detector.estimation.model import FloatArray
from detector.spectral.wavelets import (
    DEFAULT_WAVELET,
    DJ,
    J_MAX,
    S0_IN_DT,
    CWTResult,
    band_in_coi,
    band_mask,
    cwt,
    get_wavelet,
    scale_average,
)

_DB_FLOOR = 1e-30  # power ratio floor before log10 (a constant series has zero power)


@dataclass(frozen=True, kw_only=True)
class BandPowers:
    """Scale-averaged wavelet powers of the estimates (T&C eq. 24), in dB.

    Attributes:
        accel_db: a_x power over the accel band, dB re var(a_x), shape (N,).
        beta_db: beta power over the beta band, dB re var(beta), shape (N,).
        accel_in_coi: the accel band's largest period is edge-affected, (N,).
        beta_in_coi: the beta band's largest period is edge-affected, (N,).
        accel_rule_db: with the "coi" guard, the accel band's power from the scales whose
            cone of influence does not reach a motor edge (:func:`scale_average_off_edges`),
            dB re var(a_x), (N,): what the rule's peaks are found on; None for the "fixed"
            guard (the rule uses ``accel_db``, the paper's band power, which is kept for
            the figures and Table 3 in both cases).
        accel_usable: with the "coi" guard, True where the accel band's shortest period
            is outside the cone of influence of every motor edge (a peak may be accepted
            there), (N,); None for the "fixed" guard.
    """

    accel_db: FloatArray
    beta_db: FloatArray
    accel_in_coi: np.ndarray
    beta_in_coi: np.ndarray
    accel_rule_db: FloatArray | None = None
    accel_usable: np.ndarray | None = None

    @property
    def rule_db(self) -> FloatArray:
        """The accel band power the rule thresholds, dB re var(a_x), shape (N,)."""
        return self.accel_db if self.accel_rule_db is None else self.accel_rule_db


def _scales_needed(p_max: float, dt: float, fourier_factor: float, n: int) -> int:
    """Smallest J on the paper's scale grid (wavelets.S0_IN_DT, DJ) whose largest period
    reaches p_max, at most wavelets.J_MAX."""
    s0 = S0_IN_DT * dt  # T&C sec. 3f; paper 4.1
    per_octave = 1.0 / DJ
    j = math.ceil(per_octave * math.log2(max(p_max / (fourier_factor * s0), 1.0)))
    j_fit = math.floor(per_octave * math.log2(n * dt / s0)) if n * dt > s0 else 0
    if j > j_fit:
        raise ValueError(
            f"series of {n} samples ({n * dt:g} s) is too short for the {p_max:g} s band: "
            f"it needs at least {fourier_factor * s0 * 2.0 ** (j * DJ):.2f} s"
        )
    return min(j, J_MAX)


def _relative_db(result: CWTResult, band: tuple[float, float]) -> FloatArray:
    """Scale-averaged power over ``band`` in dB relative to the series variance."""
    power = scale_average(result, band)  # T&C eq. 24
    variance = result.variance if result.variance > 0.0 else 1.0
    return 10.0 * np.log10(np.maximum(power / variance, _DB_FLOOR))


def scale_average_off_edges(
    result: CWTResult, band: tuple[float, float], distance_s: FloatArray, margin: float
) -> tuple[FloatArray, np.ndarray]:
    """Scale-averaged power over ``band`` (T&C eq. 24) from the scales whose cone of
    influence does not reach a motor edge, and where the band's shortest period is usable.

    At sample n the scales s_j of the band with ``margin * coi_factor * s_j <=
    distance_s[n]`` (the e-folding time of the wavelet at s_j, T&C Table 1) are kept; their
    sum is scaled by the band's total weight over the kept weight (sum of 1/s_j), so that
    away from every edge it equals :func:`detector.spectral.wavelets.scale_average`.  Returns the
    power (signal units^2; 0 where no scale is kept) and the usable mask, each shape (N,).
    """
    mask = band_mask(result, band)
    W = result.W[mask]
    power = np.square(W.real) + np.square(W.imag)
    scales = result.scales[mask]
    weights = 1.0 / scales
    keep = (margin * result.wavelet.coi_factor * scales)[:, None] <= np.asarray(distance_s)[None, :]
    kept_w = weights @ keep
    total = (weights[:, None] * power * keep).sum(axis=0)
    usable = kept_w > 0.0
    scale = np.where(usable, weights.sum() / np.where(usable, kept_w, 1.0), 0.0)
    return (result.dj * result.dt / result.wavelet.c_delta) * total * scale, usable


def band_powers(
    a_x_hat: FloatArray,
    beta_hat: FloatArray,
    dt: float,
    *,
    wavelet: str = DEFAULT_WAVELET,
    decision: DecisionParams | None = None,
    u: FloatArray | None = None,
) -> BandPowers:
    """Scale-averaged powers of the estimated a_x (m/s^2) and beta (1/s), dB re variance.

    Scales as in the paper (:data:`detector.spectral.wavelets.S0_IN_DT`, ``DJ``), up to the largest
    band period.  With the "coi" guard (``decision.guard``) the accel band keeps, at each
    time, only the scales whose cone of influence does not reach a change of the motor
    command ``u`` (shape (N,), required then): :func:`scale_average_off_edges`.
    """
    d = decision if decision is not None else DecisionParams()
    mother = get_wavelet(wavelet)
    n = len(a_x_hat)
    j_a = _scales_needed(d.accel_band[1], dt, mother.fourier_factor, n)
    j_b = _scales_needed(d.beta_band[1], dt, mother.fourier_factor, n)
    ra = cwt(a_x_hat, dt, dj=DJ, J=j_a, wavelet=mother)
    rb = cwt(beta_hat, dt, dj=DJ, J=j_b, wavelet=mother)
    usable = rule_db = None
    if d.guard == "coi":
        if u is None:
            raise ValueError("the 'coi' guard needs the motor command u to find the edges")
        power, usable = scale_average_off_edges(
            ra, d.accel_band, edge_distance(u, dt), d.coi_margin
        )
        variance = ra.variance if ra.variance > 0.0 else 1.0
        rule_db = 10.0 * np.log10(np.maximum(power / variance, _DB_FLOOR))
    return BandPowers(
        accel_db=_relative_db(ra, d.accel_band),
        beta_db=_relative_db(rb, d.beta_band),
        accel_in_coi=band_in_coi(ra, d.accel_band),
        beta_in_coi=band_in_coi(rb, d.beta_band),
        accel_rule_db=rule_db,
        accel_usable=usable,
    )
