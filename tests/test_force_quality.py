"""Estimated vs true collision force: correlation, lag, the force's sign (issue 10 item 6)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from detector.estimation.model import IBETA, IV
from paddysim.evaluation.force_quality import (
    force_quality,
    lagged_correlation,
    resisting_force,
    robot_mass_kg,
    summarise,
)

DT = 0.05


def _pulse(t: np.ndarray, t0: float) -> np.ndarray:
    return np.exp(-0.5 * ((t - t0) / 0.4) ** 2)


def test_lag_of_a_delayed_copy_is_found() -> None:
    t = np.arange(0.0, 18.0, DT)
    true = _pulse(t, 6.0) + 0.5 * _pulse(t, 11.0)
    est = 2.0 * (_pulse(t, 6.6) + 0.5 * _pulse(t, 11.6))  # 0.6 s late, scaled
    corr, lag, corr_lag = lagged_correlation(est, true, DT, 2.0)
    assert lag == pytest.approx(0.6)
    assert corr_lag == pytest.approx(1.0, abs=1e-9)
    assert corr < corr_lag
    _, lead, _ = lagged_correlation(true, est, DT, 2.0)
    assert lead == pytest.approx(-0.6)


def test_constant_series_have_no_correlation() -> None:
    t = np.arange(0.0, 5.0, DT)
    assert lagged_correlation(np.zeros_like(t), _pulse(t, 2.0), DT, 1.0) == (None, None, None)


def _gt(heading_rad: float) -> dict:
    t = np.arange(0.0, 10.0, 0.02)
    half = heading_rad / 2
    quat = np.tile([math.cos(half), 0.0, 0.0, math.sin(half)], (t.size, 1))  # yaw only
    push_back = 10.0 * _pulse(t, 5.0)  # N, against the heading
    force = np.column_stack(
        [-push_back * math.cos(heading_rad), -push_back * math.sin(heading_rad), 3.0 + 0 * t]
    )
    return {"t": t, "quat": quat, "ridge_force": force, "ridge_force_t": t}


@pytest.mark.parametrize("heading", [0.0, 0.3, -2.0])
def test_resisting_force_is_positive_against_the_heading(heading) -> None:
    _t, f = resisting_force(_gt(heading))
    assert f.max() == pytest.approx(10.0, rel=1e-6)  # the vertical part is not counted
    assert f.min() >= -1e-9


def test_force_quality_on_a_perfect_estimate() -> None:
    gt = _gt(0.0)
    t = np.arange(0.0, 10.0, DT)
    mass = 3.45
    states = np.zeros((t.size, 6))
    states[:, IV] = 0.1
    states[:, IBETA] = 10.0 * _pulse(t - 0.25, 5.0) / (mass * 0.1)  # 0.25 s late
    q = force_quality(
        trial="x", height_mm=50, t=t, states=states, mass_kg=mass, gt=gt, had_contact=True
    )
    assert q.lag_s == pytest.approx(0.25)
    assert q.corr_at_lag == pytest.approx(1.0, abs=1e-6)
    assert q.peak_true_n == pytest.approx(10.0, rel=1e-3)
    assert q.peak_est_n == pytest.approx(10.0, rel=1e-3)
    none = force_quality(
        trial="y", height_mm=0, t=t, states=states, mass_kg=mass, gt=gt, had_contact=False
    )
    assert none.corr is None and none.lag_s is None
    s = summarise([q, none])
    assert s["all"]["n_trials"] == 1 and s["50"]["lag_median_s"] == pytest.approx(0.25)
    assert s["0"]["corr_median"] is None


def test_mass_from_metadata() -> None:
    assert robot_mass_kg({"parameters": {"scene": {"robot": {"mass": 3.45}}}}) == 3.45
    assert robot_mass_kg({}) is None
