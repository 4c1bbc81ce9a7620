"""Labelled recordings (``paddysim score --labels labels.csv``): the truth of runs without
simulator metadata, e.g. a lab's own robot runs.

The labels file is CSV with a header row; columns (case and surrounding spaces ignored):

``recording`` (required)
    the recording's path, relative to the labels file's directory (or absolute): any
    file or rosbag2 directory ``paddysim detect`` reads;
``t_contact_s`` (required)
    the true contact time, s from the first IMU sample; empty, ``none`` or ``-`` for a
    run without contact;
``stranded`` (optional)
    ``true``/``false`` (also ``1``/``0``, ``yes``/``no``; empty: unknown): whether the
    robot ended stranded (scores the stranding risk);
``height_mm`` (optional)
    the obstacle's height, mm (the per-height tables and budgets; empty: unknown).

Any other column is ignored.  Every problem raises :class:`LabelError` with one line
naming the file and the line.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass, replace
from pathlib import Path

REQUIRED = ("recording", "t_contact_s")
OPTIONAL = ("stranded", "height_mm")
_NONE = {"", "none", "-", "nan", "null"}
_TRUE, _FALSE = {"true", "1", "yes", "y"}, {"false", "0", "no", "n"}


class LabelError(ValueError):
    """A labels file that cannot be used (one line naming the file and the line)."""


@dataclass(frozen=True, kw_only=True)
class Label:
    """One labelled recording."""

    recording: Path
    t_contact_s: float | None
    stranded: bool | None = None
    height_mm: float = math.nan
    line: int = 0  # line in the labels file (for messages)


def _float(text: str, where: str, column: str) -> float | None:
    t = text.strip()
    if t.lower() in _NONE:
        return None
    try:
        v = float(t)
    except ValueError:
        raise LabelError(f"{where}: {column} {t!r} is not a number") from None
    if not math.isfinite(v) or v < 0.0:
        raise LabelError(f"{where}: {column} must be a finite number >= 0, got {t!r}")
    return v


def _bool(text: str, where: str) -> bool | None:
    t = text.strip().lower()
    if t in _NONE:
        return None
    if t in _TRUE:
        return True
    if t in _FALSE:
        return False
    raise LabelError(f"{where}: stranded {text.strip()!r} is not true or false")


def read_labels(path: str | os.PathLike[str]) -> list[Label]:
    """The labels of a labels CSV file (see the module docstring), in file order."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise LabelError(f"--labels {p}: no such file") from None
    except OSError as exc:
        raise LabelError(f"--labels {p}: cannot read it: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise LabelError(f"--labels {p}: not UTF-8 text") from None
    rows = list(csv.reader(text.splitlines()))
    if not rows:
        raise LabelError(f"--labels {p}: empty file")
    header = [h.strip().lower() for h in rows[0]]
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise LabelError(
            f"{p.name}: no {', '.join(missing)} column in the header {rows[0]!r} "
            f"(columns: {', '.join(REQUIRED + OPTIONAL)})"
        )
    col = {name: header.index(name) for name in REQUIRED + OPTIONAL if name in header}
    out: list[Label] = []
    seen: dict[Path, int] = {}
    for k, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        where = f"{p.name} line {k}"
        if len(row) < len(header):
            row = row + [""] * (len(header) - len(row))
        rec = row[col["recording"]].strip()
        if not rec:
            raise LabelError(f"{where}: empty recording")
        recording = Path(rec) if Path(rec).is_absolute() else p.parent / rec
        key = recording.resolve()
        if key in seen:
            raise LabelError(f"{where}: {rec} is labelled twice (also line {seen[key]})")
        seen[key] = k
        height = _float(row[col["height_mm"]], where, "height_mm") if "height_mm" in col else None
        out.append(
            Label(
                recording=recording,
                t_contact_s=_float(row[col["t_contact_s"]], where, "t_contact_s"),
                stranded=_bool(row[col["stranded"]], where) if "stranded" in col else None,
                height_mm=math.nan if height is None else height,
                line=k,
            )
        )
    if not out:
        raise LabelError(f"--labels {p}: no labelled recordings")
    return out


def match_labels(labels: list[Label], inputs: list[Path], source: str) -> list[Label]:
    """The label of each input (same resolved path; else the only label with its file
    name); all labels when ``inputs`` is empty.  LabelError names an unlabelled input."""
    if not inputs:
        return list(labels)
    by_path = {lab.recording.resolve(): lab for lab in labels}
    by_name: dict[str, list[Label]] = {}
    for lab in labels:
        by_name.setdefault(lab.recording.name, []).append(lab)
    out = []
    for path in inputs:
        lab = by_path.get(path.resolve())
        if lab is None:
            named = by_name.get(path.name, [])
            if len(named) != 1:
                why = "no row" if not named else f"{len(named)} rows of that name"
                raise LabelError(f"{path}: {why} in {source}")
            lab = named[0]
        out.append(replace(lab, recording=path))
    return out
