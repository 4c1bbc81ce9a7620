"""The project's statistics toolkit (numpy/scipy only): L2 logistic regression, Platt
scaling, ROC AUC, Brier score and reliability bins, for every script and score that needs
them (the stranding-risk model, its scores in ``paddysim score``, the training scripts).

L2 convention of :func:`fit_logistic`: it minimises the *summed* log-loss plus
``l2 / 2 |w|^2`` (the intercept is not penalised); the risk model's ``l2`` in the profile
is in this convention.  The logistic *collision* detector's own trainer,
:func:`detector.logistic.fit_logistic`, keeps its per-sample convention (the *mean*
log-loss plus ``l2 |w|^2``, on features it standardises itself), in which the profile's
logistic ``l2`` was chosen: the two conventions are the same objective up to the factor
n (``l2_sum = 2 n l2_mean``), but L-BFGS-B's stopping rule is not scale-invariant, and the
summed form moves that fit's weights by up to 2e-5 (measured on three random problems),
so the profile's numbers would no longer reproduce.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize
from scipy.special import expit, log_expit
from scipy.stats import binomtest, rankdata

from detector.model import FloatArray


def fit_logistic(X: FloatArray, y: FloatArray, *, l2: float = 1.0) -> tuple[FloatArray, float]:
    """Maximum-penalised-likelihood logistic regression (the intercept is not penalised).

    Minimises ``-sum[y log p + (1 - y) log(1 - p)] + l2 / 2 |w|^2`` with
    ``p = sigmoid(X w + w0)`` by L-BFGS-B with the analytic gradient.

    Args:
        X: features, shape (n, k) (standardise them first so one l2 fits all).
        y: labels in {0, 1}, shape (n,).
        l2: ridge penalty on w, >= 0.

    Returns:
        (w, w0): weights, shape (k,), and intercept.
    """
    X = np.asarray(X, dtype=float)
    y = np.asarray(y, dtype=float)
    if X.ndim != 2 or y.shape != (X.shape[0],):
        raise ValueError(f"fit_logistic: X must be (n, k) and y (n,), got {X.shape}, {y.shape}")
    if l2 < 0.0:
        raise ValueError(f"fit_logistic: l2 must be >= 0, got {l2}")
    k = X.shape[1]

    def cost(b: FloatArray) -> tuple[float, FloatArray]:
        z = X @ b[1:] + b[0]
        nll = -float(np.sum(y * log_expit(z) + (1.0 - y) * log_expit(-z)))
        r = expit(z) - y
        grad = np.concatenate(([r.sum()], X.T @ r + l2 * b[1:]))
        return nll + 0.5 * l2 * float(b[1:] @ b[1:]), grad

    res = minimize(cost, np.zeros(k + 1), jac=True, method="L-BFGS-B")
    return res.x[1:].copy(), float(res.x[0])


def fit_platt(logits: FloatArray, y: FloatArray) -> tuple[float, float]:
    """Platt scaling (Platt 1999): a, b of ``p = sigmoid(a z + b)`` by maximum likelihood.

    Uses Platt's smoothed targets (N+ + 1) / (N+ + 2) and 1 / (N- + 2) so that a
    perfectly separated validation set does not drive a to infinity.
    """
    z = np.asarray(logits, dtype=float)
    y = np.asarray(y, dtype=float)
    n_pos = float(y.sum())
    n_neg = float(y.size - n_pos)
    target = np.where(y > 0.5, (n_pos + 1.0) / (n_pos + 2.0), 1.0 / (n_neg + 2.0))

    def cost(ab: FloatArray) -> tuple[float, FloatArray]:
        s = ab[0] * z + ab[1]
        nll = -float(np.sum(target * log_expit(s) + (1.0 - target) * log_expit(-s)))
        r = expit(s) - target
        return nll, np.array([float(r @ z), float(r.sum())])

    res = minimize(cost, np.array([1.0, 0.0]), jac=True, method="L-BFGS-B")
    return float(res.x[0]), float(res.x[1])


def roc_auc(y: FloatArray, score: FloatArray) -> float:
    """Area under the ROC curve (Mann-Whitney U / (n+ n-), ties counted half); NaN if one class."""
    y = np.asarray(y, dtype=float)
    s = np.asarray(score, dtype=float)
    pos = y > 0.5
    n_pos, n_neg = int(pos.sum()), int((~pos).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    ranks = rankdata(s)
    return float((ranks[pos].sum() - n_pos * (n_pos + 1) / 2.0) / (n_pos * n_neg))


def brier(y: FloatArray, p: FloatArray) -> float:
    """Brier score: mean squared difference of probability and outcome, 1 (NaN if empty)."""
    y = np.asarray(y, dtype=float)
    p = np.asarray(p, dtype=float)
    return float(np.mean((p - y) ** 2)) if y.size else float("nan")


@dataclass(frozen=True, kw_only=True)
class ReliabilityBins:
    """A reliability diagram's data: per probability bin, the mean forecast and frequency.

    Attributes:
        edges: bin edges in [0, 1], shape (B + 1,).
        mean_p: mean forecast probability per bin (NaN if empty), shape (B,).
        frequency: observed stranding frequency per bin (NaN if empty), shape (B,).
        count: trials per bin, shape (B,).
    """

    edges: FloatArray
    mean_p: FloatArray
    frequency: FloatArray
    count: np.ndarray


def reliability(y: FloatArray, p: FloatArray, *, bins: int = 5) -> ReliabilityBins:
    """Equal-width reliability bins of forecasts ``p`` against outcomes ``y``."""
    y = np.asarray(y, dtype=float)
    p = np.asarray(p, dtype=float)
    edges = np.linspace(0.0, 1.0, bins + 1)
    idx = np.clip(np.digitize(p, edges[1:-1]), 0, bins - 1)
    count = np.bincount(idx, minlength=bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_p = np.bincount(idx, weights=p, minlength=bins) / count
        freq = np.bincount(idx, weights=y, minlength=bins) / count
    return ReliabilityBins(edges=edges, mean_p=mean_p, frequency=freq, count=count)


def wilson_interval(k: int, n: int, *, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial rate k/n (SciPy's ``binomtest``), or (nan, nan)
    when n is 0."""
    if n == 0:
        return (float("nan"), float("nan"))
    ci = binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)
