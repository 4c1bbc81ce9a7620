"""The project's statistics toolkit (numpy/scipy only): L2 logistic regression, Platt
scaling, ROC AUC, Brier score and reliability bins, for every script and score that needs
them (the stranding-risk model, its scores in ``paddysim score``, the training scripts),
and the nested cross-validation and bootstrap of the risk model's information bound.

L2 convention of :func:`fit_logistic`: it minimises the *summed* log-loss plus
``l2 / 2 |w|^2`` (the intercept is not penalised); the risk model's ``l2`` in the profile
is in this convention.  The logistic *collision* detector's own trainer,
:func:`detector.decision.logistic.fit_logistic`, keeps its per-sample convention (the *mean*
log-loss plus ``l2 |w|^2``, on features it standardises itself), in which the profile's
logistic ``l2`` was chosen: the two conventions are the same objective up to the factor
n (``l2_sum = 2 n l2_mean``), but L-BFGS-B's stopping rule is not scale-invariant, and the
summed form moves that fit's weights by up to 2e-5 (measured on three random problems),
so the profile's numbers would no longer reproduce.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize
from scipy.special import expit, log_expit
from scipy.stats import binomtest, rankdata
from scipy.stats import t as student_t

from detector.trace import FloatArray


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


def t_interval(
    values: list[float] | FloatArray, *, confidence: float = 0.95
) -> tuple[float, float | None, float | None]:
    """Mean of ``values`` and its Student-t interval (None bounds for a single value;
    ValueError for none)."""
    x = [float(v) for v in values]
    n = len(x)
    if n == 0:
        raise ValueError("t_interval needs at least one value")
    mean = math.fsum(x) / n
    if n < 2:
        return mean, None, None
    sd = math.sqrt(math.fsum((v - mean) ** 2 for v in x) / (n - 1))
    half = float(student_t.ppf(0.5 + confidence / 2, n - 1)) * sd / math.sqrt(n)
    return mean, mean - half, mean + half


# -- cross-validation and the bootstrap (the stranding-risk information bound) ----------


def stratified_folds(y: FloatArray, k: int, rng: np.random.Generator) -> np.ndarray:
    """Fold index in ``0 .. k-1`` per row, stratified by the labels ``y`` in {0, 1}: each
    class shuffled by ``rng`` and dealt round-robin, shape (n,)."""
    f = np.empty(len(y), dtype=int)
    for cls in (0.0, 1.0):
        idx = np.flatnonzero(y == cls)
        rng.shuffle(idx)
        f[idx] = np.arange(idx.size) % k
    return f


def fit_predict(Xtr: FloatArray, ytr: FloatArray, Xte: FloatArray, l2: float) -> FloatArray:
    """p of the rows ``Xte`` from :func:`fit_logistic` (penalty ``l2``) on ``Xtr``, ``ytr``,
    both standardised by the training rows' mean and standard deviation."""
    mean = Xtr.mean(axis=0)
    scale = Xtr.std(axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    w, w0 = fit_logistic((Xtr - mean) / scale, ytr, l2=l2)
    z = (Xte - mean) / scale @ w + w0
    return 1.0 / (1.0 + np.exp(-np.clip(z, -50, 50)))


def nested_cv(
    X: FloatArray,
    y: FloatArray,
    scored: np.ndarray,
    rng: np.random.Generator,
    k: int,
    grid: tuple[float, ...],
) -> tuple[FloatArray, list[float]]:
    """Nested cross-validation of :func:`fit_predict`: the out-of-fold p of every row
    (``k`` stratified outer folds), the L2 penalty chosen per outer fold from ``grid`` by
    an inner 5-fold CV (max inner ROC AUC - Brier on the inner held-out rows where
    ``scored``).  Returns (p, shape (n,); the penalty chosen per outer fold)."""
    p = np.full(len(y), np.nan)
    chosen = []
    outer = stratified_folds(y, k, rng)
    for f in range(k):
        tr, te = outer != f, outer == f
        inner = stratified_folds(y[tr], 5, rng)
        Xi, yi, si = X[tr], y[tr], scored[tr]
        best, best_l2 = -np.inf, grid[0]
        for l2 in grid:
            q = np.full(len(yi), np.nan)
            for g in range(5):
                q[inner == g] = fit_predict(Xi[inner != g], yi[inner != g], Xi[inner == g], l2)
            obj = roc_auc(yi[si], q[si]) - brier(yi[si], q[si])
            if obj > best:
                best, best_l2 = obj, l2
        chosen.append(best_l2)
        p[te] = fit_predict(X[tr], y[tr], X[te], best_l2)
    return p, chosen


def bootstrap_ci(
    y: FloatArray, s: FloatArray, rng: np.random.Generator, n: int = 1000
) -> tuple[float, float]:
    """95 % percentile-bootstrap interval of the ROC AUC of scores ``s`` for labels ``y``
    (rows resampled ``n`` times by ``rng``; resamples with one class are skipped)."""
    vals = []
    for _ in range(n):
        i = rng.integers(0, len(y), len(y))
        a = roc_auc(y[i], s[i])
        if math.isfinite(a):
            vals.append(a)
    return float(np.percentile(vals, 2.5)), float(np.percentile(vals, 97.5))


def quadratic_features(X: FloatArray) -> FloatArray:
    """The standardised columns of ``X`` (n, k) with all their pairwise products and
    squares appended, shape (n, k + k (k + 1) / 2)."""
    Z = (X - X.mean(axis=0)) / np.where(X.std(axis=0) > 0, X.std(axis=0), 1.0)
    iu = np.triu_indices(Z.shape[1])
    return np.column_stack([Z, (Z[:, :, None] * Z[:, None, :])[:, iu[0], iu[1]]])
