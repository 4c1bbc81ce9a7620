"""Tables a reader can trust (issue 28): every rate with its counts and 95 % Wilson
interval in text, JSON and CSV; offline rules show no latency and say why once; a
per-height text table; a reason for every empty cell; one flag per budget limit of the
same name and statistic; help for every option; the same --workers default everywhere."""

from __future__ import annotations

import argparse
import csv
import json

import pytest

from _trial_files import write_clear_set
from detector.stats import wilson_interval
from paddysim.cli import build_parser, main
from paddysim.evaluation.limits import BUDGET_LIMITS
from paddysim.evaluation.metrics import METRICS

SCORE = ["--profile", "synthetic", "--method", "paper,accel-threshold"]


@pytest.fixture(scope="module")
def trials(tmp_path_factory):
    return write_clear_set(tmp_path_factory.mktemp("tables"))


@pytest.fixture(scope="module")
def doc(trials):
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["score", *trials, *SCORE, "--json"]) == 0
    return json.loads(buf.getvalue())


def test_json_rates_carry_counts_and_wilson_intervals(doc) -> None:
    for m in doc["methods"]:
        assert set(METRICS) <= set(m)  # no key renamed or dropped
        assert m["detection_rate"] == m["hits"] / m["contact_trials"]
        assert m["detection_rate_ci"] == list(wilson_interval(m["hits"], m["contact_trials"]))
        fa = m["false_alarm_trials"]
        assert m["false_alarm_trial_fraction"] == fa / m["n_trials"]
        assert m["false_alarm_trial_fraction_ci"] == list(wilson_interval(fa, m["n_trials"]))
        for h, sub in m["heights"].items():
            assert set(METRICS) <= set(sub)
            if sub["contact_trials"]:
                expected = list(wilson_interval(sub["hits"], sub["contact_trials"]))
                assert sub["detection_rate_ci"] == expected, h
            else:
                assert sub["detection_rate_ci"] is None and sub["detection_rate"] is None


def test_offline_rule_has_no_latency_a_causal_method_has(doc) -> None:
    paper, threshold = doc["methods"]
    assert paper["hits"] == 2 and paper["latency_median_s"] is None
    assert paper["no_latency_reason"].startswith("offline: decided once the recording")
    assert threshold["hits"] >= 1 and threshold["latency_median_s"] is not None
    assert threshold["no_latency_reason"] is None


def test_text_shows_intervals_per_height_table_and_reasons(trials, doc, capsys) -> None:
    assert main(["score", *trials, *SCORE]) == 0
    out = capsys.readouterr().out
    paper = doc["methods"][0]
    lo, hi = paper["detection_rate_ci"]
    row = next(ln for ln in out.splitlines() if ln.split()[:2] == ["paper", "offline"])
    assert f"1.00 2/2 [{lo:.2f},{hi:.2f}]" in row
    assert out.count("decided once the recording has ended") == 2  # overall, per height
    assert "per ridge height:" in out
    heights = [ln.split()[:2] for ln in out.split("per ridge height:")[1].splitlines()[2:8]]
    assert ["paper", "40"] in heights and ["accel-threshold", "50"] in heights
    assert "0 mm: det.rate, |err|, lat.: no trial with contact" in out


def test_summary_csv_has_the_rates_counts_and_intervals(trials, doc, tmp_path, capsys) -> None:
    out = tmp_path / "summary.csv"
    assert main(["score", *trials, *SCORE, "--summary-csv", str(out)]) == 0
    with out.open() as f:
        rows = list(csv.DictReader(f))
    paper_all = next(r for r in rows if r["method"] == "paper" and r["height_mm"] == "all")
    expected = doc["methods"][0]
    assert int(paper_all["hits"]) == expected["hits"]
    assert float(paper_all["detection_rate_ci_low"]) == expected["detection_rate_ci"][0]
    assert paper_all["latency_median_s"] == "" and "offline" in paper_all["empty_because"]
    assert {r["height_mm"] for r in rows if r["method"] == "paper"} == {"all", "0", "40", "50"}


@pytest.mark.parametrize("name", [n for n in BUDGET_LIMITS if n != "min_detection_rate"])
def test_each_budget_limit_has_a_flag_of_the_same_name_and_statistic(
    trials, tmp_path, capsys, name
) -> None:
    flag = "--" + name.replace("_", "-")
    method = "clock" if "false_alarms" in name else "accel-threshold"  # > 0: a limit 0 misses
    argv = ["score", *trials, "--profile", "synthetic", "--method", method, "--json"]
    assert main([*argv, flag, "0"]) == 1
    by_flag = json.loads(capsys.readouterr().out)["misses"]
    budget = tmp_path / "b.toml"
    budget.write_text(f'["{method}"]\n{name} = 0\n')
    main([*argv, "--budget", str(budget)])
    by_budget = json.loads(capsys.readouterr().out)["misses"]
    assert [m["limit"] for m in by_flag] == [name] and by_flag == by_budget


def test_a_latency_flag_on_the_offline_rule_is_refused(trials, capsys) -> None:
    assert main(["score", *trials, "--profile", "synthetic", "--max-latency-p95-s", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "paper runs offline" in err[0], err


def _subparsers():
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


def test_every_option_has_help_text() -> None:
    missing = [
        f"{name} {a.option_strings or a.dest}"
        for name, sub in _subparsers().items()
        for a in sub._actions
        if not a.help
    ]
    assert missing == []


def test_workers_defaults_agree(capsys) -> None:
    for name in ("sweep", "score", "replicate"):
        action = next(a for a in _subparsers()[name]._actions if a.dest == "workers")
        assert action.default is None and "default: CPU count" in action.help, name
