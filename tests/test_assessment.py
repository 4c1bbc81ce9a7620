"""``detector.assessment.step``: the risk and stranded-now step after a detection, offline and
online; the method registry and the EKF's measurement model it stands beside."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from detector.assessment.step import (
    NO_STRANDED_RULE,
    NO_WHEEL_CHANNELS,
    OnlineAssessment,
    Sample,
    TraceAssessor,
    assess,
)
from detector.decision import Detection, accepts_wheels, run_online
from detector.estimation.ekf import EkfConfig, MeasurementModel, _update, initial_state
from detector.estimation.model import IOMEGA, IV
from detector.estimation.synthetic import collision_trace
from detector.io.streaming import run_stream
from detector.pipeline import (
    DEFAULT_ONLINE_METHOD,
    METHOD_REGISTRY,
    METHODS,
    RULE_METHODS,
    make_detector,
)
from detector.profiles import load_profile
from detector.wheels import WheelChannels

PROFILE = load_profile("paddysim")


def _with_wheels(trace, rng):
    """``trace`` with wheel channels near free running (speed ~1 rad/s, effort ~0.4 N m)."""
    n = trace.n
    speed = 1.0 + 0.05 * rng.standard_normal((n, 2))
    effort = 0.4 + 0.05 * rng.standard_normal((n, 2))
    position = np.cumsum(speed, axis=0) * trace.dt
    return replace(trace, wheels=WheelChannels(position=position, velocity=speed, effort=effort))


@pytest.fixture(scope="module")
def trace():
    return _with_wheels(
        collision_trace(np.random.default_rng(7), beta_step=5.0).trace, np.random.default_rng(8)
    )


def _samples(trace, wheels=True):
    for k in range(trace.n):
        yield Sample(
            t=float(trace.t[k]),
            accel=trace.accel[k],
            gyro=trace.gyro[k],
            u_m=float(trace.motor[k]),
            wheels=trace.wheels.sample(k) if wheels else None,
        )


def test_online_assessment_gives_the_offline_numbers(trace) -> None:
    # the paper's rule as tuned on synthetic traces decides on this one (the simulator's
    # profile, tuned on simulated trials, does not); the risk models are the simulator's
    paper = make_detector("paper-gyro", profile=load_profile("synthetic"))
    online = OnlineAssessment.for_profile(
        PROFILE, trace.dt, detector=paper.online(trace.dt), wheels=True
    )
    steps = [online.push(s) for s in _samples(trace)]
    detections = tuple(d for s in steps for d in s.detections)
    assert detections == run_online(paper.online(trace.dt), trace) and detections
    offline = assess(trace, detections, PROFILE)
    assert offline.risk_model is PROFILE.risk_wheels  # the recording has wheel channels
    made = [r for s in steps for r in s.risks]
    assert made == [r for r in offline.risks if r is not None] and made
    assert online.latest_risk == made[-1]
    fired = [s.t_stranded_s for s in steps if s.t_stranded_s is not None]
    assert offline.stranded.judged and fired == [
        t for t in (offline.stranded.t_stranded_s,) if t is not None
    ]
    assert online.t_stranded_s == offline.stranded.t_stranded_s


def test_the_default_detector_is_the_default_online_method() -> None:
    online = OnlineAssessment.for_profile(PROFILE, 0.05)
    reference = make_detector(DEFAULT_ONLINE_METHOD, profile=PROFILE).online(0.05)
    assert type(online.detector) is type(reference)
    assert online.stranded is None  # no wheel channels: not judged
    assert online.risk is not None and online.risk.model is PROFILE.risk


def test_stranded_now_says_why_it_was_not_judged(trace) -> None:
    bare = replace(trace, wheels=None)
    dets = (Detection(t_collision_s=8.0, t_decision_s=9.0, strength=1.0),)
    no_wheels = assess(bare, dets, PROFILE)
    assert no_wheels.stranded.judged is False and no_wheels.stranded.t_stranded_s is None
    assert no_wheels.stranded.reason == NO_WHEEL_CHANNELS
    assert no_wheels.risk_model is PROFILE.risk  # the IMU-only fallback
    no_rule = assess(trace, dets, replace(PROFILE, stranded=None))
    assert (no_rule.stranded.judged, no_rule.stranded.reason) == (False, NO_STRANDED_RULE)
    nothing = assess(trace, dets, None)
    assert nothing.risks == (None,) and nothing.risk_model is None
    assert TraceAssessor(trace, None).risk(dets[0]) is None
    assert assess(trace, dets, PROFILE).stranded.reason == ""


def test_each_part_gets_the_wheels_only_when_it_declares_them() -> None:
    seen: dict[str, list] = {"detector": [], "risk": []}

    class WheelDetector:
        def push(self, t, accel, gyro, u_m, wheels=None):
            seen["detector"].append(wheels)
            return [Detection(t_collision_s=t, t_decision_s=t, strength=1.0)] if t == 1.0 else []

    class OldRisk:
        def push(self, t, accel, gyro, u_m, detections):
            seen["risk"].append(tuple(detections))
            return []

    assert accepts_wheels(WheelDetector().push) and not accepts_wheels(OldRisk().push)
    online = OnlineAssessment(WheelDetector(), risk=OldRisk())
    w = (1.0, 1.0, 0.4, 0.4)
    for t in (0.0, 1.0):
        online.push(Sample(t=t, accel=np.zeros(3), gyro=np.zeros(3), u_m=1.0, wheels=w))
    assert seen["detector"] == [w, w]
    assert [len(d) for d in seen["risk"]] == [0, 1]


def test_run_stream_takes_a_whole_assessment() -> None:
    class Quiet:
        def push(self, t, accel, gyro, u_m):
            return []

    online = OnlineAssessment.for_profile(PROFILE, 0.05, detector=Quiet())
    samples = [
        type("S", (), {"t": 0.05 * k, "accel": np.zeros(3), "gyro": np.zeros(3)}) for k in range(3)
    ]
    assert run_stream(samples, online).n == 3
    with pytest.raises(ValueError, match="OnlineAssessment"):
        run_stream(samples, online, risk=online.risk)


def test_the_registry_is_the_list_of_methods() -> None:
    assert METHODS == tuple(METHOD_REGISTRY)
    assert RULE_METHODS == ("paper", "paper-gyro")
    for method in METHODS:
        assert make_detector(method, profile=PROFILE).name == method
    with pytest.raises(ValueError, match="unknown method 'nope'"):
        make_detector("nope")


def test_measurement_model_rows_and_both_roundings_agree() -> None:
    config = EkfConfig(params=PROFILE.model, dt=0.05, use_gyro=True)
    assert config.measurement.direct == (IOMEGA,) and config.measurement.m == 3
    np.testing.assert_array_equal(config.measurement.R, config.R)
    with pytest.raises(ValueError, match="r_diag must have 4 entries"):
        MeasurementModel(direct=(IOMEGA, IV), r_diag=np.ones(3))
    state = initial_state(config)
    r = np.array([0.1, 0.1, 0.02, 1e-4])
    y = np.array([0.3, 9.7, 0.01, 0.12])
    a = _update(state.x, state.P, y, config, MeasurementModel(direct=(IOMEGA, IV), r_diag=r))
    b = _update(
        state.x, state.P, y, config, MeasurementModel(direct=(IOMEGA, IV), r_diag=r, hp_first=True)
    )
    assert a[0][IV] != state.x[IV]  # the speed row moved the velocity
    for u, v in zip(a, b, strict=True):
        np.testing.assert_allclose(u, v, rtol=1e-12, atol=1e-15)
