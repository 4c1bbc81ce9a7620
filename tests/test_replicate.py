"""``paddysim replicate`` on a tiny configuration (one trial per height; issue 10 item 7)."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from detector.decision import DecisionParams
from detector.profiles import load_profile
from paddysim.cli import main
from paddysim.evaluation.runs import RunSpec
from paddysim.replicate.report import TABLE3_MAJORITY
from paddysim.replicate.run import (
    EVENTS,
    FIG4,
    FIG5,
    FIG6,
    REPORT,
    STRANDING,
    SWEEP_DIR,
    ReplicateParams,
    accel_peak_at,
    beta_change_at,
    default_runs,
    measure_table3,
    paper_decision,
    paper_spec,
    run_replicate,
)
from paddysim.sweep.run import run_sweep

pytestmark = pytest.mark.sim  # every test here steps MuJoCo or uses a fixture that does

FIG7 = ("fig7_case1_0mm.png", "fig7_case2_50mm.png", "fig7_case3_60mm.png")


@pytest.fixture(scope="module")
def replicated(tmp_path_factory):
    out = tmp_path_factory.mktemp("replicate") / "run"
    runs = [
        RunSpec(method="paper", mode="offline", name="paper (offline)"),
        RunSpec(method="cusum", mode="online", name="cusum"),
    ]
    result = run_replicate(
        out, trials=1, seed=40050, workers=2, profile=load_profile("paddysim"), runs=runs,
        progress=False,
    )  # fmt: skip
    return out, result


def test_every_listed_figure_is_written(replicated) -> None:
    out, result = replicated
    drawn = {f.file for f in result.fig7}
    for name in (FIG4, FIG5, FIG6, STRANDING, *drawn):
        path = out / name
        assert path.is_file() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert drawn == set(FIG7)  # every case is drawn (a stated fallback where needed)
    for f in result.fig7:
        assert not f.note or f.note.startswith("fallback: ")
    assert len(result.sweep.rows) == 6  # one trial at each of the paper's six heights


def test_report_links_only_existing_files(replicated) -> None:
    out, _ = replicated
    text = (out / REPORT).read_text()
    links = re.findall(r"\]\(([^)]+)\)", text)
    assert {FIG4, FIG5, FIG6, STRANDING, "scores.json"} <= set(links)
    for link in links:
        assert not Path(link).is_absolute() and (out / link).is_file(), link
    for section in ("## Stranding", "## Table 3", "## Detection", "## Fig. 7", "## Estimated"):
        assert section in text
    assert "| 50 | " in text and "3/5" in text  # the paper's 50 mm row beside ours


def test_tables_in_the_json(replicated) -> None:
    out, result = replicated
    doc = json.loads((out / "scores.json").read_text())
    assert [m["method"] for m in doc["methods"]] == ["paper (offline)", "cusum"]
    assert [e["event"] for e in doc["table3"]] == list(EVENTS)
    starts = next(e for e in doc["table3"] if e["event"] == "motor start")
    assert starts["trials"] == 6  # every trial has a motor start
    contact = sum(r.summary.t_contact_s is not None for r in result.sweep.rows)
    collision = next(e for e in doc["table3"] if e["event"] == "collision")
    assert collision["trials"] == contact
    assert doc["paper_table3"]["collision"] == [True, True]


def test_the_detection_table_has_the_clock_and_each_margin_over_it(replicated) -> None:
    out, result = replicated
    assert "clock" in [r.key for r in default_runs("paul")]  # the clock's own row
    text = (out / REPORT).read_text()
    assert "| detection rate vs clock | FA/trial vs clock |" in text
    for s in result.scores.methods:  # margins exist for every row (the clock's reference)
        assert s.false_alarms_per_trial_over_clock is not None


def test_table3_is_counted_from_the_data(replicated) -> None:
    """The literal Table 3 counts of scores.json are recounted from each trial's series of
    the paper's own filter (method ``paper``); a deaf threshold counts no peak; each cell
    that disagrees with the paper has one measured reason in the report."""
    out, result = replicated
    decision = paper_decision(load_profile("paddysim"), "paul")
    assert result.cases and all(c.result.method == "paper" for c in result.cases)
    window = ReplicateParams().peak_window_s
    n = peaks = changes = 0
    for c in result.cases:
        t_c, s = c.row.summary.t_contact_s, c.result.series
        if t_c is None:
            continue
        changed = beta_change_at(s["t"], s["beta_band_power"], t_c, decision)
        if changed is None:
            continue
        n += 1
        changes += int(changed)
        peaks += int(
            accel_peak_at(s["t"], s["accel_band_power"], t_c, window, decision.accel_peak_db)
        )
    doc = json.loads((out / "scores.json").read_text())
    collision = next(e for e in doc["table3"] if e["event"] == "collision")
    assert (collision["trials"], collision["accel_peaks"], collision["beta_changes"]) == (
        n, peaks, changes)  # fmt: skip
    assert n > 0 and collision["paper"] == [True, True]
    measured = [peaks / n >= TABLE3_MAJORITY, changes / n >= TABLE3_MAJORITY]
    assert collision["measured"] == measured
    assert collision["agrees"] == [m is True for m in measured]
    deaf = replace(decision, accel_peak_db=100.0)
    assert all(e.accel_peaks == 0 for e in measure_table3(result.cases, deaf, ReplicateParams()))
    disagreeing = sum(not a for e in doc["table3"] if e["agrees"] for a in e["agrees"])
    text = (out / REPORT).read_text()
    reasons = re.findall(r"^\* (?:motor start|collision|motor stop), (?:a_x|beta): ", text, re.M)
    assert len(reasons) == disagreeing
    cells = 2 * sum(e["measured"] is not None for e in doc["table3"])
    assert f"{cells - disagreeing} of {cells} cells agree with the paper" in text


def test_the_sweep_is_the_resumable_paper_sweep(replicated) -> None:
    out, _ = replicated
    again = run_sweep(paper_spec(1, 40050), out / SWEEP_DIR, workers=1, progress=False)
    assert (again.ran, again.skipped) == (0, 6)


def test_event_response_measures() -> None:
    t = np.arange(0.0, 18.0, 0.05)
    accel_db = -30.0 + 25.0 * np.exp(-0.5 * ((t - 7.0) / 0.5) ** 2)  # a -5 dB peak at 7 s
    assert accel_peak_at(t, accel_db, 5.0, (-1.0, 3.0), -12.0)
    assert not accel_peak_at(t, accel_db, 3.0, (-1.0, 3.0), -12.0)  # 4 s later: outside
    assert not accel_peak_at(t, accel_db, 5.0, (-1.0, 3.0), 0.0)  # too low
    d = DecisionParams()
    beta_db = np.where(t < 8.0, -5.0, -5.0 - 2.0 * d.beta_drop_db)
    assert beta_change_at(t, beta_db, 8.0, d) is True
    assert beta_change_at(t, beta_db, 4.0, d) is False
    assert beta_change_at(t, beta_db, 0.5, d) is None  # no window before the event
    assert ReplicateParams().wavelet == "paul"


def test_bad_out_is_a_usage_error(tmp_path, capsys) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["replicate", "--out", str(f)]) == 2
    assert "is a file" in capsys.readouterr().err
