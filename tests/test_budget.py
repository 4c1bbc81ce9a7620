"""``paddysim score --budget FILE.toml`` and the range checks of the threshold flags."""

from __future__ import annotations

import json

import pytest
import tomllib

from _trial_files import write_clear_set
from paddysim.cli import main
from paddysim.evaluation.budget import BudgetError, parse_budget
from test_plugin import _module

NAMES = {"methods": ("paper", "cusum"), "modes": ("offline", "online"), "wavelets": ("paul",)}


@pytest.fixture(scope="module")
def trials(tmp_path_factory):
    """Two clear synthetic collisions (40, 50 mm) and a trial without contact."""
    return write_clear_set(tmp_path_factory.mktemp("budget"))


@pytest.fixture(scope="module")
def measured(trials):
    """The synthetic profile's paper-rule scores on the trials (offline)."""
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["score", *trials, "--profile", "synthetic", "--json"])
    assert rc == 0
    return json.loads(buf.getvalue())["methods"][0]


def _score(trials, tmp_path, text: str, *extra: str) -> int:
    budget = tmp_path / "budget.toml"
    budget.write_text(text)
    return main(["score", *trials, "--profile", "synthetic", "--budget", str(budget), *extra])


#: An online plug-in: fires at the first sample at or after 8.5 s, dating the collision at
#: 8.0 s (a hit on both clear collisions: latency 0.5 s at 50 mm, 1.5 s at 40 mm).
LATE = """
class _Det:
    def __init__(self):
        self.done = False

    def push(self, t, accel, gyro, u_m):
        if not self.done and t >= 8.5:
            self.done = True
            return [{"t_collision_s": 8.0}]
        return []

def make():
    return _Det()
"""


@pytest.fixture
def late(tmp_path, monkeypatch) -> str:
    """The LATE plug-in, importable as ``late:make`` (its latencies are real)."""
    _module(tmp_path, monkeypatch, "late", LATE)
    return "late:make"


def test_a_budget_that_holds_exits_0(trials, measured, late, tmp_path, capsys) -> None:
    assert measured["detection_rate"] == 1.0  # the clear collisions are found
    text = f"""
[window]
early_s = 0.25
late_s = 1.0

[paper]
mode = "offline"
min_detection_rate = 1.0
max_false_alarms_per_trial = {measured["false_alarms_per_trial"]}
max_abs_error_p95_s = 0.25

[paper.heights.50]
min_detection_rate = 1.0

["{late}"]
min_detection_rate = 1.0
max_latency_max_s = 1.51
"""
    assert _score(trials, tmp_path, text) == 0
    assert "FAIL" not in capsys.readouterr().out


def test_a_missed_budget_exits_1_and_names_each_metric(
    trials, measured, late, tmp_path, capsys
) -> None:
    text = f"""
[paper]
min_detection_rate = 1.0
max_abs_error_median_s = 0.0

[paper.heights.55]
min_detection_rate = 0.5

["{late}"]
max_latency_median_s = 0.5

["{late}".heights.50]
max_latency_max_s = 0.4
"""
    rc = _score(trials, tmp_path, text, "--json")
    out = json.loads(capsys.readouterr().out)
    assert rc == 1
    missed = {(m["method"], m["height_mm"], m["metric"]) for m in out["misses"]}
    assert (late, None, "latency_median_s") in missed  # median of 0.5 and 1.5 s: 1.0 s
    assert (late, 50.0, "latency_max_s") in missed
    assert ("paper", 55.0, "detection_rate") in missed  # no trial at 55 mm: no data
    assert ("paper", None, "detection_rate") not in missed
    if measured["abs_error_median_s"] > 0.0:
        assert ("paper", None, "abs_error_median_s") in missed
    assert len(out["failures"]) == len(out["misses"])
    rc = _score(trials, tmp_path, text)
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("FAIL: ")]
    assert rc == 1 and len(lines) == len(out["misses"])
    assert any(ln.startswith(f"FAIL: {late} at 50 mm: latency_max_s = ") for ln in lines)


@pytest.mark.parametrize(
    "text",
    ['[paper]\nmode = "offline"\nmax_latency_p95_s = 1.0\n', "[paper]\nmax_latency_max_s = 1.0\n"],
)
def test_a_latency_limit_on_an_offline_rule_is_refused(trials, tmp_path, capsys, text) -> None:
    assert _score(trials, tmp_path, text) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "paper runs offline: it decides once the recording" in err[0], err


def test_offline_scores_have_no_latency_and_say_why(measured) -> None:
    assert measured["mode"] == "offline" and measured["hits"] == 2
    assert measured["latency_median_s"] is None and measured["latency_max_s"] is None
    assert measured["no_latency_reason"].startswith("offline: decided once the recording")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[paper]\nmin_detection_rat = 0.5\n", "unknown key 'min_detection_rat'"),
        ("[papr]\nmin_detection_rate = 0.5\n", "unknown table or key 'papr'"),
        ("[paper]\nmin_detection_rate = 5\n", "min_detection_rate is a fraction in [0, 1]"),
        ("[paper]\nmax_latency_p95_s = -1.0\n", "max_latency_p95_s must be >= 0 s"),
        ('[paper]\nmax_latency_p95_s = "1 s"\n', "max_latency_p95_s must be a number"),
        ('[paper]\nmode = "sometimes"\n', "paper.mode: 'sometimes' is not one of"),
        ("[window]\nearly = 1.0\n[paper]\n", "unknown key 'early'"),
        ("[window]\nlate_s = -1.0\n[paper]\n", "late_s must be a time >= 0 s"),
        ("[paper.heights.tall]\nmin_detection_rate = 0.5\n", "'tall' is not a ridge height"),
        ("[paper.heights.50]\nmode = 'online'\n", "paper.heights.50: unknown key 'mode'"),
        ("[paper\n", "not valid TOML"),
        ("[window]\nearly_s = 0.1\n", "no method table"),
    ],
)
def test_a_bad_budget_exits_2_naming_the_key(trials, tmp_path, capsys, text, message) -> None:
    assert _score(trials, tmp_path, text) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


@pytest.mark.parametrize(
    ("flag", "value", "message"),
    [
        ("--min-detection-rate", "5", "--min-detection-rate is a fraction in [0, 1]"),
        ("--min-detection-rate", "-0.1", "--min-detection-rate is a fraction"),
        ("--max-latency", "-1", "--max-latency must be >= 0 s"),
        ("--max-false-alarm-rate", "1.5", "--max-false-alarm-rate is a fraction"),
        ("--max-latency", "nan", "--max-latency must be finite"),
        ("--early", "-1", "--early and --late must be times >= 0 s"),
    ],
)
def test_threshold_flags_are_range_checked(trials, capsys, flag, value, message) -> None:
    assert main(["score", *trials, "--profile", "synthetic", flag, value]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_window_flags_and_budget_window_conflict(trials, tmp_path, capsys) -> None:
    text = "[window]\nearly_s = 0.5\n[paper]\nmin_detection_rate = 0.0\n"
    assert _score(trials, tmp_path, text, "--early", "0.1") == 2
    assert "[window]" in capsys.readouterr().err


def test_budget_selects_methods_and_modes() -> None:
    b = parse_budget(
        {
            "paper": {"mode": "offline", "min_detection_rate": 0.0},
            "cusum": {"mode": "online", "heights": {"60": {"min_detection_rate": 0.0}}},
        },
        source="b.toml",
        **NAMES,
    )
    assert [(m.method, m.mode) for m in b.methods] == [("paper", "offline"), ("cusum", "online")]
    assert b.window is None and list(b.methods[1].heights) == [60.0]
    with pytest.raises(BudgetError, match="must be a table"):
        parse_budget({"paper": 1.0}, source="b.toml", **NAMES)


@pytest.mark.parametrize(
    "keys", [("50", '"50.0"'), ('"50"', '"50.00"'), ("40", '"4e1"')], ids=["50/50.0", "00", "4e1"]
)
def test_one_height_given_twice_is_refused_naming_both(keys) -> None:
    text = f"[paper.heights.{keys[0]}]\nmin_detection_rate = 0.5\n"
    text += f"[paper.heights.{keys[1]}]\nmin_detection_rate = 0.9\n"
    with pytest.raises(BudgetError, match=r"the same height as paper\.heights\.") as info:
        parse_budget(tomllib.loads(text), source="b.toml", **NAMES)
    assert "give each height one table" in str(info.value)


def test_a_budget_with_a_height_twice_exits_2(trials, tmp_path, capsys) -> None:
    text = '[paper.heights.50]\nmin_detection_rate = 0.5\n[paper.heights."50.0"]\n'
    text += "min_detection_rate = 0.9\n"
    budget = tmp_path / "b.toml"
    budget.write_text(text)
    assert main(["score", *trials, "--profile", "synthetic", "--budget", str(budget)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the same height" in err[0], err
    assert budget.read_text() == text
