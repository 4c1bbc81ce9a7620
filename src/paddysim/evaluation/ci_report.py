"""What CI systems read from ``paddysim score``: a JUnit XML report and a Markdown summary.

JUnit XML (``--junit-xml``; GitHub, GitLab and Jenkins show it as a test report): one
test suite ``paddysim score`` with one test case per scored method (``scored``), per
budgeted limit of each method (overall and per height), per budgeted metric compared
with a ``--baseline``, and one for trials that could not be scored under ``--strict``
or ``--budget``.  Each miss is a ``<failure>`` whose message states the measured value
and the limit, so the report's failures are exactly the run's ``FAIL:`` lines and it
has failures exactly when ``score`` exits 1.

Markdown (``--summary-md``; a CI step summary or a pull-request comment): the score
table with 95 % Wilson intervals of the detection rate and of the fraction of trials
with a false alarm, every budget line (pass or miss), and the baseline comparison.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from typing import Any

from detector.stats import wilson_interval
from paddysim.evaluation.baseline import Change
from paddysim.evaluation.limits import Check
from paddysim.evaluation.metrics import MethodScore

SUITE = "paddysim score"


def _check_case(c: Check) -> tuple[str, str]:
    where = f"budget.{c.method}" + ("" if c.height_mm is None else f".{c.height_mm:g}mm")
    op = ">=" if c.sense == "min" else "<="
    return where, f"{c.limit}: {c.metric} {op} {c.threshold:g}"


def junit_xml(
    methods: Sequence[MethodScore],
    checks: Sequence[Check],
    changes: Sequence[Change] = (),
    other_failures: Sequence[str] = (),
) -> str:
    """The JUnit XML text of a score run (see the module docstring)."""
    cases: list[ET.Element] = []

    def case(classname: str, name: str, failure: str | None, out: str = "") -> None:
        el = ET.Element("testcase", classname=classname, name=name, time="0")
        if failure is not None:
            fail = ET.SubElement(el, "failure", message=failure, type="AssertionError")
            fail.text = failure
        if out:
            ET.SubElement(el, "system-out").text = out
        cases.append(el)

    for s in methods:
        row = (
            f"{s.n_trials} trials, {s.contact_trials} with contact: detection rate "
            f"{_num(s.detection_rate)}, false alarms per trial {_num(s.false_alarms_per_trial)}"
        )
        case(f"score.{s.method}", f"scored ({s.mode})", None, row)
    for c in checks:
        classname, name = _check_case(c)
        case(classname, name, None if c.passed else c.miss().line())
    for ch in changes:
        if not ch.budgeted:
            continue
        height = "" if ch.height_mm is None else f".{ch.height_mm:g}mm"
        name = f"{ch.metric} not worse than the baseline (tolerance {ch.tolerance:g})"
        failure = f"baseline: {ch.line()}" if ch.regressed else None
        case(f"baseline.{ch.method}{height}", name, failure)
    for line in other_failures:
        case("score.trials", "every trial scored", line)
    failures = sum(1 for el in cases if el.find("failure") is not None)
    attrs = {"name": SUITE, "tests": str(len(cases)), "failures": str(failures)}
    root = ET.Element("testsuites", **attrs)
    suite = ET.SubElement(root, "testsuite", errors="0", skipped="0", time="0", **attrs)
    suite.extend(cases)
    ET.indent(root)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _num(x: float | None, digits: int = 2) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def _rate_with_ci(k: int, n: int) -> str:
    if n == 0:
        return "-"
    lo, hi = wilson_interval(k, n)
    return f"{k / n:.2f} [{lo:.2f}, {hi:.2f}] ({k}/{n})"


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|")


def summary_markdown(
    methods: Sequence[MethodScore],
    checks: Sequence[Check],
    *,
    n_given: int,
    window: tuple[float, float],
    changes: Sequence[Change] = (),
    failures: Sequence[str] = (),
    budget_name: str | None = None,
    baseline_name: str | None = None,
) -> str:
    """The Markdown summary of a score run (see the module docstring)."""
    first = methods[0]
    verdict = "FAILED" if failures else "passed"
    lines = [
        f"## paddysim score: {verdict}",
        "",
        f"Scored {first.n_trials} of {n_given} trials ({first.contact_trials} with contact); "
        f"hit window [-{window[0]:g}, +{window[1]:g}] s around contact; 95 % Wilson intervals.",
        "",
        "| method | mode | detection rate | trials with a false alarm | FA/trial | FA/min "
        "| abs. error median (s) | latency median (s) | latency p95 (s) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for s in methods:
        hits = round((s.detection_rate or 0.0) * s.contact_trials)
        lines.append(
            f"| {_md_cell(s.method)} | {s.mode} | {_rate_with_ci(hits, s.contact_trials)} "
            f"| {_rate_with_ci(s.false_alarm_trials, s.n_trials)} "
            f"| {_num(s.false_alarms_per_trial)} | {_num(s.false_alarms_per_min)} "
            f"| {_num(s.abs_error_median_s)} | {_num(s.latency_median_s)} "
            f"| {_num(s.latency_p95_s)} |"
        )
    if checks:
        title = f"### Budget ({budget_name})" if budget_name else "### Limits"
        lines += ["", title, ""]
        for c in checks:
            mark = "pass" if c.passed else "**FAIL**"
            where = c.method if c.height_mm is None else f"{c.method} at {c.height_mm:g} mm"
            op = ">=" if c.sense == "min" else "<="
            measured = "no data" if c.measured is None else f"{c.measured:.3g}"
            lines.append(
                f"- {mark}: {_md_cell(where)}: {c.metric} = {measured} "
                f"(limit {c.limit}, {op} {c.threshold:g})"
            )
    if baseline_name is not None:
        lines += [
            "",
            f"### Against the baseline ({baseline_name})",
            "",
            "| method | metric | baseline | now | change | budgeted | verdict |",
            "|---|---|---|---|---|---|---|",
        ]
        for ch in changes:
            verdict_cell = "**worse**" if ch.regressed else "ok"
            change = "-" if ch.delta is None else f"{ch.delta:+.3g}"
            lines.append(
                f"| {_md_cell(ch.where)} | {ch.metric} | {_num(ch.before, 3)} "
                f"| {_num(ch.after, 3)} | {change} | {'yes' if ch.budgeted else 'no'} "
                f"| {verdict_cell} |"
            )
    if failures:
        lines += ["", "### Failures", ""]
        lines += [f"- {_md_cell(line)}" for line in failures]
    return "\n".join(lines) + "\n"


def write_text(path: Any, text: str) -> None:
    """Write ``text`` to ``path`` atomically (temp file + rename)."""
    from detector.fileio import atomic_path

    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
