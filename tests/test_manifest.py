"""Tests of the sweep manifest (paddysim.sweep.manifest)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from paddysim.sweep.manifest import (
    COLUMNS,
    LEADING_COLUMNS,
    ManifestError,
    ManifestRow,
    read_manifest,
    write_manifest,
)
from paddysim.trial.results import TrialSummary


def _rows() -> list[ManifestRow]:
    ok = TrialSummary(
        height_mm=50.0,
        seed=123456789,
        t_contact_s=4.123456789012345,
        stranded=True,
        cleared=False,
        duration_s=18.0,
        wall_s=12.5,
        peak_ridge_force_n=3.25,
        mean_speed_before_contact_mps=0.0987654321,
        file="trials/h050_t01.mcap",
    )
    failed = TrialSummary(
        height_mm=52.5,
        seed=7,
        status="failed",
        error='SimulationDiverged: qpos is NaN, at t = 3.2 s\n"second line"',
    )
    return [
        ManifestRow(trial_id="h050_t01", summary=ok),
        ManifestRow(trial_id="h052p5_t02", summary=failed),
    ]


def test_columns_lead_with_the_interface_then_the_other_summary_fields() -> None:
    assert COLUMNS[: len(LEADING_COLUMNS)] == LEADING_COLUMNS
    names = {f.name for f in dataclasses.fields(TrialSummary)}
    assert set(COLUMNS) == names | {"id"}
    assert len(COLUMNS) == len(set(COLUMNS))


def test_round_trip_is_exact(tmp_path: Path) -> None:
    path = tmp_path / "manifest.csv"
    rows = _rows()
    write_manifest(path, rows)
    header = path.read_text(encoding="utf-8").splitlines()[0]
    assert header.split(",") == list(COLUMNS)
    back = read_manifest(path)
    assert [r.trial_id for r in back] == ["h050_t01", "h052p5_t02"]
    assert back[0] == rows[0]
    # NaN (no speed) and None (no contact) survive as such; the error becomes one line.
    failed = back[1].summary
    assert failed.t_contact_s is None
    assert math.isnan(failed.mean_speed_before_contact_mps)
    assert failed.error == 'SimulationDiverged: qpos is NaN, at t = 3.2 s "second line"'
    assert failed.status == "failed" and failed.stranded is False
    assert not list(tmp_path.glob("*.part"))


def test_rewrite_replaces_atomically(tmp_path: Path) -> None:
    path = tmp_path / "manifest.csv"
    write_manifest(path, _rows())
    before = path.read_bytes()

    def bad_rows():
        yield _rows()[0]
        raise RuntimeError("interrupted while writing")

    with pytest.raises(RuntimeError):
        write_manifest(path, bad_rows())
    assert path.read_bytes() == before
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".part")]


def test_duplicate_ids_rejected(tmp_path: Path) -> None:
    path = tmp_path / "manifest.csv"
    row = _rows()[0]
    write_manifest(path, [row, row])
    with pytest.raises(ManifestError, match="duplicate trial id 'h050_t01'"):
        read_manifest(path)


def test_foreign_or_corrupt_files_rejected(tmp_path: Path) -> None:
    path = tmp_path / "manifest.csv"
    path.write_text("a,b\n1,2\n", encoding="utf-8")
    with pytest.raises(ManifestError, match="not a sweep manifest"):
        read_manifest(path)
    write_manifest(path, _rows())
    text = path.read_text(encoding="utf-8").replace(",true,", ",maybe,", 1)
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ManifestError, match="column 'stranded'"):
        read_manifest(path)
