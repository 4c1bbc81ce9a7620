"""Scoring on hand-made ground truth and detections: exact numbers (issue 10 items 1, 4)."""

from __future__ import annotations

import numpy as np
import pytest

from detector.decision import Detection
from paddysim.evaluation.limits import Limits, check_limit_value, check_limits
from paddysim.evaluation.metrics import (
    METRICS,
    ScoringParams,
    aggregate,
    match_detections,
    score_trial,
)
from paddysim.evaluation.runs import drive_time_s

W = ScoringParams()  # the default window, [-0.25, +1.0] s


def _d(tc: float, td: float) -> Detection:
    return Detection(t_collision_s=tc, t_decision_s=td, strength=1.0)


def test_default_window_is_minus_quarter_to_plus_one_second() -> None:
    assert (W.early_tolerance_s, W.late_tolerance_s) == (0.25, 1.0)
    assert match_detections([_d(4.75, 5.0)], 5.0, W)[0] is not None  # edge: hit
    assert match_detections([_d(4.74, 5.0)], 5.0, W) == (None, 1)  # early alarm: false
    assert match_detections([_d(6.0, 6.5)], 5.0, W)[0] is not None  # edge: hit
    assert match_detections([_d(6.01, 6.5)], 5.0, W) == (None, 1)  # late: false


def test_every_detection_but_the_hit_is_a_false_alarm() -> None:
    # two inside the window: the closer one hits, the other counts as a false alarm
    hit, false = match_detections([_d(5.2, 6.0), _d(5.9, 7.0), _d(12.0, 13.0)], 5.0, W)
    assert hit is not None and hit.t_collision_s == 5.2 and false == 2


def _scores() -> list:
    motor = 12.0  # s of motor-on time per trial
    return [
        score_trial("a", 50, 5.0, [_d(5.5, 5.9)], W, drive_s=motor),  # err .5 lat .9
        score_trial("b", 50, 5.0, [_d(4.9, 5.3), _d(10.0, 11)], W, drive_s=motor),  # 1 FA
        score_trial("c", 50, 5.0, [_d(3.0, 4.0)], W, drive_s=motor),  # early alarm: miss+FA
        score_trial("d", 60, 6.0, [_d(6.2, 8.0)], W, drive_s=motor),  # err .2 lat 2.0
        score_trial("e", 60, 6.0, [], W, drive_s=motor),  # miss
        score_trial("f", 0, None, [_d(3.0, 4.0), _d(9.0, 9.5)], W, drive_s=motor),  # 2 FA
    ]


def test_aggregate_gives_the_expected_numbers_overall() -> None:
    agg = aggregate("m", "paul", "online", _scores())
    assert agg.n_trials == 6 and agg.contact_trials == 5
    assert agg.detection_rate == pytest.approx(3 / 5)
    assert agg.false_alarms == 4 and agg.false_alarm_trials == 3
    assert agg.false_alarms_per_trial == pytest.approx(4 / 6)
    assert agg.motor_on_min == pytest.approx(6 * 12.0 / 60.0)
    assert agg.false_alarms_per_min == pytest.approx(4 / 1.2)
    abs_err = np.array([0.5, 0.1, 0.2])
    lat = np.array([0.9, 0.3, 2.0])
    assert agg.abs_error_median_s == pytest.approx(0.2)
    assert agg.abs_error_p95_s == pytest.approx(np.percentile(abs_err, 95))
    assert agg.abs_error_p95_s == pytest.approx(0.2 + 0.9 * 0.3)  # linear interpolation
    assert agg.timing_error_median_s == pytest.approx(0.2)  # signed: 0.5, -0.1, 0.2
    assert agg.latency_median_s == pytest.approx(0.9)
    assert agg.latency_p95_s == pytest.approx(0.9 + 0.9 * 1.1)
    assert agg.latency_max_s == pytest.approx(2.0)
    assert lat.max() == agg.latency_max_s


def test_aggregate_per_height() -> None:
    agg = aggregate("m", "paul", "online", _scores())
    assert sorted(agg.heights) == [0.0, 50.0, 60.0]
    h50, h60, h0 = agg.heights[50.0], agg.heights[60.0], agg.heights[0.0]
    assert h50.detection_rate == pytest.approx(2 / 3) and h50.false_alarms == 2
    assert h50.latency_max_s == pytest.approx(0.9)
    assert h60.detection_rate == pytest.approx(0.5) and h60.latency_median_s == pytest.approx(2.0)
    assert h0.detection_rate is None and h0.latency_median_s is None
    assert h0.false_alarms_per_trial == pytest.approx(2.0)
    assert h0.false_alarms_per_min == pytest.approx(2 / 0.2)


def test_json_entry_has_every_metric_overall_and_per_height() -> None:
    d = aggregate("m", "paul", "online", _scores()).to_dict()
    wanted = {
        "detection_rate",
        "false_alarms_per_trial",
        "false_alarms_per_min",
        "abs_error_median_s",
        "abs_error_p95_s",
        "latency_median_s",
        "latency_p95_s",
        "latency_max_s",
        "n_trials",
    }
    assert wanted <= set(d) and wanted <= set(METRICS)
    assert set(d["heights"]) == {"0", "50", "60"}
    for entry in d["heights"].values():
        assert wanted <= set(entry)
    assert d["heights"]["0"]["latency_p95_s"] is None  # n/a: null


def test_empty_and_unknown_motor_time() -> None:
    agg = aggregate("m", "paul", "offline", [])
    assert agg.n_trials == 0 and agg.detection_rate is None
    assert agg.false_alarms_per_trial is None and agg.false_alarms_per_min is None
    s = score_trial("x", 0, None, [_d(1.0, 2.0)], W)  # motor time unknown
    assert aggregate("m", "paul", "offline", [s]).false_alarms_per_min is None
    assert drive_time_s(np.array([0, 1, 1, 1, 0.0]), 0.05) == pytest.approx(0.15)


def test_limits_range_checks() -> None:
    with pytest.raises(ValueError, match=r"min_detection_rate is a fraction in \[0, 1\]"):
        check_limit_value("min_detection_rate", 5)
    with pytest.raises(ValueError, match="max_latency_p95_s must be >= 0 s"):
        check_limit_value("max_latency_p95_s", -1.0)
    with pytest.raises(ValueError, match="must be a number"):
        check_limit_value("max_latency_p95_s", "1")
    with pytest.raises(ValueError, match="must be a number"):
        check_limit_value("max_latency_p95_s", True)
    with pytest.raises(ValueError, match="fraction"):
        Limits(max_false_alarm_trial_fraction=1.5)


def test_check_limits_names_each_missed_metric() -> None:
    agg = aggregate("m", "paul", "online", _scores())
    holds = Limits(min_detection_rate=0.6, max_latency_max_s=2.0, max_false_alarms_per_trial=0.7)
    assert check_limits(agg, holds) == []
    missed = Limits(min_detection_rate=0.61, max_latency_p95_s=1.0, max_abs_error_median_s=0.5)
    lines = [m.line() for m in check_limits(agg, missed)]
    assert len(lines) == 2
    assert lines[0].startswith("m: detection_rate = 0.6, limit min_detection_rate")
    assert "latency_p95_s = 1.89" in lines[1] and "<= 1" in lines[1]
    # a limit without data is a miss
    miss = check_limits(agg.heights[0.0], Limits(max_latency_median_s=1.0), height_mm=0.0)
    assert len(miss) == 1 and "at 0 mm" in miss[0].line() and "no data" in miss[0].line()
