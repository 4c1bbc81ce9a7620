"""Tests of the cross-validation and bootstrap statistics of detector.stats."""

from __future__ import annotations

import numpy as np
import pytest

from detector.stats import (
    bootstrap_ci,
    fit_predict,
    nested_cv,
    quadratic_features,
    roc_auc,
    stratified_folds,
)


def _data(n: int, signal: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 3))
    y = (signal * X[:, 0] + rng.normal(size=n) > 0).astype(float)
    return X, y


def test_stratified_folds_deal_each_class_evenly_and_reproduce() -> None:
    y = np.array([1.0] * 13 + [0.0] * 29)
    f = stratified_folds(y, 5, np.random.default_rng(4))
    assert set(f.tolist()) == set(range(5))
    for cls in (0.0, 1.0):
        counts = np.bincount(f[y == cls], minlength=5)
        assert counts.max() - counts.min() <= 1
    assert np.array_equal(f, stratified_folds(y, 5, np.random.default_rng(4)))


def test_fit_predict_is_scale_free_and_separates() -> None:
    X, y = _data(200, 5.0, 1)
    p = fit_predict(X[:150], y[:150], X[150:], 1.0)
    scaled = X * np.array([1000.0, 1.0, 0.001])
    q = fit_predict(scaled[:150], y[:150], scaled[150:], 1.0)
    assert np.allclose(p, q, atol=1e-5)
    assert roc_auc(y[150:], p) > 0.9


def test_nested_cv_predicts_every_row_out_of_fold() -> None:
    X, y = _data(120, 5.0, 2)
    scored = np.ones(len(y), dtype=bool)
    grid = (0.1, 10.0)
    p, chosen = nested_cv(X, y, scored, np.random.default_rng(3), 4, grid)
    assert p.shape == y.shape and np.all(np.isfinite(p))
    assert len(chosen) == 4 and set(chosen) <= set(grid)
    assert roc_auc(y, p) > 0.9
    noise = np.random.default_rng(9).normal(size=X.shape)  # features unrelated to y
    p0, _ = nested_cv(noise, y, scored, np.random.default_rng(3), 4, grid)
    assert roc_auc(y, p0) < 0.75


def test_bootstrap_ci_brackets_the_auc() -> None:
    y = np.array([0.0] * 20 + [1.0] * 20)
    assert bootstrap_ci(y, y + 0.5, np.random.default_rng(0), 200) == (1.0, 1.0)
    X, yy = _data(80, 1.0, 5)
    lo, hi = bootstrap_ci(yy, X[:, 0], np.random.default_rng(0), 400)
    assert lo < roc_auc(yy, X[:, 0]) < hi <= 1.0


def test_quadratic_features_are_standardised_columns_and_their_products() -> None:
    X = np.random.default_rng(6).normal(loc=3.0, scale=[1.0, 5.0, 0.1], size=(50, 3))
    Q = quadratic_features(X)
    assert Q.shape == (50, 3 + 6)
    Z = Q[:, :3]
    assert np.allclose(Z.mean(axis=0), 0.0) and np.allclose(Z.std(axis=0), 1.0)
    assert np.allclose(Q[:, 3], Z[:, 0] ** 2)  # (0, 0), then (0, 1), ...
    assert np.allclose(Q[:, 4], Z[:, 0] * Z[:, 1])
    assert np.allclose(Q[:, -1], Z[:, 2] ** 2)


def test_choose_known_keeps_the_rule_and_says_when_it_cannot(capsys) -> None:
    """The risk studies' choice: the best objective among horizons known by contact + 1 s
    in >= 90 % of validation trials; none known that often -> the best among the horizons
    known most often, with one line on stderr."""
    from paddysim.studies.risk_trials import choose_known

    cands = [(0.95, 0.1, "a"), (0.91, 0.3, "b"), (0.80, 0.9, "c")]
    assert choose_known(cands, "t") == "b"
    assert capsys.readouterr().err == ""
    cands = [(0.896, 0.1, "a"), (0.896, 0.2, "b"), (0.82, 0.9, "c")]
    assert choose_known(cands, "t") == "b"
    assert "no horizon gives an estimate" in capsys.readouterr().err
    with pytest.raises(ValueError, match="no candidate"):
        choose_known([], "t")


def test_t_interval_is_scipys_student_t_interval() -> None:
    from scipy import stats as sps

    from detector.stats import t_interval

    x = [3.0, 5.0, 4.0, 9.0, 1.0]
    mean, lo, hi = t_interval(x)
    want = sps.t.interval(0.95, len(x) - 1, loc=np.mean(x), scale=sps.sem(x))
    assert mean == pytest.approx(np.mean(x)) and (lo, hi) == pytest.approx(want)
    assert t_interval([2.0]) == (2.0, None, None)
    with pytest.raises(ValueError, match="at least one value"):
        t_interval([])
