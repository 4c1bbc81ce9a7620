"""The sweep manifest: one CSV row per finished trial, rewritten atomically.

Columns, in order: ``id, height_mm, seed, file, status, error, t_contact_s, stranded,
cleared, wall_s``, then every other :class:`~paddysim.trial.results.TrialSummary` field
(``duration_s, peak_ridge_force_n, ..., perturbation``: the perturbed-physics draws as a
JSON object, empty for nominal physics; ``run_up_mm``: the trial's run-up, mm).
Encoding: floats as ``repr`` (exact round trip), None and NaN as an empty cell, booleans
as ``true``/``false``; ``file`` is relative to the sweep directory; ``height_mm`` in mm
(the user-facing unit), times in s.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from detector.fileio import atomic_path
from paddysim.trial.results import TrialSummary

#: The leading columns, fixed by the sweep's interface (``id`` is the trial id).
LEADING_COLUMNS = (
    "id",
    "height_mm",
    "seed",
    "file",
    "status",
    "error",
    "t_contact_s",
    "stranded",
    "cleared",
    "wall_s",
)
_SUMMARY_FIELDS = {f.name: f for f in dataclasses.fields(TrialSummary)}
#: Every column: the leading ones, then the remaining TrialSummary fields in their order.
COLUMNS = LEADING_COLUMNS + tuple(name for name in _SUMMARY_FIELDS if name not in LEADING_COLUMNS)

#: Columns added after the first manifests: read as their TrialSummary default when absent.
OPTIONAL_COLUMNS = ("perturbation", "run_up_mm")

_TRUE, _FALSE = "true", "false"


class ManifestError(ValueError):
    """The manifest file is not a paddysim sweep manifest, or a cell cannot be parsed."""


@dataclass(frozen=True, kw_only=True)
class ManifestRow:
    """One finished trial.

    Attributes:
        trial_id: the trial's id (e.g. ``h050_t03``).
        summary: the trial's summary (``file`` relative to the sweep directory).
    """

    trial_id: str
    summary: TrialSummary


def _format(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return _TRUE if value else _FALSE
    if isinstance(value, float):
        return "" if not math.isfinite(value) else repr(value)
    return " ".join(str(value).split()) if isinstance(value, str) else str(value)


def _parse(name: str, text: str) -> object:
    """Parse one cell of column ``name`` to the type of the TrialSummary field."""
    annotation = _SUMMARY_FIELDS[name].type
    if isinstance(annotation, str):  # postponed annotations (from __future__ import annotations)
        kind = annotation
    elif isinstance(annotation, type):
        kind = annotation.__name__
    else:
        kind = str(annotation)
    try:
        if kind == "bool":
            if text not in (_TRUE, _FALSE):
                raise ValueError(f"expected {_TRUE} or {_FALSE}")
            return text == _TRUE
        if kind == "int":
            return int(text)
        if kind == "str":
            return text
        if kind == "float | None":
            return None if text == "" else float(text)
        if kind == "float":
            return float("nan") if text == "" else float(text)
    except ValueError as exc:
        raise ManifestError(f"manifest column {name!r}: cannot parse {text!r}: {exc}") from None
    raise ManifestError(f"manifest column {name!r} has an unsupported type {kind}")


def row_to_record(row: ManifestRow) -> dict[str, str]:
    """The CSV record (column -> cell text) of ``row``."""
    values = dataclasses.asdict(row.summary)
    record = {"id": row.trial_id}
    record.update({name: _format(values[name]) for name in COLUMNS if name != "id"})
    return record


def write_manifest(path: str | os.PathLike[str], rows: Iterable[ManifestRow]) -> None:
    """Write ``rows`` to ``path`` atomically (temp file + rename), in the order given."""
    with atomic_path(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=list(COLUMNS), lineterminator="\n")
        writer.writeheader()
        for row in rows:
            writer.writerow(row_to_record(row))


def read_manifest(path: str | os.PathLike[str]) -> list[ManifestRow]:
    """Read a manifest written by :func:`write_manifest`.

    Raises:
        ManifestError: missing columns, a duplicate trial id, or an unparsable cell.
        FileNotFoundError: no file at ``path``.
    """
    with open(Path(path), newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        header = tuple(reader.fieldnames or ())
        missing = [c for c in COLUMNS if c not in header and c not in OPTIONAL_COLUMNS]
        if missing:
            raise ManifestError(f"{path}: not a sweep manifest (missing columns {missing})")
        rows: list[ManifestRow] = []
        seen: set[str] = set()
        for record in reader:
            trial_id = record["id"]
            if trial_id in seen:
                raise ManifestError(f"{path}: duplicate trial id {trial_id!r}")
            seen.add(trial_id)
            kwargs = {
                name: _parse(name, record[name]) for name in _SUMMARY_FIELDS if name in record
            }
            rows.append(ManifestRow(trial_id=trial_id, summary=TrialSummary(**kwargs)))
    return rows
