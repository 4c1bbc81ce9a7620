"""The wheel disturbance observer ("wheel-dob") on synthetic wheel traces."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from detector.decision import run_online
from detector.decision.wheel_dob import (
    NO_WHEELS_WARNING,
    LobeBaseline,
    OnlineWheelDob,
    WheelDobParams,
)
from detector.estimation.synthetic import collision_trace
from detector.pipeline import detect
from detector.wheels import WheelChannels

DT = 0.05  # s
SPEED = 1.05  # rad/s, the wheels' free-running speed


def wheel_trace(rng: np.random.Generator, push_at_s: float | None, push_nm: float = 0.6):
    """A synthetic IMU trace with wheel channels: each wheel's effort is 0.45 N m plus a
    lobe-phase-locked pattern (8 lobes, two harmonics), 0.1 N m current noise and, from
    ``push_at_s``, ``push_nm`` more per wheel (a push on the robot)."""
    base = collision_trace(rng, t_c=None).trace
    t, on = base.t, base.motor > 0.5
    speed = np.where(on, SPEED, 0.0)[:, None] * np.ones((1, 2))
    angle = np.cumsum(speed * DT, axis=0) + np.array([0.0, 0.3])
    phase = 8.0 * angle
    effort = 0.45 + 0.25 * np.sin(phase) + 0.1 * np.cos(2.0 * phase)
    effort = effort + rng.normal(0.0, 0.1, size=effort.shape)
    if push_at_s is not None:
        effort = effort + np.where(t >= push_at_s, push_nm, 0.0)[:, None]
    effort = np.where(on[:, None], effort, 0.0)
    wheels = WheelChannels(position=angle, velocity=speed, effort=effort)
    return replace(base, wheels=wheels)


def test_lobe_baseline_learns_a_phase_locked_pattern() -> None:
    rng = np.random.default_rng(1)
    b = LobeBaseline(2, prior=0.45, forgetting=1.0)
    for phase in rng.uniform(0.0, 2.0 * np.pi, 4000):
        b.learn(phase, 0.5 + 0.3 * np.sin(phase) - 0.2 * np.cos(2.0 * phase))
    for phase in (0.1, 1.7, 4.0):
        expected = 0.5 + 0.3 * np.sin(phase) - 0.2 * np.cos(2.0 * phase)
        # the prior's weight (a covariance of 0.01-0.09 N m^2) against 4000 samples
        assert b.predict(phase) == pytest.approx(expected, abs=5e-3)


def test_dob_catches_a_push_and_is_silent_without() -> None:
    params = WheelDobParams(k_sigma=4.0, smooth_s=0.5, sigma_free=0.1)
    pushed = wheel_trace(np.random.default_rng(7), push_at_s=9.0)
    dets = run_online(OnlineWheelDob(DT, params), pushed)
    assert len(dets) == 1
    assert 9.0 <= dets[0].t_decision_s <= 9.6  # the smoothed step crosses 4 sigma
    assert 8.0 <= dets[0].t_collision_s <= dets[0].t_decision_s
    free = wheel_trace(np.random.default_rng(7), push_at_s=None)
    assert run_online(OnlineWheelDob(DT, params), free) == ()


def test_dob_residual_removes_the_lobe_pattern() -> None:
    """Once learnt, the phase-locked pattern (0.25 N m) is gone from the residual: its
    spread over free driving is that of the averaged noise, not the pattern's."""
    trace = wheel_trace(np.random.default_rng(3), push_at_s=None)
    params = WheelDobParams(k_sigma=1e6, smooth_s=0.05)
    dob = OnlineWheelDob(DT, params)
    residuals = []
    for k in range(trace.n):
        dob.push(trace.t[k], trace.accel[k], trace.gyro[k], trace.motor[k], trace.wheels.sample(k))
        if trace.t[k] > 8.0 and trace.motor[k] > 0.5:
            residuals.append(dob.residual)
    # two wheels' noise: std 0.1 * sqrt(2); the unlearnt pattern alone would add ~0.27
    assert np.std(residuals) < 0.18


def test_dob_without_wheel_channels_never_alarms_and_says_why() -> None:
    trace = collision_trace(np.random.default_rng(2), t_c=8.0, beta_step=10.0).trace
    result = detect(trace, method="wheel-dob", mode="online")
    assert result.detections == ()
    assert NO_WHEELS_WARNING in result.warnings


def test_dob_through_the_pipeline_gets_the_wheel_channels() -> None:
    trace = wheel_trace(np.random.default_rng(7), push_at_s=9.0)
    result = detect(trace, method="wheel-dob", mode="online")
    assert len(result.detections) == 1  # the profile's observer: one alarm per motor run
    assert 9.0 <= result.detections[0].t_decision_s <= 10.0
    assert NO_WHEELS_WARNING not in result.warnings


def test_params_are_checked() -> None:
    with pytest.raises(ValueError, match="k_sigma"):
        WheelDobParams(k_sigma=0.0)
    with pytest.raises(ValueError, match="n_harmonics"):
        WheelDobParams(n_harmonics=1.5)
