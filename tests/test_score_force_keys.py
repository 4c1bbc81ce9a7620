"""``paddysim score --json``: the force estimates' window scores, latency in samples and
from the sustained-push onset (synthetic trial files with wheel channels: no MuJoCo)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from _trial_files import write_synthetic_trial
from _wheel_traces import PUSH_AT_S, write_pushed_trial
from detector.decision import Detection
from paddysim.cli import main
from paddysim.evaluation.metrics import ScoringParams, aggregate, score_trial
from paddysim.evaluation.push_onset import push_onset


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


def test_push_onset_waits_for_a_sustained_force() -> None:
    """A 0.1 s strike, contact lost, then a push held from 2.0 s: the onset is 2.0 s."""
    t = np.arange(0.0, 5.0, 1.0 / 60.0)
    f = np.where((t >= 1.0) & (t < 1.1), 12.0, 0.0) + np.where(t >= 2.0, 5.0, 0.0)
    weight = 3.45 * 9.81  # 0.1 of it: 3.4 N
    assert push_onset(t, f, 1.0, weight) == pytest.approx(2.0, abs=1.0 / 60.0)
    assert push_onset(t, np.where(t >= 1.0, 2.0, 0.0), 1.0, weight) is None  # under 0.1 W
    assert push_onset(t, f, None, weight) is None


def test_latency_in_samples_and_from_the_push() -> None:
    params = ScoringParams()
    det = Detection(t_collision_s=10.1, t_decision_s=10.6, strength=1.0)
    s = score_trial("a", 50.0, 10.0, [det], params, dt_s=0.05, t_push_s=10.4)
    assert s.latency_samples == pytest.approx(12.0)
    assert s.latency_from_push_s == pytest.approx(0.2)
    agg = aggregate("m", "-", "online", [s])
    assert agg.latency_median_samples == pytest.approx(12.0)
    assert agg.latency_from_push_median_s == pytest.approx(0.2)
    assert agg.to_dict()["heights"]["50"]["latency_from_push_median_s"] == pytest.approx(0.2)


def test_score_json_has_the_force_and_latency_keys(tmp_path, capsys) -> None:
    pushed = tmp_path / "pushed.mcap"
    write_pushed_trial(pushed, np.random.default_rng(11), push_n=5.0, free_offset_nm=0.0)
    imu_only = tmp_path / "imu_only.mcap"
    write_synthetic_trial(imu_only, np.random.default_rng(42), 8.0, 50.0)
    argv = ["score", str(pushed), str(imu_only), "--json", "--mode", "online"]
    argv += ["--method", "logistic,clock,wheel-dob", "--workers", "1"]
    assert main(argv) in (0, 1)
    out = json.loads(capsys.readouterr().out)
    assert out["push_onset_median_s"] == pytest.approx(0.0, abs=0.02)  # a push from contact
    summary = out["estimation"]["summary"]["all"]
    for key in ("corr_median", "corr_smoothed_median", "mean_force_rel_error_median"):
        assert key in summary
    # the force observer's scores (the trial with wheel channels), finite and good on a
    # clean constant push
    assert _finite(summary["corr_smoothed_median"])
    assert summary["mean_force_rel_error_median"] < 0.25
    estimators = summary["estimators"]
    assert {"ekf", "force_observer"} <= set(estimators)
    assert _finite(estimators["ekf"]["mean_force_rel_error_median"])
    methods = {m["method"]: m for m in out["methods"]}
    dob = methods["wheel-dob"]
    assert dob["hits"] == 1  # the push, on the wheel trial
    for key in ("latency_median_samples", "latency_from_push_median_s"):
        assert _finite(dob[key]), key
    assert dob["latency_median_samples"] == pytest.approx(dob["latency_median_s"] / 0.05)
    assert all("latency_median_samples" in m for m in out["methods"])
    assert PUSH_AT_S > 0


def _topics(path) -> set[str]:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    return {c.topic for c in summary.channels.values()}


def test_detect_write_mcap_has_the_push_force_topics(tmp_path, capsys) -> None:
    pushed, plain = tmp_path / "pushed.mcap", tmp_path / "imu_only.mcap"
    write_pushed_trial(pushed, np.random.default_rng(11), push_n=5.0)
    write_synthetic_trial(plain, np.random.default_rng(42), 8.0, 50.0)
    out_w, out_i = tmp_path / "out_w.mcap", tmp_path / "out_i.mcap"
    assert main(["detect", str(pushed), "--mode", "online", "--write-mcap", str(out_w)]) == 0
    assert main(["detect", str(plain), "--mode", "online", "--write-mcap", str(out_i)]) == 0
    capsys.readouterr()
    push = {"/detector/push_force", "/detector/push_force_smoothed"}
    assert push <= _topics(out_w)
    assert not push & _topics(out_i)  # an IMU-only recording: no force topics
    from detector.io import ReadOptions, read_trace

    assert read_trace(out_w, "mcap", ReadOptions()).n > 0  # the output reads back
