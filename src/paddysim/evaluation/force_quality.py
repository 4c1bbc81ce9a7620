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

Over each trial's **contact window** (contact to cleared, or contact + ``window_s``, 8 s,
whichever comes first, cut at the trace's end), for every estimator of the push (the
EKF's ``m beta v``, the force observer of :mod:`detector.estimation.force_observer`, the
speed-aided EKF's ``m beta v``):

* ``corr_smoothed``: Pearson correlation of the estimate's and the truth's trailing
  ``smooth_s`` (1 s) moving averages: the force a user can act on, not the 10-17 N
  lobe-impact spikes;
* ``mean_force_rel_error``: ``|mean estimate / mean truth - 1|`` over the first
  ``mean_window_s`` (2 s) of contact (None when the true mean is not positive).

Defined only for trials whose robot touched the ridge (None otherwise).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from detector.estimation.force_observer import trailing_mean
from detector.estimation.model import IBETA, IV
from detector.trace import FloatArray


@dataclass(frozen=True, kw_only=True)
class ForceQualityParams:
    """Lag search of the force comparison."""

    max_lag_s: float = 2.0  # s [design: longer than the 0-1 s band and the EKF's beta lag]
    smooth_s: float = 1.0  # s, trailing moving average of both series [design: issue's 1 s]
    window_s: float = 8.0  # s, longest contact window after contact [design]
    mean_window_s: float = 2.0  # s after contact, the mean push's window [design]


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
    #: the true mean push over the first ``mean_window_s`` of contact, N
    mean_force_true_n: float | None = None
    #: estimator name -> its :class:`WindowQuality` on this trial ("ekf": ``m beta v``
    #: of the states above; others as given to :func:`force_quality`)
    estimators: dict[str, WindowQuality] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return asdict(self)


@dataclass(frozen=True, kw_only=True)
class WindowQuality:
    """One estimator against the truth over a trial's contact window (module docstring)."""

    corr_smoothed: float | None
    mean_force_rel_error: float | None
    mean_force_est_n: float | None


#: The estimator whose window scores are the summary's headline ``corr_smoothed_median``
#: and ``mean_force_rel_error_median`` (the estimate of record when wheels are recorded).
FORCE_OBSERVER = "force_observer"
#: The EKF's ``m beta v`` (today's estimate: ``corr``, ``lag_s``).
EKF = "ekf"
#: The speed-aided EKF's ``m beta v`` (:mod:`detector.estimation.speed_ekf`).
SPEED_AIDED_EKF = "speed_aided_ekf"


def contact_window(
    t: FloatArray, t_contact_s: float, t_cleared_s: float | None, window_s: float
) -> FloatArray:
    """Boolean mask of the samples (times ``t``, s) in the contact window: from contact to
    cleared or contact + ``window_s``, whichever is first."""
    end = t_contact_s + window_s
    if t_cleared_s is not None:
        end = min(end, t_cleared_s)
    return (t >= t_contact_s) & (t <= end)


def window_quality(
    est: FloatArray,
    f_true: FloatArray,
    t: FloatArray,
    t_contact_s: float,
    t_cleared_s: float | None,
    params: ForceQualityParams,
) -> WindowQuality:
    """``est`` (N) against ``f_true`` (N), both at times ``t`` (s): the window scores."""
    dt = float(np.median(np.diff(t)))
    n = max(1, round(params.smooth_s / dt))
    finite = np.isfinite(est)
    win = contact_window(t, t_contact_s, t_cleared_s, params.window_s) & finite
    corr = _pearson(
        trailing_mean(np.where(finite, est, 0.0), n)[win], trailing_mean(f_true, n)[win]
    )
    first = (t >= t_contact_s) & (t < t_contact_s + params.mean_window_s) & finite
    if not np.any(first):
        return WindowQuality(corr_smoothed=corr, mean_force_rel_error=None, mean_force_est_n=None)
    mean_true, mean_est = float(np.mean(f_true[first])), float(np.mean(est[first]))
    rel = abs(mean_est / mean_true - 1.0) if mean_true > 0.0 else None
    return WindowQuality(corr_smoothed=corr, mean_force_rel_error=rel, mean_force_est_n=mean_est)


def cleared_time(gt: dict[str, FloatArray], parameters: dict[str, Any]) -> float | None:
    """When the robot's rear passed the ridge's far face, s (the ground truth's
    "cleared"), or None (never, or no position or ridge layout recorded)."""
    from paddysim.physics.scene import ROBOT_REAR_OFFSET

    try:
        x_far = float(parameters["ridge_layout"]["x_far_m"])
    except (KeyError, TypeError, ValueError):
        return None
    if "pos" not in gt or "t" not in gt:
        return None
    past = np.flatnonzero(np.asarray(gt["pos"], dtype=float)[:, 0] - ROBOT_REAR_OFFSET > x_far)
    return float(np.asarray(gt["t"], dtype=float)[past[0]]) if past.size else None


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
    t_contact_s: float | None = None,
    t_cleared_s: float | None = None,
    others: dict[str, FloatArray] | None = None,
) -> ForceQuality:
    """Compare ``m * beta_hat * v_hat`` (``states``: EKF states (N, 6) at times ``t``)
    with the true resisting ridge force of ``gt``; None fields without contact.

    With ``t_contact_s`` (s; and ``t_cleared_s``, s, or None) each estimator is also scored
    over the contact window (``estimators``: "ekf" and every series of ``others``, name ->
    push estimate in N at the times ``t``)."""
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
    windows: dict[str, WindowQuality] = {}
    mean_true = None
    if t_contact_s is not None:
        series = {EKF: est, **(others or {})}
        windows = {
            name: window_quality(np.asarray(x, dtype=float), f_true, t, t_contact_s, t_cleared_s, p)
            for name, x in series.items()
        }
        first = (t >= t_contact_s) & (t < t_contact_s + p.mean_window_s)
        mean_true = float(np.mean(f_true[first])) if np.any(first) else None
    return ForceQuality(
        trial=trial,
        height_mm=height_mm,
        corr=corr,
        lag_s=lag,
        corr_at_lag=corr_lag,
        peak_true_n=float(np.max(f_true)),
        peak_est_n=float(np.max(est)),
        mean_force_true_n=mean_true,
        estimators=windows,
    )


def _median(values: list[float | None]) -> float | None:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.median(finite)) if finite else None


def _estimator_summary(group: list[ForceQuality], name: str) -> dict[str, float | int | None]:
    """One estimator's window medians over ``group`` (trials where it was scored)."""
    rows = [r.estimators[name] for r in group if name in r.estimators]
    return {
        "n_trials": sum(q.corr_smoothed is not None for q in rows),
        "corr_smoothed_median": _median([q.corr_smoothed for q in rows]),
        "mean_force_rel_error_median": _median([q.mean_force_rel_error for q in rows]),
    }


def summarise(rows: list[ForceQuality]) -> dict[str, dict[str, Any]]:
    """Medians per height (keys: height in mm as text, and "all"): today's correlation
    and lag of the EKF's ``m beta v`` (``corr_median``, ``lag_median_s``,
    ``corr_at_lag_median``), the force observer's window scores
    (``corr_smoothed_median``, ``mean_force_rel_error_median``; None where no trial had
    wheel channels) and, under ``estimators``, every estimator's window scores."""
    groups: dict[str, list[ForceQuality]] = {"all": rows}
    for r in rows:
        groups.setdefault(f"{r.height_mm:g}", []).append(r)
    out: dict[str, dict[str, Any]] = {}
    for key, group in groups.items():
        names = list(dict.fromkeys(n for r in group for n in r.estimators))
        observer = _estimator_summary(group, FORCE_OBSERVER)
        out[key] = {
            "n_trials": sum(r.corr is not None for r in group),
            "corr_median": _median([r.corr for r in group]),
            "lag_median_s": _median([r.lag_s for r in group]),
            "corr_at_lag_median": _median([r.corr_at_lag for r in group]),
            "corr_smoothed_median": observer["corr_smoothed_median"],
            "mean_force_rel_error_median": observer["mean_force_rel_error_median"],
            "estimators": {n: _estimator_summary(group, n) for n in names},
        }
    return out
