"""The calibration check's tables and verdict (paddysim.studies.calibration), on synthetic
manifest rows: no simulation."""

import math

from paddysim.studies.calibration import (
    STRANDING_BANDS,
    by_height,
    by_run_up_band,
    height_table,
    verdict,
)
from paddysim.sweep.manifest import ManifestRow
from paddysim.trial.results import TrialSummary


def _rows(height_mm, stranded, cleared, neither, run_ups=None):
    outcomes = [(True, False)] * stranded + [(False, True)] * cleared
    outcomes += [(False, False)] * neither
    out = []
    for i, (s, c) in enumerate(outcomes):
        run_up = None if run_ups is None else run_ups[i]
        summary = TrialSummary(
            height_mm=height_mm, seed=i, stranded=s, cleared=c, t_contact_s=5.0,
            mean_speed_before_contact_mps=0.1, run_up_mm=run_up,
        )  # fmt: skip
        out.append(ManifestRow(trial_id=f"h{height_mm:03.0f}_t{i:02d}", summary=summary))
    return out


def _paper_like():
    return (
        _rows(30, 0, 40, 0) + _rows(40, 1, 39, 0) + _rows(50, 24, 16, 0)
        + _rows(55, 36, 4, 0) + _rows(60, 40, 0, 0)
    )  # fmt: skip


def test_bands_hold_on_paper_like_rates():
    v = verdict(by_height(_paper_like()))
    assert v.heights == {h: True for h in STRANDING_BANDS}
    assert v.all_hold and v.neither == 0 and v.trials == 200


def test_a_low_50mm_rate_fails_its_band_only():
    rows = [r for r in _paper_like() if r.summary.height_mm != 50] + _rows(50, 12, 28, 0)
    v = verdict(by_height(rows))
    assert v.heights[50.0] is False
    assert all(ok for h, ok in v.heights.items() if h != 50.0)
    assert not v.all_hold
    assert "| 50 | 12/40 | 0.30 [" in height_table(by_height(rows))


def test_too_many_neither_fails():
    rows = [r for r in _paper_like() if r.summary.height_mm != 50] + _rows(50, 24, 7, 9)
    v = verdict(by_height(rows))
    assert v.neither == 9 and not v.neither_ok and not v.all_hold


def test_failed_trials_are_not_counted():
    rows = _rows(50, 3, 2, 0)
    bad = TrialSummary(height_mm=50, seed=99, status="failed", error="diverged", stranded=True)
    rows.append(ManifestRow(trial_id="h050_t99", summary=bad))
    (r,) = by_height(rows)
    assert (r.trials, r.stranded) == (5, 3)
    lo, hi = r.interval
    assert lo < 0.6 < hi


def test_run_up_bands_split_by_the_drawn_run_up():
    run_ups = [150.0, 200.0, 400.0, 500.0, 700.0, 790.0]
    rows = _rows(50, 3, 3, 0, run_ups=run_ups)
    short, medium, long = by_run_up_band(rows, 50.0)
    assert (short.trials, short.stranded) == (2, 2)
    assert (medium.trials, medium.stranded) == (2, 1)
    assert (long.trials, long.stranded) == (2, 0)
    assert short.label.startswith("short 0.10-0.33")
    assert math.isclose(long.fraction, 0.0)
