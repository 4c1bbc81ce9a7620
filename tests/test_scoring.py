"""Scoring detectors against ground truth: matching rules, aggregates and `paddysim score`."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from _trial_files import write_synthetic_trial
from detector.decision import Detection
from detector.pipeline import DEFAULT_ONLINE_METHOD, METHODS, WHEEL_METHODS, default_method
from paddysim.cli import main
from paddysim.evaluation.metrics import (
    ScoringParams,
    aggregate,
    match_detections,
    score_trial,
    with_clock_margin,
)

P = ScoringParams(early_tolerance_s=1.0, late_tolerance_s=3.0)  # the old, wider window


def _d(tc: float, td: float | None = None) -> Detection:
    return Detection(
        t_collision_s=tc, t_decision_s=td if td is not None else tc + 1.0, strength=1.0
    )


def test_closest_detection_in_the_window_is_the_hit() -> None:
    hit, false = match_detections([_d(2.0), _d(8.4), _d(9.5)], 8.0, P)
    assert hit is not None and hit.t_collision_s == 8.4 and false == 2


def test_detections_outside_the_window_are_false_alarms() -> None:
    hit, false = match_detections([_d(6.9), _d(11.1)], 8.0, P)
    assert hit is None and false == 2
    hit, false = match_detections([_d(7.0), _d(11.0)], 8.0, P)  # both edges count
    assert hit is not None and hit.t_collision_s == 7.0 and false == 1


def test_no_contact_means_every_detection_is_false() -> None:
    assert match_detections([_d(5.0)], None, P) == (None, 1)
    assert match_detections([], None, P) == (None, 0)


def test_aggregate_rates_errors_and_latency() -> None:
    scores = [
        score_trial("a", 30, 5.0, [_d(5.5, 6.0)], P),  # hit, err +0.5, latency 1.0
        score_trial("b", 30, 5.0, [_d(4.5, 7.0), _d(12.0)], P),  # hit, err -0.5, lat 2.0, 1 FA
        score_trial("c", 50, 5.0, [], P),  # miss
        score_trial("d", 0, None, [_d(3.0)], P),  # false alarm, no contact
    ]
    agg = aggregate("paper", "paul", "online", scores)
    assert agg.trials == 4 and agg.contact_trials == 3
    assert agg.detection_rate == pytest.approx(2 / 3)
    assert agg.false_alarm_trials == 2
    assert agg.false_alarms_per_trial == pytest.approx(0.5)
    assert agg.timing_error_median_s == pytest.approx(0.0)
    assert agg.timing_error_mean_abs_s == pytest.approx(0.5)
    assert agg.latency_median_s == pytest.approx(1.5)


@pytest.fixture(scope="module")
def trial_files(tmp_path_factory):
    rng = np.random.default_rng(42)
    d = tmp_path_factory.mktemp("score")
    files = []
    for k, (t_c, h) in enumerate([(8.0, 50.0), (7.0, 40.0), (None, 0.0)]):
        path = d / f"trial{k}.mcap"
        write_synthetic_trial(path, rng, t_c, h)
        files.append(path)
    return files


def test_score_cli_json_and_outputs(trial_files, tmp_path, capsys) -> None:
    plot, table = tmp_path / "s.png", tmp_path / "s.csv"
    rc = main(
        [
            "score",
            *map(str, trial_files),
            "--method",
            "paper,cusum",
            "--profile",  # the traces come from the filter's own model
            "synthetic",
            "--json",
            "--plot",
            str(plot),
            "--csv",
            str(table),
        ]
    )
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["trials"] == 3 and out["failures"] == []
    by = {m["method"]: m for m in out["methods"]}
    assert set(by) == {"paper", "cusum"}
    paper = by["paper"]
    assert paper["contact_trials"] == 2
    # The paper's detector finds these clear synthetic collisions (its own tests: 0.25 s).
    assert paper["detection_rate"] == 1.0
    assert abs(paper["timing_error_median_s"]) < 0.25
    assert plot.stat().st_size > 0
    rows = table.read_text().splitlines()
    assert rows[0].startswith("method,trial,") and len(rows) == 1 + 2 * 3


def test_score_thresholds_fail_the_run(trial_files, capsys) -> None:
    rc = main(
        [
            "score",
            *map(str, trial_files),
            "--method",
            "accel-threshold",  # causal: its offline decisions have a latency
            "--max-latency",
            "0.0",
            "--profile",
            "synthetic",
        ]
    )
    out = capsys.readouterr().out
    assert rc == 1 and "FAIL: accel-threshold: latency_median_s = " in out
    assert "limit max_latency_median_s (must be <= 0)" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["nonexistent.mcap"], "no such file"),
        (["{file}", "--method", "magic"], "--method: unknown magic"),
        (
            ["{file}", "--plot", "/nonexistent/dir/x.png"],
            "--plot /nonexistent/dir/x.png: directory",
        ),
        (["{dir}"], "no manifest.csv"),
    ],
)
def test_score_bad_input(trial_files, tmp_path, capsys, argv, message) -> None:
    argv = [a.format(file=trial_files[0], dir=tmp_path) for a in argv]
    assert main(["score", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_score_refuses_files_without_ground_truth(tmp_path, capsys) -> None:
    path = tmp_path / "plain.mcap"
    path.write_bytes(b"not an mcap")
    assert main(["score", str(path)]) == 2
    assert capsys.readouterr().err.count("\n") == 1


# -- the clock baseline and each method's margin over it -----------------------------------


def test_margins_over_the_clock_are_rate_differences() -> None:
    """Known rates: the method hits 2 of 3 contacts with 1 false alarm in 4 trials, the
    clock hits 1 of 3 with 3 false alarms; margins +1/3 and -0.5."""
    method = [[_d(5.2)], [_d(5.1), _d(12.0)], [], []]
    clock = [[_d(5.3)], [_d(3.0)], [_d(3.0)], [_d(3.0)]]
    trials = [("a", 30, 5.0), ("b", 30, 5.0), ("c", 50, 5.0), ("d", 0, None)]
    scores = []
    for (name, h, t_c), m, c in zip(trials, method, clock, strict=True):
        ref = score_trial(name, h, t_c, c, P)
        scores.append(with_clock_margin(score_trial(name, h, t_c, m, P), ref))
    agg = aggregate("m", "paul", "online", scores)
    assert agg.detection_rate == pytest.approx(2 / 3)
    assert agg.false_alarms_per_trial == pytest.approx(0.25)
    assert agg.detection_rate_over_clock == pytest.approx(2 / 3 - 1 / 3)
    assert agg.false_alarms_per_trial_over_clock == pytest.approx(0.25 - 0.75)
    assert agg.heights[30.0].detection_rate_over_clock == pytest.approx(0.5)  # 2/2 - 1/2
    assert agg.heights[0.0].detection_rate_over_clock is None  # no contact there
    assert agg.heights[0.0].false_alarms_per_trial_over_clock == pytest.approx(-1.0)
    with pytest.raises(ValueError, match="clock margin"):
        with_clock_margin(scores[0], score_trial("b", 30, 5.0, [], P))
    # without a clock score there is no margin (not a zero one)
    plain = aggregate("m", "paul", "online", [score_trial("a", 30, 5.0, [], P)])
    assert plain.detection_rate_over_clock is None


@pytest.fixture(scope="module")
def clock_profile(tmp_path_factory):
    """The synthetic profile with the clock at 6 s after the 2 s motor start: its alarm at
    8.0 s hits both contacts (8.0 and 7.0 s, window +1.0 s) and is false on the third."""
    path = tmp_path_factory.mktemp("clock") / "clock6.json"
    path.write_text(json.dumps({"name": "clock6", "clock": {"delay_s": 6.0, "provenance": "t"}}))
    return path


@pytest.mark.heavy
def test_the_clock_is_scored_and_every_row_has_its_margin(
    trial_files, clock_profile, tmp_path, capsys
) -> None:
    table = tmp_path / "s.csv"
    argv = ["score", *map(str, trial_files), "--method", "all", "--mode", "online",
            "--profile", str(clock_profile)]  # fmt: skip
    rc = main([*argv, "--json", "--csv", str(table)])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["clock"] == {"delay_s": 6.0, "provenance": "t"}
    by = {m["method"]: m for m in out["methods"]}
    assert set(by) == set(METHODS) - set(WHEEL_METHODS)  # no wheel channels in these files
    clock = by["clock"]
    assert clock["detection_rate"] == 1.0
    assert clock["false_alarms_per_trial"] == pytest.approx(1 / 3)
    assert clock["latency_max_s"] == pytest.approx(1.0)  # decided at 8.0 s, contact 7.0 s
    for m in by.values():
        assert m["detection_rate_over_clock"] == pytest.approx(m["detection_rate"] - 1.0)
        fa = m["false_alarms_per_trial"] - 1 / 3
        assert m["false_alarms_per_trial_over_clock"] == pytest.approx(fa)
        assert set(m["heights"]["50"]) >= {"detection_rate_over_clock"}
    with table.open() as f:
        rows = list(csv.DictReader(f))
    assert {"hit_over_clock", "false_alarms_over_clock"} <= set(rows[0])
    no_contact = [r for r in rows if r["method"] == "clock" and r["t_contact_s"] == ""]
    assert [r["hit_over_clock"] for r in no_contact] == [""]  # no contact: no hit margin
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "det-clk" in text and "FA-clk" in text and "6 s after motor start" in text
    # the overall row (the per-height table's rows read "clock <height>")
    (line,) = [ln for ln in text.splitlines() if ln.split()[:2] == ["clock", "online"]]
    assert line.split()[-2:] == ["+0.00", "+0.00"]


def test_score_online_without_method_scores_the_default_online_method(trial_files, capsys) -> None:
    """The same default as ``paddysim detect --mode online`` (one home: default_method)."""
    argv = ["score", *map(str, trial_files), "--profile", "synthetic", "--json"]
    assert main([*argv, "--mode", "online"]) == 0
    methods = [m["method"] for m in json.loads(capsys.readouterr().out)["methods"]]
    assert methods == [default_method("online")] == [DEFAULT_ONLINE_METHOD]
    assert main(argv) == 0
    methods = [m["method"] for m in json.loads(capsys.readouterr().out)["methods"]]
    assert methods == [default_method("offline")] == ["paper"]
