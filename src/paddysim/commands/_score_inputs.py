"""What ``paddysim score`` reads: the trials of sweep directories and trial files, or
the recordings of ``--labels``, each once (a repeat is warned about), and the files an
output must not replace."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from detector.io import ReadError
from detector.io.mcap_reader import MCAP_MAGIC
from paddysim.commands.detect import ros_options
from paddysim.errors import UsageError


def trial_files(inputs: list[Path]) -> list[Any]:
    """The trials of the inputs, each file once (a sweep or file given twice is scored
    once, with a warning)."""
    from paddysim.evaluation.runs import TrialFile, trial_file
    from paddysim.sweep.manifest import ManifestError, read_manifest

    files: list[TrialFile] = []
    for path in _unique_inputs(inputs):
        if path.is_dir():
            manifest = path / "manifest.csv"
            if not manifest.is_file():
                raise UsageError(
                    f"{path}: no manifest.csv (not a sweep directory; score other "
                    "recordings with --labels)"
                )
            try:
                rows = read_manifest(manifest)
            except ManifestError as exc:
                raise UsageError(f"{manifest}: {exc}") from None
            files.extend(
                TrialFile(
                    trial=row.trial_id,
                    path=path / row.summary.file,
                    height_mm=row.summary.height_mm,
                    t_contact_s=row.summary.t_contact_s,
                    stranded=row.summary.stranded,
                )
                for row in rows
                if row.summary.status == "ok"
            )
        elif path.is_file():
            try:
                files.append(trial_file(path))
            except ReadError as exc:
                if not _is_mcap(path):  # not a trial file at all: a usage error
                    raise UsageError(str(exc)) from None
                # a corrupt trial: a bad trial, skipped (and counted) when scored
                tf = TrialFile(trial=path.stem, path=path, height_mm=math.nan, t_contact_s=None)
                files.append(tf)
            except ValueError as exc:  # readable, but not a simulated trial
                raise UsageError(str(exc)) from None
        else:
            raise UsageError(f"{path}: no such file or directory")
    files = _unique_files(files)
    if not files:
        raise UsageError("no finished trials to score")
    missing = [str(f.path) for f in files if not (f.path.is_file() or f.path.is_dir())]
    if missing:
        raise UsageError(
            f"trial file missing: {missing[0]}"
            + (f" (+{len(missing) - 1} more)" if len(missing) > 1 else "")
        )
    return files


def labelled_files(args: argparse.Namespace) -> list[Any]:
    """The recordings of ``--labels``: the given inputs (each must have a row), or every
    labelled recording; read like ``paddysim detect`` reads them."""
    from detector.io import ReadOptions
    from paddysim.evaluation.labels import LabelError, match_labels, read_labels
    from paddysim.evaluation.runs import TrialFile

    try:
        labels = match_labels(
            read_labels(args.labels), _unique_inputs(args.inputs), str(args.labels)
        )
    except LabelError as exc:
        raise UsageError(str(exc)) from None
    options = ReadOptions(**ros_options(args))
    files = []
    for lab in labels:
        if not (lab.recording.is_file() or lab.recording.is_dir()):
            raise UsageError(
                f"{lab.recording}: no such file or directory ({args.labels.name} line {lab.line})"
            )
        files.append(
            TrialFile(
                trial=lab.recording.name,
                path=lab.recording,
                height_mm=lab.height_mm,
                t_contact_s=lab.t_contact_s,
                stranded=lab.stranded,
                labelled=True,
                fmt="auto",
                options=options,
            )
        )
    return _unique_files(files)


def _is_mcap(path: Path) -> bool:
    """The file starts with the MCAP magic (it may still be truncated or corrupt)."""
    with path.open("rb") as f:
        return f.read(len(MCAP_MAGIC)) == MCAP_MAGIC


def _unique_inputs(inputs: list[Path]) -> list[Path]:
    """``inputs`` without repeats (same resolved path), warning about each repeat."""
    seen: set[Path] = set()
    out = []
    for path in inputs:
        key = path.resolve()
        if key in seen:
            print(f"paddysim: warning: {path} given twice; scored once", file=sys.stderr)
            continue
        seen.add(key)
        out.append(path)
    return out


def _unique_files(files: list[Any]) -> list[Any]:
    """Trial files without repeats (a file given alone and in its sweep is scored once)."""
    by_path: dict[Path, Any] = {}
    for tf in files:
        key = tf.path.resolve()
        if key in by_path:
            print(
                f"paddysim: warning: trial file {tf.path} given twice; scored once",
                file=sys.stderr,
            )
            continue
        by_path[key] = tf
    return list(by_path.values())


def protected_files(inputs: list[Path]) -> list[Path]:
    """The files an output must not replace: each input file, and each sweep
    directory's manifest, sweep record and trial files."""
    from paddysim.sweep.directory import MANIFEST_FILE, SWEEP_FILE
    from paddysim.sweep.plan import TRIALS_DIR

    out: list[Path] = []
    for path in inputs:
        if path.is_dir():
            out += [path / MANIFEST_FILE, path / SWEEP_FILE]
            trials = path / TRIALS_DIR
            if trials.is_dir():
                out += sorted(trials.iterdir())
        else:
            out.append(path)
    return out
