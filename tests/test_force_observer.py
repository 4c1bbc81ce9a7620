"""The force observer on synthetic wheel traces: a constant push is recovered."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from _wheel_traces import PARAMS, PUSH_AT_S, PUSHING_S, pushed_trace
from detector.estimation.force_observer import ForceObserverParams, estimate_force


@pytest.mark.parametrize("push_n", [5.0, 10.0])
def test_a_constant_push_is_recovered(push_n: float) -> None:
    trace = pushed_trace(np.random.default_rng(11), push_n)
    est = estimate_force(trace, PARAMS)
    t = trace.t
    pushing = (t >= PUSHING_S[0]) & (t < PUSHING_S[1])
    free = (t >= PUSH_AT_S - 8.0) & (t < PUSH_AT_S)
    assert np.mean(est[pushing]) == pytest.approx(push_n, rel=0.1)
    assert abs(np.mean(est[free])) < 0.5  # N: the learnt free-driving torque is removed


def test_with_the_recordings_noise_the_push_is_within_a_newton() -> None:
    """Lobe scatter 0.15 N m and current noise 0.1 N m per wheel (as measured in free
    driving): the free-driving statistics are then uncertain by ~0.01 N m per wheel, so
    the 12 s mean push is within 1 N (about 3 of its standard errors)."""
    for seed in (11, 12, 13):
        trace = pushed_trace(np.random.default_rng(seed), 5.0, scatter_nm=0.15, noise_nm=0.1)
        est = estimate_force(trace, PARAMS)
        pushing = (trace.t >= PUSHING_S[0]) & (trace.t < PUSHING_S[1])
        assert np.mean(est[pushing]) == pytest.approx(5.0, abs=1.0), seed


def test_a_current_offset_is_learnt_away() -> None:
    trace = pushed_trace(np.random.default_rng(5), 5.0, current_offset=0.2)
    est = estimate_force(trace, PARAMS)
    pushing = (trace.t >= PUSHING_S[0]) & (trace.t < PUSHING_S[1])
    assert np.mean(est[pushing]) == pytest.approx(5.0, rel=0.1)


def test_motor_off_gives_zero_and_no_wheels_nan() -> None:
    trace = pushed_trace(np.random.default_rng(2), 5.0)
    est = estimate_force(trace, PARAMS)
    assert np.all(est[trace.motor <= 0.5] == 0.0)
    assert np.all(np.isnan(estimate_force(replace(trace, wheels=None), PARAMS)))


def test_params_are_checked() -> None:
    with pytest.raises(ValueError, match="lever_m"):
        ForceObserverParams(lever_m=0.0)
    with pytest.raises(ValueError, match="servo_weight"):
        ForceObserverParams(servo_weight=1.5)
