"""The wheel-aware online detector (method ``wheel-logistic``): the lobe-phase baseline on
a synthetic trace, the default-method choice, IMU-only recordings unchanged, and fresh
MuJoCo trials."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from detector.decision import accepts_wheels, run_online
from detector.decision.wheel_features import (
    LobeBaseline,
    WheelFeatureParams,
    WheelFeatures,
    phase_regressor,
    wheel_feature_names,
)
from detector.decision.wheel_logistic import NO_WHEELS, OnlineWheelLogistic
from detector.pipeline import (
    DEFAULT_ONLINE_METHOD,
    DEFAULT_WHEEL_ONLINE_METHOD,
    WHEEL_METHODS,
    default_method,
    detect,
    make_detector,
)
from detector.profiles import load_profile, profile_from_dict, profile_to_dict
from detector.trace import ImuTrace
from detector.wheels import WheelChannels
from paddysim.seeds import seed_range

PROFILE = load_profile("paddysim")
DT = 0.05  # s, the simulator's IMU interval
#: Fresh default-run trial seeds (range default_run, 41000-41999; no other test uses them).
FRESH_SEEDS = (41_400, 41_401)


def _pattern(angle: np.ndarray, params: WheelFeatureParams) -> np.ndarray:
    """A known lobe-phase pattern (mean 0.2, first and second harmonic of one lobe)."""
    phi = 2.0 * np.pi * angle / params.cycle_rad
    return 0.2 + 0.15 * np.cos(phi) - 0.08 * np.sin(2.0 * phi)


def test_lobe_baseline_recovers_a_known_phase_pattern() -> None:
    """Harmonic RLS on the encoder angle: after 6 s of noisy free driving it predicts the
    pattern at any phase within 0.01 (noise 0.01), from the phase alone."""
    p = WheelFeatureParams()
    rng = np.random.default_rng(7)
    base = LobeBaseline(1, p, DT)
    speed = 1.05  # rad/s, the wheels' free-running speed
    for k in range(120):
        angle = speed * DT * k
        y = _pattern(np.array([angle]), p)[0] + rng.normal(0.0, 0.01)
        base.learn(angle, np.array([y]))
    test = np.linspace(0.0, 3.0 * p.cycle_rad, 41)
    got = np.array([base.predict(a)[0] for a in test])
    np.testing.assert_allclose(got, _pattern(test, p), atol=0.01)
    assert base.n_learnt == 120
    base.reset()
    assert base.n_learnt == 0 and base.predict(0.3)[0] == 0.0
    assert phase_regressor(0.0, p).shape == (1 + 2 * len(p.harmonics),)


def _synthetic(n: int, step_at: int | None, step: float) -> tuple[np.ndarray, ...]:
    """Wheel-driven signals with the known pattern; from ``step_at`` pitch gets ``step``."""
    p = WheelFeatureParams()
    t = np.arange(n) * DT
    angle = 1.05 * t
    pattern = _pattern(angle, p)
    rate = np.gradient(pattern, DT)  # the gyro sees the pattern's pitch rate
    if step_at is not None:
        rate[step_at] += step / DT  # a pitch step of ``step`` rad
    accel = np.column_stack([0.5 * pattern, np.zeros(n), 9.8 + pattern])
    gyro = np.column_stack([np.zeros(n), rate, np.zeros(n)])
    speed = np.full(n, 1.05)
    effort = 0.4 + 0.1 * pattern
    return t, accel, gyro, speed, effort


def test_wheel_features_cancel_the_pattern_and_show_a_change() -> None:
    """The residual means are ~0 in free driving with a phase-locked pattern, and the
    pitch residual shows a step that the baseline has not learnt."""
    p = WheelFeatureParams()
    names = wheel_feature_names(p)
    for step_at, expect in ((None, 0.0), (100, -0.05)):
        t, accel, gyro, speed, effort = _synthetic(110, step_at, -0.05)
        wf = WheelFeatures(DT, p)
        last = None
        for k in range(t.size):
            last = wf.push(accel[k], gyro[k], 1.0, (speed[k], speed[k], effort[k], effort[k]))
        assert last is not None and wf.armed
        f = dict(zip(names, last, strict=True))
        assert abs(f["ax_0.15"]) < 0.01 and abs(f["effort_0.15"]) < 0.01
        assert f["pitch_0.15"] == pytest.approx(expect, abs=0.01)
    wf = WheelFeatures(DT, p)
    assert wf.push(accel[0], gyro[0], 0.0, (1.0, 1.0, 0.1, 0.1)) is None  # motor off


def test_the_default_online_method_follows_the_wheel_channels() -> None:
    assert DEFAULT_WHEEL_ONLINE_METHOD in WHEEL_METHODS and "logistic" not in WHEEL_METHODS
    assert PROFILE.wheel_logistic is not None and PROFILE.wheel_features is not None
    assert default_method("online", has_wheels=True, profile=PROFILE) == "wheel-logistic"
    assert default_method("online", has_wheels=False, profile=PROFILE) == DEFAULT_ONLINE_METHOD
    assert default_method("online") == DEFAULT_ONLINE_METHOD == "logistic"
    assert default_method("offline", has_wheels=True, profile=PROFILE) == "paper"
    synthetic = load_profile("synthetic")  # no wheel section: the IMU-only default stays
    assert default_method("online", has_wheels=True, profile=synthetic) == "logistic"
    online = make_detector("wheel-logistic", profile=PROFILE).online(DT)
    assert accepts_wheels(online.push)
    assert not accepts_wheels(make_detector("logistic", profile=PROFILE).online(DT).push)


def test_the_profile_sections_round_trip_and_are_checked() -> None:
    data = profile_to_dict(PROFILE)
    again = profile_from_dict(data)
    assert again.wheel_features == PROFILE.wheel_features
    assert again.wheel_logistic == PROFILE.wheel_logistic
    bare = profile_to_dict(load_profile("synthetic"))
    assert "wheel_features" not in bare and "wheel_logistic" not in bare
    with pytest.raises(ValueError, match="wheel_features"):
        profile_from_dict({**data, "wheel_features": {"gap_s": 0.1}})  # < longest window
    weights = data["wheel_logistic"]
    with pytest.raises(ValueError, match="other features"):
        OnlineWheelLogistic(
            DT,
            replace(PROFILE.wheel_logistic, feature_names=("x",) * len(weights["weights"])),
            PROFILE.wheel_features,
        )


def _imu_only_trace(n: int = 200) -> ImuTrace:
    t, accel, gyro, speed, effort = _synthetic(n, 150, -0.1)
    motor = (t >= 0.5).astype(float)
    wheels = WheelChannels(
        position=np.column_stack([np.cumsum(speed) * DT] * 2),
        velocity=np.column_stack([speed, speed]),
        effort=np.column_stack([effort, effort]),
    )
    return ImuTrace(t=t, accel=accel, gyro=gyro, motor=motor, source="synthetic", wheels=wheels)


def test_a_recording_without_wheels_is_refused_with_one_line() -> None:
    trace = replace(_imu_only_trace(), wheels=None)
    with pytest.raises(ValueError, match="needs the wheel channels") as info:
        detect(trace, method="wheel-logistic", mode="online", profile=PROFILE)
    assert "\n" not in str(info.value) and str(info.value) == NO_WHEELS
    online = make_detector("wheel-logistic", profile=PROFILE).online(DT)
    with pytest.raises(ValueError, match="needs the wheel channels"):
        run_online(online, trace)


def test_imu_only_detections_do_not_see_the_wheel_channels() -> None:
    """Every method but the wheel-aware one gives the same detections with and without the
    wheel channels (run_online passes them only to a push that declares them)."""
    trace = _imu_only_trace(400)
    bare = replace(trace, wheels=None)
    for method in ("logistic", "cusum", "clock", "accel-threshold"):
        a = detect(trace, method=method, mode="online", profile=PROFILE).detections
        b = detect(bare, method=method, mode="online", profile=PROFILE).detections
        assert a == b, method


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> dict[str, object]:
    """The same synthetic trial written with and without wheel channels (trial MCAPs)."""
    from _trial_files import write_synthetic_trial

    d = tmp_path_factory.mktemp("wheels")
    out = {}
    for name, wheels in (("wheels", True), ("imu", False)):
        out[name] = d / f"{name}.mcap"
        write_synthetic_trial(out[name], np.random.default_rng(3), 8.0, 50.0, wheels=wheels)
    return out


@pytest.mark.parametrize(("name", "method"), [("wheels", "wheel-logistic"), ("imu", "logistic")])
def test_the_cli_says_which_online_method_ran(recordings, capsys, name, method) -> None:
    """paddysim detect and score without --method: the recording's channels choose."""
    import json

    from paddysim.cli import main

    path = str(recordings[name])
    assert main(["detect", path, "--mode", "online", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["method"] == method
    assert main(["detect", path, "--mode", "online"]) == 0
    assert f"method {method}," in capsys.readouterr().out
    assert main(["score", path, "--mode", "online", "--json"]) == 0
    methods = [m["method"] for m in json.loads(capsys.readouterr().out)["methods"]]
    assert methods == [method]
    assert main(["score", path, "--mode", "online", "--method", "all", "--json"]) == 0
    methods = {m["method"] for m in json.loads(capsys.readouterr().out)["methods"]}
    assert ("wheel-logistic" in methods) == (name == "wheels")
    assert ("wheel-dob" in methods) == (name == "wheels")


@pytest.fixture(scope="module")
def fresh() -> dict[float, object]:
    """Two fresh trials with drawn run-ups: 45 mm and no obstacle (nominal physics)."""
    from paddysim.studies.tuning.trials import TrialSpec, trial_config
    from paddysim.trial.run import run_trial

    out = {}
    for h, seed in zip((45.0, 0.0), FRESH_SEEDS, strict=True):
        out[h] = run_trial(trial_config(TrialSpec(height_mm=h, seed=seed)), seed)
    return out


def test_fresh_seeds_are_default_run_seeds() -> None:
    assert all(s in seed_range("default_run") for s in FRESH_SEEDS)


@pytest.mark.sim
def test_wheel_aware_default_hits_a_45_mm_contact_within_0_6_s(fresh) -> None:
    r = fresh[45.0]
    t_c = r.summary.t_contact_s
    assert r.imu.wheels is not None and t_c is not None
    method = default_method("online", has_wheels=True, profile=PROFILE)
    result = detect(r.imu, method=method, mode="online", profile=PROFILE)
    assert result.method == "wheel-logistic"
    hits = [d for d in result.detections if -0.25 <= d.t_collision_s - t_c <= 1.0]
    assert len(hits) == 1 and len(result.detections) == 1
    assert 0.0 <= hits[0].t_decision_s - t_c <= 0.6
    assert math.isfinite(hits[0].strength) and 0.0 < hits[0].strength <= 1.0


@pytest.mark.sim
def test_wheel_aware_default_is_silent_without_an_obstacle(fresh) -> None:
    r = fresh[0.0]
    assert r.summary.t_contact_s is None and r.imu.wheels is not None
    result = detect(r.imu, method="wheel-logistic", mode="online", profile=PROFILE)
    assert result.detections == ()
    # causal: the online detector fed sample by sample gives the same (none)
    online = make_detector("wheel-logistic", profile=PROFILE).online(r.imu.dt)
    assert run_online(online, r.imu) == ()
