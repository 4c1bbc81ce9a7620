"""Scoring the stranding-risk estimate: AUC, Brier, lead time, reliability (issue 9 item 2)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from detector.decision import Detection
from paddysim.evaluation.metrics import ScoringParams, aggregate, score_trial
from paddysim.evaluation.risk_scoring import brier_score, reliability, roc_auc, stranding_fire_time

W = ScoringParams()


def test_auc_and_brier_on_known_values() -> None:
    labels = [True, True, False, False]
    p = [0.9, 0.4, 0.5, 0.1]
    assert roc_auc(labels, p) == pytest.approx(3 / 4)  # 3 of the 4 pairs ordered right
    assert roc_auc([True, False], [0.5, 0.5]) == pytest.approx(0.5)  # a tie counts half
    assert roc_auc([True, True], [0.1, 0.2]) is None  # one class only
    assert brier_score(labels, p) == pytest.approx((0.01 + 0.36 + 0.25 + 0.01) / 4)
    assert brier_score([], []) is None


def test_reliability_bins() -> None:
    bins = reliability([True, False, True, True], [0.05, 0.15, 0.85, 0.95])
    assert [b.n for b in bins] == [2, 0, 0, 0, 2]
    assert bins[0].observed == pytest.approx(0.5) and bins[0].mean_p == pytest.approx(0.1)
    assert bins[4].observed == 1.0 and bins[1].mean_p is None


def test_stranding_rule_fire_time() -> None:
    t = np.arange(0.0, 14.0, 0.02)
    x = 0.4 + 0.1 * np.clip(t - 2.0, 0.0, 4.0)  # 0.1 m/s from 2 s, stuck from 6 s
    normal = np.where(t >= 5.5, 5.0, 0.0)  # touching the ridge from 5.5 s
    gt = {"t": t, "pos": np.column_stack([x, 0 * t, 0 * t]), "ridge_normal": normal,
          "ridge_normal_t": t}  # fmt: skip
    fire = stranding_fire_time(gt, 2.0, 14.0)
    # progress over the 2 s window (0.5 s end means) = 0.1 (7.75 - t) m < 10 mm
    assert 7.6 < fire <= 7.7
    gt_no_contact = {**gt, "ridge_normal": 0 * t}
    assert stranding_fire_time(gt_no_contact, 2.0, 14.0) is None


def _est(p: float, t_risk: float):
    return type("E", (), {"p_stranded": p, "t_risk_s": t_risk})()


def test_trial_scores_carry_the_hit_risk_and_lead() -> None:
    hit = Detection(t_collision_s=5.1, t_decision_s=5.5, strength=1.0)
    s = score_trial(
        "a", 60, 5.0, [hit], W, stranded=True, t_strand_s=7.7, risk=lambda d: _est(0.8, 5.9)
    )
    assert (s.p_stranded, s.t_risk_s) == (0.8, 5.9)
    assert s.risk_lead_s == pytest.approx(1.8)
    miss = score_trial("b", 60, 5.0, [], W, stranded=True, risk=lambda d: _est(0.8, 5.9))
    assert miss.p_stranded is None and miss.risk_lead_s is None


def test_aggregate_risk_metrics() -> None:
    def trial(name, stranded, p, lead_t):
        hit = Detection(t_collision_s=5.0, t_decision_s=5.5, strength=1.0)
        return score_trial(name, 50, 5.0, [hit], W, stranded=stranded,
                           t_strand_s=lead_t, risk=lambda d: _est(p, 6.0))  # fmt: skip

    scores = [trial("a", True, 0.9, 8.0), trial("b", True, 0.4, 7.0), trial("c", False, 0.5, None),
              trial("d", False, 0.1, None)]  # fmt: skip
    agg = aggregate("m", "paul", "online", scores)
    assert agg.risk_trials == 4
    assert agg.risk_auc == pytest.approx(0.75)
    assert agg.risk_brier == pytest.approx((0.01 + 0.36 + 0.25 + 0.01) / 4)
    assert agg.risk_lead_median_s == pytest.approx(1.5) and agg.risk_lead_min_s == 1.0
    assert agg.heights[50.0].risk_auc == pytest.approx(0.75)
    assert "risk_auc" in agg.to_dict()["heights"]["50"]


@pytest.fixture
def risk_profile(tmp_path):
    """The synthetic profile with a constant risk model (p = sigmoid(0.4) everywhere)."""
    risk = pytest.importorskip("detector.assessment.risk")
    from detector.profiles import Profile, load_profile, save_profile

    if "risk" not in {f.name for f in dataclasses.fields(Profile)}:
        pytest.skip("the profile has no risk section in this tree")
    model = risk.RiskModel(
        names=(risk.FEATURE_NAMES[0],), mean=(0.0,), scale=(1.0,), coef=(0.0,), intercept=0.4
    )
    path = tmp_path / "risky.json"
    save_profile(dataclasses.replace(load_profile("synthetic"), risk=model), path)
    return path, 1.0 / (1.0 + np.exp(-0.4))


def test_detect_json_carries_p_stranded(risk_profile, tmp_path, capsys) -> None:
    from _trial_files import write_synthetic_trial
    from paddysim.cli import main

    profile, p = risk_profile
    path = tmp_path / "run.mcap"
    write_synthetic_trial(path, np.random.default_rng(42), 8.0, 50.0)  # a clear collision
    argv = ["detect", str(path), "--json", "--mode", "online", "--method", "paper"]
    assert main([*argv, "--profile", str(profile)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["detections"], doc
    for d in doc["detections"]:
        assert d["p_stranded"] == pytest.approx(p)
        assert d["t_risk_s"] >= d["t_collision_s"]
    human = ["detect", str(path), "--mode", "online", "--method", "paper"]
    assert main([*human, "--profile", str(profile)]) == 0
    assert f"p_stranded {p:.2f}" in capsys.readouterr().out


def test_score_reports_risk_and_plots_reliability(risk_profile, tmp_path, capsys) -> None:
    from _trial_files import write_synthetic_trial
    from paddysim.cli import main

    profile, p = risk_profile
    rng = np.random.default_rng(42)
    files = []
    for k, (t_c, h) in enumerate([(8.0, 50.0), (7.0, 40.0)]):
        files.append(tmp_path / f"t{k}.mcap")
        write_synthetic_trial(files[-1], rng, t_c, h)
    plot = tmp_path / "s.png"
    argv = ["score", *map(str, files), "--method", "paper", "--mode", "online", "--json"]
    assert main([*argv, "--profile", str(profile), "--plot", str(plot)]) == 0
    (m,) = json.loads(capsys.readouterr().out)["methods"]
    assert m["risk_trials"] >= 1
    assert m["risk_brier"] == pytest.approx(p**2)  # no trial strands: (p - 0)^2
    assert m["risk_auc"] is None  # one class only
    from matplotlib.image import imread

    assert imread(plot).shape[1] == 1500  # three 5-inch panels at 100 dpi
