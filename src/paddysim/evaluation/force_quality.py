"""How well the EKF's collision force follows the simulator's true ridge contact force.

The paper could not measure this (its tank has no force sensor).  Per trial:

* estimated force ``F_hat(t) = m * beta_hat(t) * v_hat(t)``, N (beta in 1/s per unit
  mass, v in m/s, m the robot's mass from the trial's metadata);
* true force ``F(t)``: the ridge's force on the robot (``/ground_truth/ridge_wrench``,
  world frame) projected on the robot's horizontal heading and negated, so a ridge
  resisting forward motion gives ``F > 0``, N; interpolated onto the IMU times;
* ``corr``: Pearson correlation of the two series over the whole trace;
* ``lag_s``: the shift of ``F_hat`` that maximises its correlation with ``F`` within
  +-``max_lag_s`` (positive: the estimate lags the truth), and ``corr_at_lag``.

Defined only for trials whose robot touched the ridge (None otherwise).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from detector.estimation.model import IBETA, IV
from detector.trace import FloatArray


@dataclass(frozen=True, kw_only=True)
class ForceQualityParams:
    """Lag search of the force comparison."""

    max_lag_s: float = 2.0  # s [design: longer than the 0-1 s band and the EKF's beta lag]


@dataclass(frozen=True, kw_only=True)
class ForceQuality:
    """Estimated vs true collision force on one trial (N, s; None where undefined)."""

    trial: str
    height_mm: float
    corr: float | None
    lag_s: float | None
    corr_at_lag: float | None
    peak_true_n: float | None
    peak_est_n: float | None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return asdict(self)


def robot_mass_kg(metadata: dict[str, Any]) -> float | None:
    """The robot's mass, kg, from a trial's ``paddysim.trial`` metadata (None if absent)."""
    try:
        return float(metadata["parameters"]["scene"]["robot"]["mass"])
    except (KeyError, TypeError, ValueError):
        return None


def resisting_force(gt: dict[str, FloatArray]) -> tuple[FloatArray, FloatArray] | None:
    """Times (s) and the ridge force opposing the robot's heading (N), or None.

    ``gt`` is :func:`paddysim.trial.mcap_file.read_ground_truth`'s dict (needs
    ``ridge_force``, ``ridge_force_t``, ``t`` and ``quat`` (w, x, y, z, world <- body)).
    """
    if not {"ridge_force", "ridge_force_t", "t", "quat"} <= gt.keys():
        return None
    w, x, y, z = np.asarray(gt["quat"], dtype=float).T
    # body X axis in the world frame (first column of the rotation matrix), horizontal part
    hx, hy = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z)
    norm = np.hypot(hx, hy)
    norm[norm == 0.0] = 1.0
    t_f = np.asarray(gt["ridge_force_t"], dtype=float)
    hx_f = np.interp(t_f, gt["t"], hx / norm)
    hy_f = np.interp(t_f, gt["t"], hy / norm)
    f = np.asarray(gt["ridge_force"], dtype=float)
    return t_f, -(f[:, 0] * hx_f + f[:, 1] * hy_f)


def _pearson(a: FloatArray, b: FloatArray) -> float | None:
    if a.size < 3 or np.std(a) == 0.0 or np.std(b) == 0.0:
        return None
    return float(np.corrcoef(a, b)[0, 1])


def lagged_correlation(
    est: FloatArray, true: FloatArray, dt: float, max_lag_s: float
) -> tuple[float | None, float | None, float | None]:
    """(zero-lag correlation, best lag in s, correlation at it) of two series on one grid.

    A lag L > 0 pairs ``est[k + L]`` with ``true[k]``: the estimate follows the truth.
    """
    corr0 = _pearson(est, true)
    if corr0 is None:
        return None, None, None
    max_lag = round(max_lag_s / dt)
    best_lag, best = 0, corr0
    for lag in range(-max_lag, max_lag + 1):
        if lag > 0:
            c = _pearson(est[lag:], true[:-lag])
        elif lag < 0:
            c = _pearson(est[:lag], true[-lag:])
        else:
            c = corr0
        if c is not None and c > best:
            best_lag, best = lag, c
    return corr0, best_lag * dt, best


def force_quality(
    *,
    trial: str,
    height_mm: float,
    t: FloatArray,
    states: FloatArray,
    mass_kg: float,
    gt: dict[str, FloatArray],
    had_contact: bool,
    params: ForceQualityParams | None = None,
) -> ForceQuality:
    """Compare ``m * beta_hat * v_hat`` (``states``: EKF states (N, 6) at times ``t``)
    with the true resisting ridge force of ``gt``; None fields without contact."""
    p = params or ForceQualityParams()
    est = mass_kg * states[:, IBETA] * states[:, IV]
    true = resisting_force(gt)
    none = ForceQuality(
        trial=trial,
        height_mm=height_mm,
        corr=None,
        lag_s=None,
        corr_at_lag=None,
        peak_true_n=None,
        peak_est_n=float(np.max(est)) if est.size else None,
    )
    if not had_contact or true is None or t.size < 3:
        return none
    f_true = np.interp(t, true[0], true[1], left=0.0, right=0.0)
    dt = float(np.median(np.diff(t)))
    corr, lag, corr_lag = lagged_correlation(est, f_true, dt, p.max_lag_s)
    return ForceQuality(
        trial=trial,
        height_mm=height_mm,
        corr=corr,
        lag_s=lag,
        corr_at_lag=corr_lag,
        peak_true_n=float(np.max(f_true)),
        peak_est_n=float(np.max(est)),
    )


def summarise(rows: list[ForceQuality]) -> dict[str, dict[str, float | int | None]]:
    """Median correlation and lag per height (keys: height in mm as text, and "all")."""
    groups: dict[str, list[ForceQuality]] = {"all": rows}
    for r in rows:
        groups.setdefault(f"{r.height_mm:g}", []).append(r)

    def med(values: list[float | None]) -> float | None:
        finite = [v for v in values if v is not None and math.isfinite(v)]
        return float(np.median(finite)) if finite else None

    return {
        key: {
            "n_trials": sum(r.corr is not None for r in group),
            "corr_median": med([r.corr for r in group]),
            "lag_median_s": med([r.lag_s for r in group]),
            "corr_at_lag_median": med([r.corr_at_lag for r in group]),
        }
        for key, group in groups.items()
    }
