"""Tests of the stranding-risk estimator (detector.assessment.risk, detector.stats)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from detector.assessment.risk import (
    FEATURE_NAMES,
    OnlineRisk,
    RiskFeatureParams,
    RiskModel,
    risk_features,
    risk_for_trace,
)
from detector.decision import Detection
from detector.profiles import Profile, load_profile, profile_from_dict, profile_to_dict
from detector.stats import brier, fit_logistic, fit_platt, reliability, roc_auc
from detector.trace import ImuTrace
from paddysim.studies.risk_trials import detector_signature
from paddysim.trial.provenance import physics_fingerprint

G = 9.80665  # m/s^2
DT = 0.05  # s


def _trace(seed: int, duration_s: float = 12.0) -> ImuTrace:
    """A noisy IMU trace with a lobe-like pitch oscillation and a nose-up step at 5 s."""
    rng = np.random.default_rng(seed)
    t = np.arange(round(duration_s / DT)) * DT
    pitch_up = np.where(t > 5.0, 0.15, 0.0) + 0.05 * np.sin(2 * math.pi * 1.1 * t)  # rad
    accel = np.column_stack(
        [G * np.sin(pitch_up), np.zeros_like(t), G * np.cos(pitch_up)]
    ) + rng.normal(0.0, 0.3, (t.size, 3))
    gyro = np.column_stack(
        [np.zeros_like(t), -np.gradient(pitch_up, DT), np.zeros_like(t)]
    ) + rng.normal(0.0, 0.05, (t.size, 3))
    return ImuTrace(t=t, accel=accel, gyro=gyro, motor=np.where(t >= 2.0, 1.0, 0.0))


def _model(horizon_s: float = 0.8, seed: int = 0) -> RiskModel:
    rng = np.random.default_rng(seed)
    k = len(FEATURE_NAMES)
    return RiskModel(
        features=RiskFeatureParams(horizon_s=horizon_s),
        names=FEATURE_NAMES,
        mean=tuple(rng.normal(0.0, 0.1, k)),
        scale=tuple(rng.uniform(0.1, 1.0, k)),
        coef=tuple(rng.normal(0.0, 1.0, k)),
        intercept=0.3,
        platt_a=0.8,
        platt_b=-0.1,
    )


DETECTIONS = (
    Detection(t_collision_s=5.02, t_decision_s=5.3, strength=1.0),  # due at t_c + horizon
    Detection(t_collision_s=7.0, t_decision_s=9.5, strength=1.0),  # decided late: due then
    Detection(t_collision_s=11.6, t_decision_s=11.7, strength=1.0),  # due after the end
)


def _run_online(trace: ImuTrace, model: RiskModel, n: int | None = None) -> list:
    """Feed the first n samples; each detection is handed over at its decision sample."""
    risk = OnlineRisk(trace.dt, model)
    out = []
    for k in range(trace.n if n is None else n):
        t = float(trace.t[k])
        found = [d for d in DETECTIONS if abs(d.t_decision_s - t) < 1e-9]
        out.extend(risk.push(t, trace.accel[k], trace.gyro[k], float(trace.motor[k]), found))
    return out


def test_online_is_causal_under_truncation_and_equals_offline() -> None:
    trace = _trace(1)
    model = _model()
    full = _run_online(trace, model)
    assert len(full) == 2  # the third is due after the trace ends
    for cut_s in (5.5, 5.85, 6.0, 9.0, 9.6, 11.0):
        n = round(cut_s / DT)
        part = _run_online(trace, model, n)
        expected = [e for e in full if e.t_risk_s <= trace.t[n - 1] + 1e-9]
        assert part == expected  # identical estimates (all fields) up to every cut
    # the future does not leak: altering every sample after an estimate leaves it unchanged
    first = full[0]
    k_after = int(np.searchsorted(trace.t, first.t_risk_s)) + 1
    rng = np.random.default_rng(99)
    accel = trace.accel.copy()
    accel[k_after:] += rng.normal(0.0, 5.0, accel[k_after:].shape)
    altered = replace(trace, accel=accel)
    assert _run_online(altered, model)[0] == first
    # the offline helper gives the same estimates, and None when due after the end
    offline = risk_for_trace(trace, DETECTIONS, model)
    assert list(offline[:2]) == full and offline[2] is None


def test_estimate_timing() -> None:
    trace = _trace(2)
    model = _model(horizon_s=0.8)
    first, late = _run_online(trace, model)
    assert first.t_collision_s == 5.02
    # first sample at or after t_c + horizon (5.82 s) is 5.85 s; never later than t_c + 1 s
    assert first.t_risk_s == pytest.approx(5.85)
    assert first.t_risk_s <= first.t_collision_s + model.features.max_horizon_s
    assert late.t_risk_s == pytest.approx(9.5)  # the detection came after t_c + horizon
    # a contact offset moves the anchor (and the due time) by that much
    shifted = replace(model, features=replace(model.features, contact_offset_s=-0.3))
    (est,) = risk_for_trace(trace, DETECTIONS[:1], shifted)
    assert est is not None and est.t_risk_s == pytest.approx(5.55)
    ref = risk_features(trace.t, trace.accel, trace.gyro, 4.72, model.features)
    assert [est.features[n] for n in FEATURE_NAMES] == pytest.approx(list(ref), nan_ok=True)
    with pytest.raises(ValueError, match="contact_offset_s"):
        RiskFeatureParams(horizon_s=0.8, contact_offset_s=0.3)  # due 1.1 s after t_collision


def test_output_is_a_probability() -> None:
    model = _model()
    rng = np.random.default_rng(3)
    for scale in (1e-3, 1.0, 1e3, 1e6):
        for _ in range(50):
            p = model.probability(rng.normal(0.0, scale, len(FEATURE_NAMES)))
            assert 0.0 <= p <= 1.0 and math.isfinite(p)
    assert model.probability(np.full(len(FEATURE_NAMES), np.nan)) == 0.5
    for est in _run_online(_trace(4), model):
        assert 0.0 <= est.p_stranded <= 1.0


def test_features_have_the_documented_physics() -> None:
    """Nose-up tilt from gravity; pitch change from the integrated gyro; signs as documented."""
    t = np.arange(200) * DT
    phi = 0.1  # rad nose-up after 5 s
    up = np.where(t >= 5.0, phi, 0.0)
    accel = np.column_stack([G * np.sin(up), np.zeros_like(t), G * np.cos(up)])
    rate = np.zeros_like(t)
    rate[(t >= 5.0) & (t < 5.2)] = -2.0  # nose-up 0.4 rad over 0.2 s (impact)
    rate[(t >= 5.5) & (t < 5.6)] = 1.0  # nose-down rebound of 0.1 rad
    gyro = np.column_stack([np.zeros_like(t), rate, np.zeros_like(t)])
    params = RiskFeatureParams(horizon_s=1.0)
    f = dict(zip(FEATURE_NAMES, risk_features(t, accel, gyro, 5.0, params), strict=True))
    assert f["pitch_up_late"] == pytest.approx(phi, abs=1e-12)
    assert f["pitch_rise"] == pytest.approx(phi, abs=1e-12)  # level before the contact
    assert f["impact_rate"] == pytest.approx(2.0)
    assert f["rebound_rate"] == pytest.approx(1.0)
    # impact at the first -2 rad/s sample (5.0 s); pitch then changes by
    # -2 * 3 samples * dt + 1 * 2 samples * dt by the end
    assert f["rebound_pitch"] == pytest.approx((-2.0 * 3 + 1.0 * 2) * DT)
    assert f["lift"] == pytest.approx(2.0 * DT)  # the impact sample itself


def test_model_round_trip_and_profile_section() -> None:
    model = _model(horizon_s=0.7)
    assert RiskModel.from_dict(model.to_dict()) == model
    prof = Profile(name="x", risk=model)
    again = profile_from_dict(profile_to_dict(prof))
    assert again.risk == model
    assert profile_from_dict(profile_to_dict(Profile(name="y"))).risk is None
    bad = model.to_dict() | {"bogus": 1}
    with pytest.raises(ValueError, match="unknown field"):
        RiskModel.from_dict(bad)
    with pytest.raises(ValueError, match="horizon_s"):
        RiskFeatureParams(horizon_s=1.5)  # later than 1.0 s after the contact
    with pytest.raises(ValueError, match="unknown feature"):
        replace(model, names=("speed",) * len(FEATURE_NAMES))


def test_fit_logistic_recovers_weights_and_platt_recalibrates() -> None:
    rng = np.random.default_rng(5)
    X = rng.normal(size=(4000, 2))
    w_true, b_true = np.array([1.5, -0.8]), 0.4
    y = (rng.uniform(size=4000) < 1 / (1 + np.exp(-(X @ w_true + b_true)))).astype(float)
    w, b = fit_logistic(X, y, l2=0.0)
    assert np.allclose(w, w_true, atol=0.15) and abs(b - b_true) < 0.15
    # logits shrunk by 2: Platt scaling finds a ~ 2
    a, c = fit_platt(0.5 * (X @ w_true + b_true), y)
    assert a == pytest.approx(2.0, abs=0.3) and abs(c) < 0.15


def test_scores() -> None:
    rng = np.random.default_rng(6)
    y = rng.integers(0, 2, 60).astype(float)
    s = rng.normal(size=60) + y
    pairs = [(i, j) for i in range(60) for j in range(60) if y[i] == 1 and y[j] == 0]
    brute = np.mean([1.0 if s[i] > s[j] else 0.5 if s[i] == s[j] else 0.0 for i, j in pairs])
    assert roc_auc(y, s) == pytest.approx(brute)
    assert roc_auc(y, -s) == pytest.approx(1.0 - brute)
    assert math.isnan(roc_auc(np.ones(3), np.arange(3.0)))
    assert brier(np.array([0.0, 1.0]), np.array([0.25, 0.5])) == pytest.approx(
        (0.25**2 + 0.5**2) / 2
    )
    rb = reliability(np.array([0, 0, 1, 1.0]), np.array([0.05, 0.15, 0.95, 1.0]), bins=5)
    assert rb.count.tolist() == [2, 0, 0, 0, 2]
    assert rb.frequency[0] == 0.0 and rb.frequency[4] == 1.0


def test_shipped_risk_model_matches_the_physics_and_the_detector() -> None:
    """Fails when the physics or the detector's parameters changed since the risk model was
    trained (its features are anchored on that detector's contact-time estimates)."""
    profile = load_profile("paddysim")
    risk = profile.risk
    if risk is None:
        pytest.skip("the paddysim profile has no risk section yet")
    assert risk.horizon_s <= 1.0
    assert set(risk.provenance.get("heldout", {})) >= {"nominal", "perturbed", "all"}
    assert risk.provenance["physics_fingerprint"] == physics_fingerprint(), (
        "the physics changed: re-run experiments/train_risk.py"
    )
    method = risk.provenance["detector_method"]
    assert risk.provenance["detector_signature"] == detector_signature(profile, method), (
        "the detector profile changed: re-run experiments/train_risk.py"
    )


#: Fresh trial seeds of the default-run MuJoCo test: outside the training (10000-19999),
#: validation (20000-29999), test (30000-39999), CI (40000-40099) and env ranges.
FRESH_SEEDS = (41000, 41001)
#: Required separation of the mean p_stranded of the 60 mm and the 40 mm trials.  Held-out
#: (docs/risk.md, nominal, physics 00afac2): mean p 0.44 at 40 mm (range 0.36-0.51) and
#: 0.57 at 60 mm (0.51-0.65), a gap of 0.13 between the means; the two-trial means of fresh
#: seeds keep most of it (measured on these seeds: 0.30 and 0.45), so 0.05 is required: the
#: model must rank 60 mm above 40 mm by a margin larger than the last-digit noise of a
#: calibrated probability, not by chance ties.
MIN_SEPARATION = 0.05


@pytest.mark.sim
def test_fresh_mujoco_trials_separate_40_from_60_mm() -> None:
    """Default-run: the shipped profile's detector + risk model on fresh simulated trials."""
    from detector.decision import run_online
    from detector.pipeline import DEFAULT_ONLINE_METHOD, make_detector
    from paddysim.physics.trial_config import TrialConfig
    from paddysim.trial.run import run_trial

    profile = load_profile("paddysim")
    if profile.risk is None:
        pytest.skip("the paddysim profile has no risk section yet")
    p: dict[int, list[float]] = {40: [], 60: []}
    for h_mm in p:
        for seed in FRESH_SEEDS:
            # the risk estimate is due ~1 s after contact (~5.2 s): 7.5 s of trial suffice
            config = TrialConfig(height_m=h_mm * 1e-3, duration_s=7.5, motor_off_s=7.5)
            imu = run_trial(config, seed).imu
            dets = run_online(
                make_detector(DEFAULT_ONLINE_METHOD, profile=profile).online(imu.dt), imu
            )
            assert dets, f"no detection at {h_mm} mm, seed {seed}"
            (est,) = risk_for_trace(imu, dets[:1], profile.risk)
            assert est is not None and 0.0 <= est.p_stranded <= 1.0
            p[h_mm].append(est.p_stranded)
    assert np.mean(p[60]) - np.mean(p[40]) >= MIN_SEPARATION, p
