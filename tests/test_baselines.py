"""Tests of the baseline detectors (detector.decision.baselines).

"Clear" collision: the true beta steps to 10 1/s (the robot nearly stops, as when
stranding) at t_c; thresholds were tuned on seeds 100-109, these are held-out seeds.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from _synthetic import collision_trace
from detector.decision import Detector, OnlineDetecting, run_online
from detector.decision.baselines import (
    CLOCK_DELAY_S,
    AccelThresholdDetector,
    AccelThresholdParams,
    BetaThresholdDetector,
    ClockDetector,
    ClockParams,
    CusumDetector,
    motor_start_s,
)
from detector.pipeline import detect
from detector.profiles import load_profile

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


def _quiet_without_collision(cls, seeds: range) -> None:
    det = cls(use_gyro=True)
    for seed in seeds:
        assert det.detect(_trace(seed, None)).detections == (), seed


@pytest.mark.heavy
@pytest.mark.parametrize("cls", DETECTORS)
def test_quiet_without_collision(cls) -> None:
    _quiet_without_collision(cls, range(5))


@pytest.mark.parametrize("cls", DETECTORS)
def test_quiet_without_collision_first_seeds(cls) -> None:
    """The fast tier's part of the test above: its first two seeds."""
    _quiet_without_collision(cls, range(2))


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


# -- the clock: the negative control -------------------------------------------------------


def test_the_clock_alarms_once_at_motor_start_plus_its_delay() -> None:
    """It ignores the IMU: the same alarm with and without a collision, online and offline."""
    params = ClockParams(delay_s=3.35)
    for t_c in (T_C, None):
        trace = _trace(4, t_c)
        t_on = motor_start_s(trace.t, trace.motor)
        assert t_on == pytest.approx(2.0)  # detector.estimation.synthetic.MOTOR_ON
        det = ClockDetector(params=params)
        (online,) = run_online(det.online(trace.dt), trace)
        assert online.t_collision_s == online.t_decision_s
        assert t_on + params.delay_s <= online.t_decision_s < t_on + params.delay_s + trace.dt
        assert det.detect(trace).detections == (online,)


def test_the_clock_needs_the_motor() -> None:
    trace = _trace(5, T_C)
    off = replace(trace, motor=np.zeros_like(trace.motor))
    assert motor_start_s(off.t, off.motor) is None
    assert run_online(ClockDetector().online(off.dt), off) == ()
    assert ClockDetector().params.delay_s == CLOCK_DELAY_S  # the documented code default


@pytest.mark.parametrize("delay", [-1.0, float("nan"), float("inf")])
def test_the_clock_refuses_an_impossible_delay(delay) -> None:
    with pytest.raises(ValueError, match="delay_s"):
        ClockParams(delay_s=delay)


def test_the_clock_delay_comes_from_the_profile(tmp_path) -> None:
    path = tmp_path / "p.json"
    path.write_text(json.dumps({"name": "x", "clock": {"delay_s": 6.0, "provenance": "test"}}))
    profile = load_profile(path)
    trace = _trace(6, T_C)
    (d,) = detect(trace, method="clock", mode="online", profile=profile).detections
    assert d.t_decision_s == pytest.approx(8.0)
    assert load_profile("synthetic").clock == ClockParams()  # no clock section: the default
