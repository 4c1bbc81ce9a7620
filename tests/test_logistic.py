"""The fast online detector: causal window features, the classifier and its alarm logic."""

from __future__ import annotations

import math

import numpy as np
import pytest

from _synthetic import collision_trace
from detector.decision import run_online
from detector.decision.features import FeatureParams, WindowFeatures, feature_names, lobe_period
from detector.decision.logistic import (
    AlarmLogic,
    LogisticDetector,
    LogisticParams,
    OnlineLogistic,
    fit_standardised_logistic,
    probability,
)
from detector.pipeline import DEFAULT_ONLINE_METHOD, METHODS, detect
from detector.profiles import load_profile

DT = 0.05  # s


def _rocking(n: int, period_s: float, rng: np.random.Generator, step_at: int | None = None):
    """Periodic pitch rate and X' (a lobe gait), motor on from sample 0; optional nose-up
    step (pitch rate impulse and +0.85 m/s^2 on X') at ``step_at``."""
    t = DT * np.arange(n)
    gyro = np.zeros((n, 3))
    accel = np.zeros((n, 3))
    accel[:, 2] = 9.8
    gyro[:, 1] = 1.0 * np.sin(2.0 * math.pi * t / period_s) + 0.01 * rng.standard_normal(n)
    accel[:, 0] = 0.5 * np.cos(2.0 * math.pi * t / period_s) + 0.01 * rng.standard_normal(n)
    if step_at is not None:
        gyro[step_at : step_at + 4, 1] -= 0.087 / (4 * DT)  # 5 degrees nose-up in 0.2 s
        accel[step_at:, 0] += 0.85  # gravity on X' of a 5 degree nose-up pitch
    return accel, gyro


def test_lobe_period_is_found_from_the_gyro() -> None:
    rng = np.random.default_rng(0)
    for period_s in (0.75, 0.9, 1.1):
        _, gyro = _rocking(60, period_s, rng)
        lag = lobe_period(gyro[:, 1], range(12, 27))
        assert abs(lag * DT - period_s) <= DT, period_s


def test_template_residuals_cancel_the_lobes_and_see_a_step() -> None:
    """A pure lobe gait leaves near-zero residuals; a nose-up step shows at once."""
    rng = np.random.default_rng(1)
    names = feature_names(FeatureParams())
    i_rx, i_rp = names.index("rx_0.25"), names.index("rpitch_0.25")
    for step_at, expect in ((None, False), (120, True)):
        accel, gyro = _rocking(130, 0.9, rng, step_at=step_at)
        wf = WindowFeatures(DT)
        f = None
        for k in range(130):
            f = wf.push(accel[k], gyro[k], 1.0)
        assert f is not None
        assert abs(wf.period_s - 0.9) <= DT
        if expect:
            assert f[i_rx] > 0.5 and f[i_rp] < -0.05  # m/s^2, rad: X' up, nose up
        else:
            assert abs(f[i_rx]) < 0.05 and abs(f[i_rp]) < 0.01


def test_features_need_the_motor_and_a_baseline() -> None:
    rng = np.random.default_rng(2)
    accel, gyro = _rocking(100, 0.9, rng)
    p = FeatureParams()
    wf = WindowFeatures(DT, p)
    first = None
    for k in range(100):
        f = wf.push(accel[k], gyro[k], 0.0 if k < 10 else 1.0)
        if f is not None and first is None:
            first = k
    needed = round((p.start_skip_s + p.baseline_gap_s + p.min_baseline_s) / DT)
    assert first == 10 + needed - 1
    assert wf.push(accel[0], gyro[0], 0.0) is None  # motor off: no features


def test_fit_logistic_separates_and_gives_probabilities() -> None:
    rng = np.random.default_rng(3)
    x = rng.standard_normal((400, 2))
    y = (x[:, 0] - 0.5 * x[:, 1] > 0.0).astype(float)
    mean, std, w, b = fit_standardised_logistic(x, y, l2=1e-3)
    assert w[0] > 0.0 > w[1]
    params = LogisticParams(
        feature_names=("a", "b"), mean=tuple(mean), std=tuple(std), weights=tuple(w), bias=b
    )
    p = probability(x, params)
    assert np.all((p >= 0.0) & (p <= 1.0))
    assert np.mean((p > 0.5) == (y > 0.5)) > 0.95


def test_alarm_logic_confirms_and_rearms() -> None:
    params = LogisticParams(p_on=0.5, n_confirm=2, p_off=0.2, rearm_s=1.0, lag_s=0.3)
    alarm = AlarmLogic(DT, params)
    probs = [0.9, 0.1, 0.9, 0.9, 0.9] + [0.1] * 19 + [0.9, 0.9] + [0.1] * 20 + [0.9, 0.9]
    alarms = [k for k, p in enumerate(probs) if alarm.update(k * DT, p, 1.0) is not None]
    # one sample above is not confirmed; 19 samples (0.95 s) below do not re-arm; 20 do
    assert alarms == [3, len(probs) - 1]
    det = AlarmLogic(DT, params)
    det.update(0.0, 0.9, 1.0)
    d = det.update(DT, 0.9, 1.0)
    assert d is not None and d.t_decision_s == DT and math.isclose(d.t_collision_s, DT - 0.3)


def test_motor_stop_rearms() -> None:
    alarm = AlarmLogic(DT, LogisticParams(p_on=0.5, n_confirm=1, rearm_s=100.0))
    assert alarm.update(0.0, 0.9, 1.0) is not None
    assert alarm.update(DT, 0.9, 1.0) is None
    alarm.update(2 * DT, None, 0.0)
    assert alarm.update(3 * DT, 0.9, 1.0) is not None


def test_weights_for_other_features_are_refused() -> None:
    params = LogisticParams(feature_names=("x",), mean=(0.0,), std=(1.0,), weights=(1.0,), bias=0.0)
    with pytest.raises(ValueError, match="re-tune"):
        OnlineLogistic(DT, params, FeatureParams())


def test_registered_and_the_online_default() -> None:
    assert "logistic" in METHODS and DEFAULT_ONLINE_METHOD == "logistic"
    assert LogisticDetector().params.weights == ()  # code defaults carry no trained weights


def _synthetic_detector() -> LogisticDetector:
    """A classifier fitted on synthetic collisions (the shipped weights are fitted on MuJoCo
    trials and stay quiet on the synthetic model's traces)."""
    fp = FeatureParams()
    rows, labels = [], []
    for seed in (10, 11, 12):
        trace = collision_trace(np.random.default_rng(seed), t_c=6.0, beta_step=10.0).trace
        wf = WindowFeatures(trace.dt, fp)
        for k in range(trace.n):
            f = wf.push(trace.accel[k], trace.gyro[k], float(trace.motor[k]))
            t = float(trace.t[k])
            if f is not None and (t < 5.75 or 6.15 <= t <= 7.0):
                rows.append(f)
                labels.append(float(t >= 6.15))
    mean, std, w, b = fit_standardised_logistic(np.array(rows), np.array(labels), l2=1e-3)
    params = LogisticParams(
        feature_names=feature_names(fp),
        mean=tuple(mean),
        std=tuple(std),
        weights=tuple(w),
        bias=b,
        p_on=0.5,
        n_confirm=2,
    )
    return LogisticDetector(params=params, features=fp)


def test_online_detector_is_causal() -> None:
    """Truncating the trace at several times gives the same detections up to each cut."""
    det = _synthetic_detector()
    trace = collision_trace(np.random.default_rng(5), t_c=6.0, beta_step=10.0).trace
    full = run_online(det.online(trace.dt), trace)
    assert full, "the synthetic collision should be detected"
    assert all(d.t_decision_s >= 6.0 - 0.25 for d in full)
    cuts = [6.0, 6.5, 7.0, 10.0, 15.0] + [d.t_decision_s for d in full]
    cuts += [d.t_decision_s - trace.dt for d in full]
    for t_cut in cuts:
        n = int(np.searchsorted(trace.t, t_cut, side="right"))
        truncated = run_online(det.online(trace.dt), trace.head(n))
        assert truncated == tuple(d for d in full if d.t_decision_s <= trace.t[n - 1]), t_cut
    assert det.detect(trace).detections == full  # offline = the causal detector


def test_pipeline_uses_the_profile() -> None:
    profile = load_profile("paddysim")
    assert profile.logistic.weights and len(profile.logistic.weights) == len(
        feature_names(profile.features)
    )
    trace = collision_trace(np.random.default_rng(5), t_c=6.0, beta_step=10.0).trace
    online = detect(trace, method="logistic", mode="online", profile=profile)
    assert online.method == "logistic"
    offline = detect(trace, method="logistic", mode="offline", profile=profile)
    assert online.detections == offline.detections
