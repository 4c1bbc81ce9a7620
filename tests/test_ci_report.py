"""What CI systems read from ``paddysim score`` (issue 27 item 5): JUnit XML, the Markdown
summary, ``--baseline``, and the budget's ``[tolerance]`` table."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import pytest

from _trial_files import write_clear_set
from paddysim.cli import main
from paddysim.evaluation.budget import BudgetError, parse_budget

NAMES = {"methods": ("paper",), "modes": ("offline", "online"), "wavelets": ("paul",)}


@pytest.fixture(scope="module")
def trials(tmp_path_factory):
    """Two clear synthetic collisions (40, 50 mm) and a trial without contact."""
    return write_clear_set(tmp_path_factory.mktemp("ci_report"))


def _score(capsys, trials, *extra: str) -> tuple[int, dict]:
    rc = main(["score", *trials, "--profile", "synthetic", "--json", *extra])
    return rc, json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def measured(trials):
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["score", *trials, "--profile", "synthetic", "--json"]) == 0
    return json.loads(buf.getvalue())


#: The budget the baseline tests start from (their first run scores with it).
LIMITS = "[paper]\nmin_detection_rate = 0.5\nmax_abs_error_median_s = 5\n"


@pytest.fixture(scope="module")
def budgeted_run(trials, tmp_path_factory):
    """``score --json --budget`` (LIMITS) on the trials: (exit code, output), run once for
    the tests whose first step it is."""
    import contextlib
    import io

    budget = tmp_path_factory.mktemp("budgeted") / "budget.toml"
    budget.write_text(LIMITS)
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["score", *trials, "--profile", "synthetic", "--json", "--budget", str(budget)])
    return rc, buf.getvalue()


@pytest.fixture
def budgeted(budgeted_run) -> tuple[int, dict]:
    """:func:`budgeted_run` with the output parsed afresh for each test."""
    rc, out = budgeted_run
    return rc, json.loads(out)


def _budget(tmp_path, text: str):
    path = tmp_path / "budget.toml"
    path.write_text(text)
    return str(path)


def _cases(xml_path):
    root = ET.parse(xml_path).getroot()
    suite = root.find("testsuite")
    return root, suite, suite.findall("testcase")


def test_junit_failures_are_the_budget_misses_and_agree_with_the_exit_code(
    trials, measured, tmp_path, capsys
) -> None:
    paper = measured["methods"][0]
    assert paper["abs_error_median_s"] > 0.0  # so the limit below is missed
    budget = _budget(
        tmp_path,
        "[paper]\nmin_detection_rate = 0.5\nmax_abs_error_median_s = 0.0\n"
        "[paper.heights.50]\nmax_false_alarms_per_trial = 1.0\n",
    )
    xml = tmp_path / "score.xml"
    rc, out = _score(capsys, trials, "--budget", budget, "--junit-xml", str(xml))
    assert rc == 1
    root, suite, cases = _cases(xml)
    # one case for the method, one per budgeted limit (overall and per height)
    assert len(cases) == 1 + 3
    assert root.get("tests") == suite.get("tests") == "4"
    failed = [c for c in cases if c.find("failure") is not None]
    assert len(failed) == int(suite.get("failures")) == len(out["failures"]) == 1
    message = failed[0].find("failure").get("message")
    assert message == out["failures"][0]
    assert "abs_error_median_s" in message and f"{paper['abs_error_median_s']:.3g}" in message
    assert "<= 0" in message
    names = {(c.get("classname"), c.get("name").split(":")[0]) for c in cases}
    assert ("budget.paper.50mm", "max_false_alarms_per_trial") in names


def test_junit_of_a_passing_run_has_no_failure(trials, tmp_path, capsys) -> None:
    budget = _budget(tmp_path, "[paper]\nmin_detection_rate = 0.5\n")
    xml = tmp_path / "ok.xml"
    rc, out = _score(capsys, trials, "--budget", budget, "--junit-xml", str(xml))
    _root, suite, cases = _cases(xml)
    assert rc == 0 and out["failures"] == []
    assert suite.get("failures") == "0" and len(cases) == 2
    assert all(c.find("failure") is None for c in cases)


def test_threshold_flags_are_junit_cases_too(trials, tmp_path, capsys) -> None:
    xml = tmp_path / "flags.xml"
    rc, out = _score(capsys, trials, "--min-detection-rate", "1.0", "--junit-xml", str(xml))
    _root, suite, cases = _cases(xml)
    assert len(cases) == 2
    assert (rc == 1) == (suite.get("failures") == "1") == bool(out["failures"])


def test_summary_markdown_has_the_table_intervals_and_budget_lines(
    trials, measured, tmp_path, capsys
) -> None:
    budget = _budget(tmp_path, "[paper]\nmin_detection_rate = 0.5\nmax_abs_error_median_s = 0.0\n")
    md = tmp_path / "summary.md"
    rc, _out = _score(capsys, trials, "--budget", budget, "--summary-md", str(md))
    text = md.read_text()
    assert rc == 1 and text.startswith("## paddysim score: FAILED")
    paper = measured["methods"][0]
    hits = round(paper["detection_rate"] * paper["contact_trials"])
    row = next(line for line in text.splitlines() if line.startswith("| paper |"))
    assert f"({hits}/{paper['contact_trials']})" in row and "[" in row
    assert "- pass: paper: detection_rate" in text
    assert "- **FAIL**: paper: abs_error_median_s" in text


def test_baseline_of_the_same_run_exits_0(trials, budgeted, tmp_path, capsys) -> None:
    budget = _budget(tmp_path, LIMITS)
    rc, first = budgeted
    base = tmp_path / "base.json"
    base.write_text(json.dumps(first))
    rc2, again = _score(capsys, trials, "--budget", budget, "--baseline", str(base))
    assert rc == rc2 == 0
    changes = again["baseline"]["changes"]
    assert again["baseline"]["regressions"] == 0 and changes
    assert all(c["change"] in (0.0, None) for c in changes)
    assert {c["metric"] for c in changes if c["budgeted"]} == {
        "detection_rate",
        "abs_error_median_s",
    }


def _better(first: dict, metric: str, delta: float) -> dict:
    better = json.loads(json.dumps(first))
    better["methods"][0][metric] += delta
    better["provenance"] = {"extra": "keys are ignored"}
    better["methods"][0]["detection_rate_ci"] = [0.1, 0.9]
    return better


def test_a_better_baseline_exits_1_naming_the_metric(trials, budgeted, tmp_path, capsys) -> None:
    budget = _budget(tmp_path, LIMITS)
    rc, first = budgeted
    assert rc == 0
    base = tmp_path / "better.json"
    base.write_text(json.dumps(_better(first, "abs_error_median_s", -0.05)))
    xml = tmp_path / "b.xml"
    argv = ["--budget", budget, "--baseline", str(base), "--junit-xml", str(xml)]
    rc, out = _score(capsys, trials, *argv)
    assert rc == 1 and len(out["failures"]) == 1
    assert out["failures"][0].startswith("baseline: paper: abs_error_median_s")
    _root, suite, cases = _cases(xml)
    assert suite.get("failures") == "1" and len(cases) == 1 + 2 + 2  # scored, limits, baseline
    # the text output names it too
    assert main(["score", *trials, "--profile", "synthetic", *argv[:4]]) == 1
    text = capsys.readouterr().out
    assert "FAIL: baseline: paper: abs_error_median_s" in text


def test_the_budget_tolerance_allows_a_small_worsening(trials, budgeted, tmp_path, capsys) -> None:
    limits = LIMITS
    _rc, first = budgeted
    base = tmp_path / "better.json"
    base.write_text(json.dumps(_better(first, "abs_error_median_s", -0.05)))
    tolerant = _budget(tmp_path, limits + "[tolerance]\nabs_error_median_s = 0.06\n")
    rc, out = _score(capsys, trials, "--budget", tolerant, "--baseline", str(base))
    assert rc == 0 and out["baseline"]["regressions"] == 0
    strict = _budget(tmp_path, limits + "[tolerance]\nabs_error_median_s = 0.04\n")
    rc, out = _score(capsys, trials, "--budget", strict, "--baseline", str(base))
    assert rc == 1 and out["baseline"]["regressions"] == 1


def test_an_unbudgeted_metric_may_get_worse(trials, tmp_path, capsys) -> None:
    rc, first = _score(capsys, trials, "--min-detection-rate", "0.5")
    base = tmp_path / "better.json"
    base.write_text(json.dumps(_better(first, "abs_error_median_s", -0.05)))
    rc, out = _score(capsys, trials, "--min-detection-rate", "0.5", "--baseline", str(base))
    assert rc == 0
    worse = [c for c in out["baseline"]["changes"] if c["metric"] == "abs_error_median_s"]
    assert worse[0]["change"] == pytest.approx(0.05) and not worse[0]["budgeted"]


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("not json", "not a JSON file"),
        ('{"x": 1}', "no 'methods' list"),
        ('{"methods": [{"nomethod": 1}]}', "methods[0] has no 'method'"),
    ],
)
def test_a_bad_baseline_exits_2_in_one_line(trials, tmp_path, capsys, content, message) -> None:
    base = tmp_path / "bad.json"
    base.write_text(content)
    assert main(["score", *trials, "--profile", "synthetic", "--baseline", str(base)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and "bad.json" in err[0]


def test_report_outputs_need_their_suffix(trials, tmp_path, capsys) -> None:
    assert main(["score", *trials, "--junit-xml", str(tmp_path / "r.txt")]) == 2
    assert "--junit-xml" in capsys.readouterr().err
    assert main(["score", *trials, "--summary-md", str(tmp_path / "r.txt")]) == 2
    assert "--summary-md" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[paper]\nmin_detection_rate = 0.5\n[tolerance]\nnope = 1\n", "unknown metric 'nope'"),
        ("[paper]\nmin_detection_rate = 0.5\n[tolerance]\ndetection_rate = -1\n", ">= 0"),
        ("[paper]\nmin_detection_rate = 0.5\ntolerance = 3\n", "unknown key"),
    ],
)
def test_bad_tolerance_tables(text, message) -> None:
    from paddysim.evaluation.budget import tomllib

    with pytest.raises(BudgetError, match=message):
        parse_budget(tomllib.loads(text), source="b.toml", **NAMES)
