"""Tests of the baseline detectors (detector.baselines).

"Clear" collision: the true beta steps to 10 1/s (the robot nearly stops, as when
stranding) at t_c; thresholds were tuned on seeds 100-109, these are held-out seeds.
"""

from __future__ import annotations

import numpy as np
import pytest

from _synthetic import collision_trace
from detector.baselines import (
    AccelThresholdDetector,
    AccelThresholdParams,
    BetaThresholdDetector,
    CusumDetector,
)
from detector.detect import Detector, OnlineDetecting, run_online

T_C = 8.0  # s
CLEAR_BETA = 10.0  # 1/s
DETECTORS = [AccelThresholdDetector, BetaThresholdDetector, CusumDetector]


def _trace(seed: int, t_c: float | None):
    return collision_trace(np.random.default_rng(seed), t_c=t_c, beta_step=CLEAR_BETA).trace


@pytest.mark.parametrize("cls", DETECTORS)
def test_satisfies_protocols(cls) -> None:
    det = cls()
    assert isinstance(det, Detector)
    assert isinstance(det.online(0.05), OnlineDetecting)


@pytest.mark.parametrize("cls", DETECTORS)
def test_detects_clear_collision_after_contact(cls) -> None:
    det = cls(use_gyro=True)
    for seed in (1, 2, 3):
        dets = det.detect(_trace(seed, T_C)).detections
        assert len(dets) == 1, (seed, dets)
        (d,) = dets
        assert T_C <= d.t_decision_s <= T_C + 2.0  # causal alarm, within 2 s of contact
        assert abs(d.t_collision_s - T_C) <= 1.0
        assert d.t_collision_s <= d.t_decision_s


@pytest.mark.parametrize("cls", DETECTORS)
def test_quiet_without_collision(cls) -> None:
    det = cls(use_gyro=True)
    for seed in range(5):
        assert det.detect(_trace(seed, None)).detections == ()


@pytest.mark.parametrize("cls", DETECTORS)
def test_offline_equals_online(cls) -> None:
    det = cls(use_gyro=True)
    trace = _trace(2, T_C)
    assert det.detect(trace).detections == run_online(det.online(trace.dt), trace)


def test_accel_threshold_is_a_parameter() -> None:
    trace = _trace(1, T_C)
    strict = AccelThresholdDetector(params=AccelThresholdParams(threshold_mps2=10.0))
    assert strict.detect(trace).detections == ()


def test_result_carries_standard_series() -> None:
    trace = _trace(1, T_C)
    result = CusumDetector().detect(trace)
    assert result.method == "cusum" and result.mode == "offline"
    for key in ("t", "a_x_hat", "beta_hat", "accel_band_power", "beta_band_power"):
        assert result.series[key].shape == (trace.n,)
