"""The paper's own filter (method ``paper``): X' and Z' only, a_x follows X' (issue 20)."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from _synthetic import collision_trace
from detector.decision import run_online
from detector.decision.paper_filter import (
    FOLLOW_CRITERION,
    SIMULATED_PAPER_FILTER_MODEL,
    PaperFilter,
    follow_ratio,
    legacy_paper_filter,
)
from detector.pipeline import METHODS, RULE_METHODS, detect, make_detector
from detector.profiles import Profile, load_profile, profile_from_dict, profile_to_dict
from paddysim.seeds import seed_range

#: A fresh no-obstacle trial of the default run (fresh range 41000-41999, a seed no other
#: test uses), 10 s long: 2 s at rest, 8 s driving.
FRESH_SEED = 41_020
FRESH_DURATION_S = 10.0


def _garbage_gyro(trace, rng: np.random.Generator):
    """The same trace with every gyro channel replaced by loud noise (rad/s)."""
    return replace(trace, gyro=rng.normal(0.0, 50.0, size=trace.gyro.shape))


def test_both_filters_are_methods() -> None:
    assert "paper" in METHODS and "paper-gyro" in METHODS
    assert set(RULE_METHODS) == {"paper", "paper-gyro"}
    profile = load_profile("paddysim")
    assert make_detector("paper", profile=profile).use_gyro is False
    assert make_detector("paper-gyro", profile=profile).use_gyro is profile.use_gyro is True


@pytest.mark.parametrize("profile_name", ["paddysim", "synthetic"])
def test_the_paper_filter_uses_no_gyro(profile_name: str) -> None:
    """A garbage gyro channel gives bit-identical estimates and detections, offline and
    online; the gyro-aided variant on the same traces does change (the test can fail)."""
    profile = load_profile(profile_name)
    trace = collision_trace(np.random.default_rng(7), t_c=8.0, beta_step=5.0).trace
    noisy = _garbage_gyro(trace, np.random.default_rng(8))
    clean_r = detect(trace, method="paper", profile=profile)
    noisy_r = detect(noisy, method="paper", profile=profile)
    for key in ("a_x_hat", "beta_hat", "accel_band_power", "beta_band_power"):
        assert np.array_equal(clean_r.series[key], noisy_r.series[key]), key
    assert clean_r.detections == noisy_r.detections
    online = [run_online(make_detector("paper", profile=profile).online(tr.dt), tr)
              for tr in (trace, noisy)]  # fmt: skip
    assert online[0] == online[1]
    gyro_r = [detect(tr, method="paper-gyro", profile=profile) for tr in (trace, noisy)]
    assert not np.array_equal(gyro_r[0].series["a_x_hat"], gyro_r[1].series["a_x_hat"])


@pytest.fixture(scope="module")
def fresh_trial():
    """A fresh 10 s no-obstacle MuJoCo trial (the paper's layout)."""
    from paddysim.physics.trial_config import TrialConfig
    from paddysim.trial.run import run_trial

    assert seed_range("default_run").first <= FRESH_SEED <= seed_range("default_run").last
    config = TrialConfig(height_m=0.0, duration_s=FRESH_DURATION_S, motor_off_s=FRESH_DURATION_S)
    trial = run_trial(config, FRESH_SEED)
    assert trial.summary.t_contact_s is None
    return trial


@pytest.mark.sim
def test_a_x_follows_x_on_a_fresh_no_obstacle_trial(fresh_trial) -> None:
    """The shipped profile's paper filter meets the documented criterion on a fresh MuJoCo
    trial; the gyro-aided filter, which removes gravity from a_x, does not."""
    trial = fresh_trial
    profile = load_profile("paddysim")
    ratios = {}
    for method in ("paper", "paper-gyro"):
        res = detect(trial.imu, method=method, profile=profile)
        ratios[method] = follow_ratio(res.series["a_x_hat"], trial.imu.accel[:, 0])
    assert ratios["paper"] <= FOLLOW_CRITERION.max_ratio, ratios
    assert ratios["paper-gyro"] > FOLLOW_CRITERION.max_ratio, ratios


def test_follow_ratio() -> None:
    x = np.sin(np.linspace(0.0, 10.0, 200))
    assert follow_ratio(x, x) == 0.0
    assert follow_ratio(np.zeros_like(x), x) == pytest.approx(1.0)
    assert follow_ratio(0.9 * x, x) == pytest.approx(0.1)
    with pytest.raises(ValueError):
        follow_ratio(x[:-1], x)
    with pytest.raises(ValueError):
        follow_ratio(x, np.zeros_like(x))


def test_profile_section_round_trip_and_legacy_default(tmp_path) -> None:
    """The paper_filter section survives JSON; a file without it (written before it
    existed) gets the simulator's two-accelerometer model; unknown fields are refused."""
    prof = load_profile("paddysim")
    data = profile_to_dict(prof)
    legacy = {k: v for k, v in data.items() if k != "paper_filter"}
    assert profile_from_dict(legacy).paper_filter == legacy_paper_filter()
    assert legacy_paper_filter().model == SIMULATED_PAPER_FILTER_MODEL
    tuned = replace(
        prof,
        paper_filter=PaperFilter(
            model=replace(SIMULATED_PAPER_FILTER_MODEL, q_beta=10.0),
            decision={"paul": replace(prof.paper_filter.decision_for("paul"), guard_s=2.0)},
            provenance={"method": "test"},
        ),
    )
    back = profile_from_dict(json.loads(json.dumps(profile_to_dict(tuned))))
    assert back.paper_filter.model.q_beta == 10.0
    assert back.paper_filter.decision_for("paul").guard_s == 2.0
    assert back.paper_filter.provenance == {"method": "test"}
    # the gyro-aided filter keeps its own section
    assert back.model == prof.model and back.decision == prof.decision
    for bad in ({"typo": 1}, {"model": {"q_a_typo": 1.0}}):
        with pytest.raises(ValueError, match="paper_filter"):
            profile_from_dict({**legacy, "paper_filter": bad})
    # the code defaults (the "synthetic" profile) keep the filter's own model
    assert Profile(name="x").paper_filter == PaperFilter()


def test_the_paper_rule_reads_its_own_section() -> None:
    """Muting the paper filter's rule silences ``paper`` but not ``paper-gyro``, and muting
    the top-level rule silences ``paper-gyro`` but not ``paper``."""
    trace = collision_trace(np.random.default_rng(42), t_c=8.0, beta_step=5.0).trace
    base = load_profile("synthetic")
    assert detect(trace, method="paper", profile=base).detections
    assert detect(trace, method="paper-gyro", profile=base, use_gyro=False).detections
    deaf = replace(base.decision_for("paul"), accel_peak_db=100.0)
    muted_paper = replace(base, paper_filter=base.paper_filter.with_decision("paul", deaf))
    assert detect(trace, method="paper", profile=muted_paper).detections == ()
    assert detect(trace, method="paper-gyro", profile=muted_paper, use_gyro=False).detections
    muted_gyro = replace(base, decision={**base.decision, "paul": deaf})
    assert detect(trace, method="paper", profile=muted_gyro).detections
    assert detect(trace, method="paper-gyro", profile=muted_gyro, use_gyro=False).detections == ()


@pytest.mark.sim
def test_the_noise_is_the_smoothest_that_follows_x(fresh_trial) -> None:
    """The tuning's choose_paper_noise takes the first candidate of its grid (smoothest
    first) that meets the criterion, and refuses trials with contact."""
    from paddysim.studies.tuning.noise import choose_paper_noise, follow_ratios
    from paddysim.trial.record import TrialRecord

    trial = TrialRecord(
        height_mm=0.0,
        seed=FRESH_SEED,
        perturbed=False,
        imu=fresh_trial.imu,
        t_contact_s=None,
        stranded=False,
        motor_on_s=2.0,
        drive_s=FRESH_DURATION_S - 2.0,
        run_up_m=0.3,
    )
    model, record = choose_paper_noise([trial])
    assert record["ratio_worst"] <= FOLLOW_CRITERION.max_ratio
    assert follow_ratios([trial], model)[0] == pytest.approx(record["ratio_worst"])
    tried = record["tried"]
    assert tried[-1][:2] == [model.q_a, model.q_theta]
    assert all(worst > FOLLOW_CRITERION.max_ratio for _, _, worst in tried[:-1])
    with pytest.raises(ValueError, match="no-obstacle"):
        choose_paper_noise([replace(trial, t_contact_s=5.0)])
