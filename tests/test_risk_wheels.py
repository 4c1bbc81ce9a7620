"""The detector's wheel-channel outputs (issue 18 item 2): the wheel risk model and its
IMU-only fallback, the stranded-now rule, the speed-aided EKF, the profile sections."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from detector.assessment.risk import (
    FEATURE_NAMES,
    WHEEL_FEATURE_NAMES,
    OnlineRisk,
    risk_features,
    risk_for_trace,
)
from detector.assessment.stranded import (
    OnlineStranded,
    StrandedParams,
    first_fire,
    stranded_for_trace,
    stranded_statistics,
)
from detector.decision import Detection
from detector.estimation.ekf import estimate
from detector.estimation.model import IV, measurements_from_arrays
from detector.estimation.speed_ekf import estimate_speed_aided
from detector.profiles import ProfileError, load_profile, profile_from_dict, profile_to_dict
from paddysim.seeds import seed_range

#: Fresh default-run trial seeds (range default_run, 41000-41999; no other test uses them).
FRESH_SEEDS = (41300, 41301)
PROFILE = load_profile("paddysim")


@pytest.fixture(scope="module")
def trials() -> dict[tuple[int, int], object]:
    """Two fresh trials at 40 mm (held-out: none of 20 nominal strands) and two at 60 mm
    (held-out: all strand), fixed 0.30 m run-up, 14 s."""
    from paddysim.physics.trial_config import TrialConfig
    from paddysim.trial.run import run_trial

    out = {}
    for h_mm in (40, 60):
        for seed in FRESH_SEEDS:
            config = TrialConfig(height_m=h_mm * 1e-3, duration_s=14.0, motor_off_s=14.0)
            out[(h_mm, seed)] = run_trial(config, seed)
    return out


def test_fresh_seeds_are_default_run_seeds() -> None:
    r = seed_range("default_run")
    assert all(s in r for s in FRESH_SEEDS)


def _dets(imu) -> tuple[Detection, ...]:
    from detector.decision import run_online
    from detector.pipeline import DEFAULT_ONLINE_METHOD, make_detector

    return run_online(make_detector(DEFAULT_ONLINE_METHOD, profile=PROFILE).online(imu.dt), imu)


@pytest.mark.sim
def test_without_wheels_the_imu_only_model_gives_the_old_estimate(trials) -> None:
    """A trace without wheel channels: the IMU-only model, with exactly its old numbers."""
    r = trials[(60, FRESH_SEEDS[0])]
    imu = r.imu
    assert imu.wheels is not None
    bare = replace(imu, wheels=None)
    dets = _dets(bare)[:1]
    assert dets
    assert PROFILE.risk_model(False) is PROFILE.risk
    (old,) = risk_for_trace(bare, dets, PROFILE.risk)
    (same,) = risk_for_trace(imu, dets, PROFILE.risk)  # the IMU model ignores the wheels
    assert old == same and tuple(old.features) == FEATURE_NAMES and not old.uses_wheels
    # the old formula on the nine IMU features, computed here independently
    m = PROFILE.risk
    f = risk_features(bare.t, bare.accel, bare.gyro, dets[0].t_collision_s, m.features)
    z = m.intercept + float(np.dot(m.coef, (f - np.array(m.mean)) / np.array(m.scale)))
    assert old.p_stranded == pytest.approx(
        1.0 / (1.0 + math.exp(-(m.platt_a * z + m.platt_b))), abs=1e-15
    )
    online = OnlineRisk(bare.dt, PROFILE.risk_model(bare.wheels is not None))
    made = []
    for k in range(bare.n):
        found = [d for d in dets if abs(d.t_decision_s - bare.t[k]) < 1e-9]
        made += online.push(bare.t[k], bare.accel[k], bare.gyro[k], bare.motor[k], found)
    assert made and made[0].p_stranded == old.p_stranded


@pytest.mark.sim
def test_wheel_model_ranks_60_above_40_mm_and_online_matches_offline(trials) -> None:
    """Fresh trials: p_stranded of the wheel model at 60 mm above 40 mm on both seeds
    (held-out, docs/risk.md: AUC 0.75 over 40-60 mm, higher for the 40 vs 60 mm extremes;
    measured here 0.94 vs 0.42 and 0.76 vs 0.71, the IMU-only model 0.42 vs 0.48 and
    0.68 vs 0.65); the streaming estimator with wheels gives the offline numbers."""
    model = PROFILE.risk_model(True)
    assert model is PROFILE.risk_wheels and model.uses_wheels
    p = {}
    for (h_mm, seed), r in trials.items():
        imu = r.imu
        dets = _dets(imu)[:1]
        assert dets, (h_mm, seed)
        (est,) = risk_for_trace(imu, dets, model)
        assert est.uses_wheels and set(WHEEL_FEATURE_NAMES) <= set(est.features)
        p[(h_mm, seed)] = est.p_stranded
        online = OnlineRisk(imu.dt, model)
        made = []
        for k in range(imu.n):
            found = [d for d in dets if abs(d.t_decision_s - imu.t[k]) < 1e-9]
            made += online.push(
                imu.t[k],
                imu.accel[k],
                imu.gyro[k],
                imu.motor[k],
                found,
                wheels=imu.wheels.sample(k),
            )
        assert made[0].p_stranded == pytest.approx(est.p_stranded, abs=1e-12)
    for seed in FRESH_SEEDS:
        assert p[(60, seed)] > p[(40, seed)], p


@pytest.mark.sim
def test_stranded_now_on_fresh_trials(trials) -> None:
    """Stranded now fires on the 60 mm trials that strand (within 4 s of the ground-truth
    stranding) and never on the 40 mm ones that cross.  Held-out (docs/risk.md, 40-60 mm):
    0.89 detected (0.80-0.94), 0.12 false alarms per crossing trial (0.08-0.20), mostly
    at 50-55 mm where robots hang on the ridge before crossing; at 40 mm with the fixed
    0.30 m run-up the robot crosses without hanging.  At least one of the two 60 mm
    strandings must be detected (P(miss both) = 0.11^2 ~ 0.01 at the held-out rate).
    Measured on these seeds: outputs at 9.65 and 9.70 s, 1.95 and 1.85 s after the
    ground-truth stranding; none at 40 mm."""
    from paddysim.evaluation.risk_scoring import stranding_fire_time
    from paddysim.trial.outcome import StrandingWindow  # noqa: F401  (the rule scored against)

    params = PROFILE.stranded
    assert params is not None
    detected = 0
    for (h_mm, seed), r in trials.items():
        t_now = stranded_for_trace(r.imu, params)
        stats = stranded_statistics(r.imu, params)
        assert t_now == first_fire(r.imu.t, stats, params, r.imu.dt)
        if h_mm == 40:
            assert not r.summary.stranded and t_now is None, (seed, t_now)
        elif r.summary.stranded:
            gt = r.ground_truth
            g = {
                "t": np.asarray(gt.t),
                "pos": np.asarray(gt.pos),
                "ridge_normal": np.asarray(gt.ridge_normal),
                "ridge_normal_t": np.asarray(gt.t),
            }
            on = np.flatnonzero(r.imu.motor > 0.5)
            t_gt = stranding_fire_time(g, r.imu.t[on[0]], r.imu.t[on[-1]])
            detected += int(t_now is not None and t_gt is not None and abs(t_now - t_gt) <= 4.0)
    assert detected >= 1
    assert stranded_for_trace(replace(trials[(60, FRESH_SEEDS[0])].imu, wheels=None)) is None


@pytest.mark.sim
def test_stranded_rule_is_causal(trials) -> None:
    imu = trials[(60, FRESH_SEEDS[0])].imu
    params = PROFILE.stranded
    t_full = stranded_for_trace(imu, params)
    if t_full is None:
        pytest.skip("no stranded-now output on this trial")
    k = int(np.searchsorted(imu.t, t_full)) + 1
    assert stranded_for_trace(imu.head(k), params) == t_full
    rule = OnlineStranded(imu.dt, params)
    assert rule.push(0.0, imu.accel[0], imu.gyro[0], 1.0, wheels=None) is None


#: The speed-aided EKF on a fresh 50 mm trial (seed 41300, fixed run-up, 12 s).  Held-out
#: (docs/detector.md, 200 trials at 40-60 mm): the correlation of m beta v with the true
#: resisting force has median 0.15 (0.29 at 50 mm) and is > 0 in 95 % of the 50 mm trials,
#: and it beats the gyro-aided filter without the speed row on 96 % of the trials; measured
#: here: 0.26 against 0.18.  The bound is 0 (no better than chance would fail).
MIN_FORCE_CORR = 0.0
#: Mean speed over flat driving against the true body speed: within 15 % (measured -6.7 %;
#: the lobe gait makes the instantaneous body speed swing by +-0.05 m/s around 0.10 m/s,
#: so the mean, not the RMS, is the filter's job).
MAX_MEAN_SPEED_ERROR = 0.15


@pytest.mark.sim
def test_speed_aided_ekf_on_a_fresh_50_mm_trial() -> None:
    from paddysim.evaluation.force_quality import force_quality
    from paddysim.physics.trial_config import TrialConfig
    from paddysim.trial.run import run_trial

    r = run_trial(TrialConfig(height_m=0.05, duration_s=12.0, motor_off_s=12.0), FRESH_SEEDS[0])
    imu, gt = r.imu, r.ground_truth
    aid = PROFILE.speed_aid
    assert aid is not None
    est = estimate_speed_aided(imu, PROFILE.model, aid, use_gyro=PROFILE.use_gyro)
    v_true = np.interp(imu.t, gt.t, np.gradient(np.asarray(gt.pos)[:, 0], gt.t))
    on = np.flatnonzero(imu.motor > 0.5)
    flat = (imu.t > imu.t[on[0]] + 1.0) & (imu.t < r.summary.t_contact_s - 0.5)
    err = float(est.x[flat, IV].mean() / v_true[flat].mean() - 1.0)
    assert abs(err) <= MAX_MEAN_SPEED_ERROR, err
    g = {
        "t": np.asarray(gt.t),
        "quat": np.asarray(gt.quat),
        "ridge_force": np.asarray(gt.ridge_force),
        "ridge_force_t": np.asarray(gt.t),
    }
    y = measurements_from_arrays(imu.accel, imu.gyro, use_gyro=PROFILE.use_gyro)
    ref = estimate(y, imu.motor, imu.dt, PROFILE.model, use_gyro=PROFILE.use_gyro)
    corr = {}
    for name, e in (("aided", est), ("plain", ref)):
        q = force_quality(
            trial="f", height_mm=50.0, t=imu.t, states=e.x, mass_kg=3.45, gt=g, had_contact=True
        )
        corr[name] = q.corr
    assert corr["aided"] is not None and corr["aided"] > MIN_FORCE_CORR, corr
    assert corr["aided"] > corr["plain"], corr
    # without wheel channels the option is the gyro-aided filter, bit for bit
    bare = replace(imu, wheels=None)
    plain = estimate_speed_aided(bare, PROFILE.model, aid, use_gyro=PROFILE.use_gyro)
    np.testing.assert_allclose(plain.x, ref.x, rtol=1e-9, atol=1e-12)


def test_profile_accepts_and_refuses_the_new_sections() -> None:
    d = profile_to_dict(PROFILE)
    assert {"risk_wheels", "stranded"} <= set(d)
    assert profile_from_dict(json.loads(json.dumps(d))) == PROFILE
    bad = dict(d, risk_wheels=d["risk"])  # an IMU-only model is no wheel model
    with pytest.raises(ProfileError, match="risk_wheels"):
        profile_from_dict(bad)
    bad = dict(d, risk=d["risk_wheels"])
    with pytest.raises(ProfileError, match="risk"):
        profile_from_dict(bad)
    bad = dict(d, stranded={**d["stranded"], "window_s": -1.0})
    with pytest.raises(ValueError, match="window_s"):
        profile_from_dict(bad)
    bad = dict(d, stranded={**d["stranded"], "nope": 1})
    with pytest.raises(ValueError, match="nope"):
        profile_from_dict(bad)
    bad = dict(d, speed_aid={"wheel_radius_m": 0.0})
    with pytest.raises(ValueError, match="wheel_radius_m"):
        profile_from_dict(bad)
    assert StrandedParams().to_dict()["hold_s"] > 0.0


def test_shipped_wheel_outputs_match_the_physics_and_the_detector() -> None:
    """Fails when the physics or the detector changed since risk_wheels and stranded were
    fitted (re-run experiments/train_risk_wheels.py)."""
    from paddysim.studies.risk_trials import detector_signature
    from paddysim.trial.provenance import physics_fingerprint

    for section in (PROFILE.risk_wheels, PROFILE.stranded):
        assert section is not None
        prov = section.provenance
        assert prov["physics_fingerprint"] == physics_fingerprint(), (
            "the physics changed: re-run experiments/train_risk_wheels.py"
        )
        assert prov["detector_signature"] == detector_signature(PROFILE, "logistic"), (
            "the detector profile changed: re-run experiments/train_risk_wheels.py"
        )
    assert PROFILE.risk_wheels.horizon_s + PROFILE.risk_wheels.features.contact_offset_s <= 1.0
