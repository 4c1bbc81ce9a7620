"""Figures of the wavelet collision analysis: the paper's Fig. 6 and Fig. 7 layouts.

Drawn with matplotlib's object API (``matplotlib.figure.Figure`` rendered by the Agg
canvas): no display, no pyplot state, so nothing is left open after a call. PNGs are
written atomically (:func:`detector.fileio.atomic_path`): a failed call leaves no file.

Units: time in s, acceleration in m/s^2, beta in 1/s, periods in s, power in dB
relative to the series variance (scalograms) or in signal units^2 (scale averages).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import ArrayLike, NDArray

from detector.fileio import atomic_path
from detector.spectral.significance import (
    BACKGROUND_MODELS,
    ar1_coefficient,
    power_significance,
    scale_average_significance,
)
from detector.spectral.wavelets import (
    DEFAULT_WAVELET,
    J_MAX,
    CWTResult,
    MexicanHat,
    Morlet,
    MotherWavelet,
    Paul,
    band_in_coi,
    band_mask,
    cwt,
    get_wavelet,
    require_finite,
    scale_average,
)

FloatArray = NDArray[np.float64]

#: Confidence level of the red-noise significance lines (T&C sec. 4; the usual 95 %).
SIGNIFICANCE_LEVEL = 0.95
#: Dynamic range shown in the scalograms, dB below the strongest value (display choice).
SCALOGRAM_RANGE_DB = 40.0
#: Largest relative deviation of a sample interval from the median accepted as uniform
#: sampling (dimensionless; the CWT assumes a uniform grid).
_UNIFORM_DT_RTOL = 1e-3
#: Time span of the mother-wavelet plot, in units of the scale (eta = t / s).
_MOTHER_ETA_MAX = 5.0
_MOTHER_SAMPLES = 801


@dataclass(frozen=True, kw_only=True)
class _Column:
    """Everything one column of the Fig. 7 layout draws (internal)."""

    result: CWTResult
    power_db: FloatArray  # (J+1, N), dB re the series variance
    ratio: FloatArray | None  # (J+1, N) power / 95 % threshold, None for a constant series
    band_power: FloatArray  # (N,), signal units^2
    band_threshold: float | None  # signal units^2
    band_edge: NDArray[np.bool_]  # (N,) True where the band is edge-affected
    band: tuple[float, float]


def _as_series(name: str, values: ArrayLike, n: int) -> FloatArray:
    a = np.asarray(values, dtype=np.float64)
    if a.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},) like t, got {a.shape}")
    require_finite(a, f"{name} has a ")
    return a


def _check_time(t: ArrayLike) -> tuple[FloatArray, float]:
    times = np.asarray(t, dtype=np.float64)
    if times.ndim != 1 or times.size < 2:
        raise ValueError(f"t must be 1-D with at least 2 samples, got shape {times.shape}")
    if not np.isfinite(times).all():
        raise ValueError("t has non-finite values")
    steps = np.diff(times)
    dt = float(np.median(steps))
    if dt <= 0.0:
        raise ValueError("t must increase")
    worst = float(np.max(np.abs(steps - dt))) / dt
    if worst > _UNIFORM_DT_RTOL:
        raise ValueError(
            f"t must be uniformly sampled: a step deviates {100 * worst:.2g} % from dt={dt:g} s"
        )
    return times, dt


def _check_png(out_path: str | os.PathLike[str]) -> Path:
    path = Path(out_path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"out_path must end in .png, got {str(path)!r}")
    return path


def _resolve_wavelet(wavelet: str | MotherWavelet) -> MotherWavelet:
    return get_wavelet(wavelet) if isinstance(wavelet, str) else wavelet


def _analyse(
    x: FloatArray,
    dt: float,
    wavelet: MotherWavelet,
    band: tuple[float, float],
    J: int,
    background: str,
) -> _Column:
    result = cwt(x, dt, wavelet=wavelet, J=J)
    band_power = scale_average(result, band)
    edge = band_in_coi(result, band)
    if result.variance > 0.0:
        power = result.power
        floor = result.variance * 10.0 ** (-SCALOGRAM_RANGE_DB / 10.0) * 1e-3
        power_db = 10.0 * np.log10(np.maximum(power, floor) / result.variance)
        alpha = ar1_coefficient(x)
        ratio = power_significance(result, alpha, SIGNIFICANCE_LEVEL, background=background).ratio(
            power
        )
        threshold = scale_average_significance(
            result, alpha, band, SIGNIFICANCE_LEVEL, background=background
        ).threshold
    else:  # a constant series: no power, no significance
        power_db = np.full(result.W.shape, -SCALOGRAM_RANGE_DB)
        ratio = None
        threshold = None
    return _Column(
        result=result,
        power_db=power_db,
        ratio=ratio,
        band_power=band_power,
        band_threshold=threshold,
        band_edge=edge,
        band=band,
    )


def _mark_events(
    ax: Axes,
    *,
    motor_on_s: float | None,
    motor_off_s: float | None,
    t_contact_s: float | None,
    detections_s: Sequence[float],
    label: bool,
) -> None:
    """Vertical lines: motor on/off dashed, true contact solid, detections dotted."""
    motor = [v for v in (motor_on_s, motor_off_s) if v is not None]
    for k, value in enumerate(motor):
        text = "motor on/off" if (label and k == 0) else None
        ax.axvline(value, color="tab:green", ls="--", lw=1.0, label=text)
    if t_contact_s is not None:
        ax.axvline(t_contact_s, color="tab:red", ls="-", lw=1.2, label="contact" if label else None)
    for k, value in enumerate(detections_s):
        ax.axvline(
            value,
            color="tab:purple",
            ls=":",
            lw=1.5,
            label="detection" if (label and k == 0) else None,
        )


def _draw_scalogram(ax: Axes, fig: Figure, t: FloatArray, col: _Column) -> None:
    r = col.result
    vmax = float(np.max(col.power_db))
    mesh = ax.pcolormesh(
        t,
        r.periods,
        col.power_db,
        shading="nearest",
        cmap="viridis",
        vmin=vmax - SCALOGRAM_RANGE_DB,
        vmax=vmax,
        rasterized=True,
    )
    fig.colorbar(mesh, ax=ax, label="power (dB re variance)", pad=0.01)
    if col.ratio is not None:
        ax.contour(t, r.periods, col.ratio, levels=[1.0], colors="k", linewidths=0.7)
    coi = np.clip(r.coi, r.periods[0], r.periods[-1])
    ax.fill_between(
        t, coi, r.periods[-1], facecolor="white", alpha=0.35, hatch="xx", edgecolor="0.3", lw=0
    )
    band_periods = r.periods[band_mask(r, col.band)]
    for p in (band_periods[0], band_periods[-1]):
        ax.axhline(p, color="w", ls="--", lw=0.8)
    ax.set_yscale("log")
    ax.set_ylim(r.periods[0], r.periods[-1])
    ax.set_ylabel("period (s)")


def _draw_band(ax: Axes, t: FloatArray, col: _Column, unit: str) -> None:
    p_lo, p_hi = col.band
    ax.plot(t, col.band_power, color="tab:blue", lw=1.0, label=f"{p_lo:g}-{p_hi:g} s average")
    if col.band_threshold is not None:
        ax.axhline(
            col.band_threshold,
            color="tab:orange",
            ls="--",
            lw=1.0,
            label=f"{100 * SIGNIFICANCE_LEVEL:g} % red noise",
        )
    ax.fill_between(
        t,
        0.0,
        1.0,
        where=col.band_edge,
        transform=ax.get_xaxis_transform(),
        color="0.85",
        lw=0,
        label="cone of influence",
    )
    ax.set_ylabel(f"avg. power ({unit})")
    ax.set_xlabel("time (s)")
    ax.legend(loc="upper right", fontsize="small")


def plot_collision_analysis(
    t: ArrayLike,
    *,
    a_x_meas: ArrayLike,
    a_x_hat: ArrayLike,
    beta_hat: ArrayLike,
    wavelet: str | MotherWavelet = DEFAULT_WAVELET,
    out_path: str | os.PathLike[str],
    motor_on_s: float | None = None,
    motor_off_s: float | None = None,
    detections_s: Sequence[float] = (),
    t_contact_s: float | None = None,
    accel_band: tuple[float, float] = (2.0, 8.0),
    beta_band: tuple[float, float] = (0.0, 1.0),
    title: str = "",
    J: int = J_MAX,
    background: str = "filtered",
    figsize_in: tuple[float, float] = (12.0, 9.0),
    dpi: int = 100,
) -> Path:
    """Draw the paper's Fig. 7 layout for one trace and write it as a PNG.

    Left column: the X acceleration; right column: beta. Rows: (a) time series
    (measured X' specific force and EKF a_x, m/s^2; EKF beta, 1/s), (b) wavelet power
    scalogram (period on a log axis, dB re the series variance; hatched: cone of
    influence; black contour: 95 % AR(1) red-noise significance, T&C eq. 18), (c)
    scale-averaged power in the band (T&C eq. 24) with the 95 % significance line
    (T&C eq. 26), the AR(1) coefficient estimated from each series (lag-1
    autocorrelation) and the series variance as sigma^2. Vertical lines:
    motor on/off (dashed), true contact (solid), detections (dotted).

    Args:
        t: sample times, s, shape (N,), uniformly sampled.
        a_x_meas: measured X' acceleration, m/s^2, shape (N,).
        a_x_hat: estimated X acceleration (level frame), m/s^2, shape (N,).
        beta_hat: estimated collision-force magnitude beta, 1/s, shape (N,).
        wavelet: a name for :func:`detector.spectral.wavelets.get_wavelet` or a mother wavelet.
        out_path: the PNG to write (suffix .png).
        motor_on_s, motor_off_s, t_contact_s: event times, s, on the axis of ``t``.
        detections_s: detected collision times, s.
        accel_band, beta_band: period bands (p_min, p_max) in s for the averages.
        title: figure title.
        J: number of scales minus one for the CWT (dj = 1/24, s0 = 2 dt).
        background: red-noise background model for the significance lines, "filtered"
            (default: right for the strongly red 20 Hz estimates) or "tc" (T&C's
            eq. 16 at the Fourier period); see :mod:`detector.spectral.significance`.
        figsize_in, dpi: figure size in inches and resolution; the PNG is exactly
            round(width * dpi) x round(height * dpi) pixels.

    Returns:
        The path written.

    Raises:
        ValueError: mismatched or non-finite inputs, non-uniform t, a trace shorter
            than the largest scale, an empty band, an unknown wavelet, a non-.png path.
        FileNotFoundError: the output directory does not exist.
    """
    path = _check_png(out_path)
    times, dt = _check_time(t)
    n = times.size
    meas = _as_series("a_x_meas", a_x_meas, n)
    ax_hat = _as_series("a_x_hat", a_x_hat, n)
    beta = _as_series("beta_hat", beta_hat, n)
    mother = _resolve_wavelet(wavelet)
    if background not in BACKGROUND_MODELS:
        raise ValueError(
            f"unknown background model {background!r}; choose one of {', '.join(BACKGROUND_MODELS)}"
        )
    accel_col = _analyse(ax_hat, dt, mother, accel_band, J, background)
    beta_col = _analyse(beta, dt, mother, beta_band, J, background)
    events = {
        "motor_on_s": motor_on_s,
        "motor_off_s": motor_off_s,
        "t_contact_s": t_contact_s,
        "detections_s": tuple(float(d) for d in detections_s),
    }

    fig = Figure(figsize=figsize_in, dpi=dpi, layout="constrained")
    axes = fig.subplots(3, 2, sharex=True)
    (a_left, a_right), (b_left, b_right), (c_left, c_right) = axes

    a_left.plot(times, meas, color="0.6", lw=0.8, label="measured X' acceleration")
    a_left.plot(times, ax_hat, color="tab:blue", lw=1.0, label="estimated $a_x$")
    a_left.set_ylabel("acceleration (m/s$^2$)")
    a_left.set_title(f"(a) acceleration  [{mother.name}]", loc="left", fontsize="medium")
    a_right.plot(times, beta, color="tab:blue", lw=1.0, label=r"estimated $\beta$")
    a_right.set_ylabel(r"$\beta$ (1/s)")
    a_right.set_title(r"(a) collision force $\beta$", loc="left", fontsize="medium")

    _draw_scalogram(b_left, fig, times, accel_col)
    _draw_scalogram(b_right, fig, times, beta_col)
    b_left.set_title("(b) wavelet power of $a_x$", loc="left", fontsize="medium")
    b_right.set_title(r"(b) wavelet power of $\beta$", loc="left", fontsize="medium")

    _draw_band(c_left, times, accel_col, "m$^2$/s$^4$")
    _draw_band(c_right, times, beta_col, "1/s$^2$")
    c_left.set_title("(c) scale-averaged power", loc="left", fontsize="medium")
    c_right.set_title("(c) scale-averaged power", loc="left", fontsize="medium")

    for ax in axes.flat:
        _mark_events(ax, label=ax is a_left or ax is a_right, **events)
    a_left.legend(loc="upper right", fontsize="small")
    a_right.legend(loc="upper right", fontsize="small")
    a_left.set_xlim(times[0], times[-1])
    if title:
        fig.suptitle(title)

    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    return path


def plot_mother_wavelets(
    out_path: str | os.PathLike[str],
    *,
    figsize_in: tuple[float, float] = (6.0, 8.0),
    dpi: int = 100,
) -> Path:
    """Draw the three mother wavelets (the paper's Fig. 6) and write them as a PNG.

    Rows, as in the paper: Mexican hat (top), Morlet (middle), Paul (bottom); the real
    part solid, the imaginary part dashed (complex wavelets only), against the
    non-dimensional time eta = t / s.
    """
    path = _check_png(out_path)
    eta = np.linspace(-_MOTHER_ETA_MAX, _MOTHER_ETA_MAX, _MOTHER_SAMPLES)
    mothers: tuple[MotherWavelet, ...] = (MexicanHat(), Morlet(), Paul())
    titles = ("Mexican hat (DOG, m = 2)", "Morlet ($\\omega_0$ = 6)", "Paul (m = 4)")
    fig = Figure(figsize=figsize_in, dpi=dpi, layout="constrained")
    axes = fig.subplots(len(mothers), 1, sharex=True)
    for ax, mother, text in zip(axes, mothers, titles, strict=True):
        psi = mother.psi(eta)
        ax.plot(eta, psi.real, color="tab:blue", lw=1.2, label="real")
        if mother.is_complex:
            ax.plot(eta, psi.imag, color="tab:orange", ls="--", lw=1.2, label="imaginary")
        ax.axhline(0.0, color="0.7", lw=0.6)
        ax.set_title(text, loc="left", fontsize="medium")
        ax.set_ylabel(r"$\psi_0(\eta)$")
        ax.legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel(r"$\eta = t / s$")
    axes[-1].set_xlim(eta[0], eta[-1])
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    return path


__all__ = ["SIGNIFICANCE_LEVEL", "plot_collision_analysis", "plot_mother_wavelets"]
