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
    from detector.pipeline import default_method, make_detector

    # the online default of the recording's channels (the wheel model is anchored on it)
    method = default_method("online", has_wheels=imu.wheels is not None, profile=PROFILE)
    return run_online(make_detector(method, profile=PROFILE).online(imu.dt), imu)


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
def test_wheel_model_online_matches_offline(trials) -> None:
    """Fresh trials: the streaming estimator with wheels gives the offline p_stranded of
    the wheel model (its ranking of 60 above 40 mm: the slow test below)."""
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
    assert all(0.0 < v < 1.0 for v in p.values()), p


#: Fresh seeds of the ranking test (the default_run block), 8 per height.
RANK_SEEDS = tuple(range(41300, 41308))


def _p_wheels(job: tuple[int, int]) -> float | None:
    from paddysim.physics.trial_config import TrialConfig
    from paddysim.trial.run import run_trial

    h_mm, seed = job
    config = TrialConfig(height_m=h_mm * 1e-3, duration_s=14.0, motor_off_s=14.0)
    imu = run_trial(config, seed).imu
    dets = _dets(imu)[:1]
    if not dets:
        return None
    (est,) = risk_for_trace(imu, dets, PROFILE.risk_model(True))
    return est.p_stranded


@pytest.mark.sim
@pytest.mark.slow
def test_wheel_model_ranks_60_above_40_mm_on_fresh_trials() -> None:
    """The shipped wheel model ranks 60 mm trials (all strand) above 40 mm ones (none
    strands): ROC AUC of the 8 x 8 pairs on fresh seeds at least 0.7 (measured on the
    physics round's physics: 0.80; the IMU-only model 0.78; held-out over 40-60 mm in 2.5 mm
    steps: 0.72, docs/risk.md).  A single pair may invert: the estimate is due 0.6 s after
    the contact, before the ridge's load has separated the two."""
    from concurrent.futures import ProcessPoolExecutor

    jobs = [(h, s) for h in (40, 60) for s in RANK_SEEDS]
    with ProcessPoolExecutor(2) as ex:
        p = dict(zip(jobs, ex.map(_p_wheels, jobs), strict=True))
    assert all(v is not None for v in p.values()), p
    high = [p[(60, s)] for s in RANK_SEEDS]
    low = [p[(40, s)] for s in RANK_SEEDS]
    auc = sum((a > b) + 0.5 * (a == b) for a in high for b in low) / (len(high) * len(low))
    assert auc >= 0.7, (auc, p)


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


#: The speed-aided EKF on fresh 50 mm trials (seeds 41300-41304, fixed run-up, 12 s).
#: Held-out (experiments/results/speed_ekf, 200 trials at 40-60 mm, the physics round's
#: physics): the correlation of m beta v with the true resisting force has median 0.31 and
#: is > 0 in 98 % of the trials; it beats the gyro-aided filter without the speed row on
#: 92.5 % (95 % at 50 mm).  Measured here: 0.14, 0.34, 0.27, 0.24, 0.23 against 0.39,
#: -0.36, -0.26, 0.30, -0.76 (medians 0.24 and -0.26): a single trial may go the other way,
#: so the comparison is of medians.  The bound is 0 (no better than chance would fail).
SPEED_AID_SEEDS = tuple(range(41300, 41305))
MIN_FORCE_CORR = 0.0
#: Mean speed over flat driving against the true body speed: within 15 % (measured -6.7 %;
#: the lobe gait makes the instantaneous body speed swing by +-0.05 m/s around 0.10 m/s,
#: so the mean, not the RMS, is the filter's job).
MAX_MEAN_SPEED_ERROR = 0.15


@pytest.mark.sim
def test_speed_aided_ekf_on_fresh_50_mm_trials() -> None:
    from paddysim.evaluation.force_quality import force_quality
    from paddysim.physics.trial_config import TrialConfig
    from paddysim.trial.run import run_trial

    aid = PROFILE.speed_aid
    assert aid is not None
    corr: dict[str, list[float]] = {"aided": [], "plain": []}
    for seed in SPEED_AID_SEEDS:
        r = run_trial(TrialConfig(height_m=0.05, duration_s=12.0, motor_off_s=12.0), seed)
        imu, gt = r.imu, r.ground_truth
        est = estimate_speed_aided(imu, PROFILE.model, aid, use_gyro=PROFILE.use_gyro)
        v_true = np.interp(imu.t, gt.t, np.gradient(np.asarray(gt.pos)[:, 0], gt.t))
        on = np.flatnonzero(imu.motor > 0.5)
        flat = (imu.t > imu.t[on[0]] + 1.0) & (imu.t < r.summary.t_contact_s - 0.5)
        err = float(est.x[flat, IV].mean() / v_true[flat].mean() - 1.0)
        assert abs(err) <= MAX_MEAN_SPEED_ERROR, (seed, err)
        g = {
            "t": np.asarray(gt.t),
            "quat": np.asarray(gt.quat),
            "ridge_force": np.asarray(gt.ridge_force),
            "ridge_force_t": np.asarray(gt.t),
        }
        y = measurements_from_arrays(imu.accel, imu.gyro, use_gyro=PROFILE.use_gyro)
        ref = estimate(y, imu.motor, imu.dt, PROFILE.model, use_gyro=PROFILE.use_gyro)
        for name, e in (("aided", est), ("plain", ref)):
            q = force_quality(
                trial="f", height_mm=50.0, t=imu.t, states=e.x, mass_kg=3.45, gt=g,
                had_contact=True,
            )  # fmt: skip
            assert q.corr is not None, (seed, name)
            corr[name].append(q.corr)
        # without wheel channels the option is the gyro-aided filter, bit for bit
        bare = replace(imu, wheels=None)
        plain = estimate_speed_aided(bare, PROFILE.model, aid, use_gyro=PROFILE.use_gyro)
        np.testing.assert_allclose(plain.x, ref.x, rtol=1e-9, atol=1e-12)
    assert min(corr["aided"]) > MIN_FORCE_CORR, corr
    assert np.median(corr["aided"]) > np.median(corr["plain"]), corr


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
    from detector.pipeline import default_method
    from paddysim.studies.risk_trials import detector_signature
    from paddysim.trial.provenance import physics_fingerprint

    for section in (PROFILE.risk_wheels, PROFILE.stranded):
        assert section is not None
        prov = section.provenance
        assert prov["physics_fingerprint"] == physics_fingerprint(), (
            "the physics changed: re-run experiments/train_risk_wheels.py"
        )
        # anchored on the online default for recordings with wheel channels
        method = default_method("online", has_wheels=True, profile=PROFILE)
        assert prov["detector_method"] == method
        assert prov["detector_signature"] == detector_signature(PROFILE, method), (
            "the detector profile changed: re-run experiments/train_risk_wheels.py"
        )
    assert PROFILE.risk_wheels.horizon_s + PROFILE.risk_wheels.features.contact_offset_s <= 1.0
