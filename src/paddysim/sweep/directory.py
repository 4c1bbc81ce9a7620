"""The sweep directory: its layout, its lock, its stale temporary files and the check
that a trial's file is complete (what resuming relies on).

``DIR/sweep.json`` (:mod:`paddysim.sweep.record`), ``DIR/manifest.csv``
(:mod:`paddysim.sweep.manifest`), ``DIR/trials/<id>.mcap`` and the lock
``DIR/.sweep.lock`` a running sweep holds (``flock``).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import time
from collections.abc import Iterator
from pathlib import Path

import paddysim
from detector.fileio import PART_SUFFIX, atomic_path, is_part_of, new_directory
from paddysim.errors import UsageError
from paddysim.sweep.manifest import ManifestError, ManifestRow, read_manifest
from paddysim.sweep.plan import TRIALS_DIR, TrialPlan
from paddysim.sweep.record import SweepMismatch, check_same_sweep
from paddysim.trial.stamp import output_provenance

SWEEP_FILE = "sweep.json"
MANIFEST_FILE = "manifest.csv"
#: The lock file a running sweep holds (``flock``) in its directory.
LOCK_FILE = ".sweep.lock"
#: How far before a trial's end its file's last message may lie and the file still count
#: as complete on resume, s (one IMU sample at any rate down to 1 Hz).
FULL_LENGTH_TOLERANCE_S = 1.0


def own_temporary_files(out_dir: Path, plans: list[TrialPlan]) -> list[Path]:
    """The temporary files a sweep of ``plans`` may have left in ``out_dir``: those
    :func:`detector.fileio.atomic_path` makes for its record, its manifest and its trial
    files (nothing else ending in ``.part`` is the sweep's)."""
    owned: dict[Path, set[str]] = {out_dir: {SWEEP_FILE, MANIFEST_FILE}}
    for plan in plans:
        file = out_dir / plan.file
        owned.setdefault(file.parent, set()).add(file.name)
    found = []
    for directory, names in owned.items():
        try:
            entries = list(os.scandir(directory))
        except FileNotFoundError:
            continue
        for entry in entries:
            if entry.name.endswith(PART_SUFFIX) and any(is_part_of(entry.name, n) for n in names):
                with contextlib.suppress(OSError):
                    if entry.is_file(follow_symlinks=False):
                        found.append(Path(entry.path))
    return found


def remove_own_parts(out_dir: Path, plans: list[TrialPlan]) -> int:
    """Remove :func:`own_temporary_files`; return how many were removed."""
    removed = 0
    for path in own_temporary_files(out_dir, plans):
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
            removed += 1
    return removed


class DirectoryLocked(UsageError):
    """Another sweep runs in the output directory."""


@contextlib.contextmanager
def directory_lock(out_dir: Path) -> Iterator[Path]:
    """Hold an exclusive lock on the sweep directory ``out_dir`` (``DIR/.sweep.lock``,
    ``flock``) while the body runs; the lock file names its holder (pid, host, start).

    Raises :class:`DirectoryLocked` naming the holder when another process holds it.  The
    lock file stays (removing it would let two later runs lock two different files); the
    lock itself ends with the process, however it ends.
    """
    path = out_dir / LOCK_FILE
    created = not path.exists()
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise UsageError(f"cannot lock {out_dir}: {exc.strerror}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 512, 0).decode("utf-8", "replace").strip() or "unknown"
            raise DirectoryLocked(
                f"{out_dir} is in use by another sweep ({holder}); wait for it to end "
                "or use another directory"
            ) from None
        stamp = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        text = f"pid {os.getpid()} on {socket.gethostname()} since {stamp}\n".encode()
        former = os.pread(fd, 4096, 0)
        os.ftruncate(fd, 0)
        os.pwrite(fd, text, 0)
        try:
            yield path
        except BaseException:
            with contextlib.suppress(OSError):  # a refused start leaves things as they were
                if created:
                    path.unlink()
                else:
                    os.ftruncate(fd, 0)
                    os.pwrite(fd, former, 0)
            raise
    finally:
        os.close(fd)  # releases the lock


def _is_empty_for_a_sweep(out_dir: Path) -> bool:
    """``out_dir`` holds nothing but what a starting sweep makes (its lock file and an
    empty trials directory)."""
    for entry in out_dir.iterdir():
        if entry.name == LOCK_FILE:
            continue
        if entry.name == TRIALS_DIR and entry.is_dir() and not any(entry.iterdir()):
            continue
        return False
    return True


def _refuse_foreign(out_dir: Path) -> None:
    """Raise SweepMismatch when ``out_dir`` holds no sweep but is not empty."""
    if (out_dir / SWEEP_FILE).exists() or (out_dir / MANIFEST_FILE).exists():
        return
    if not _is_empty_for_a_sweep(out_dir):
        raise SweepMismatch(
            f"{out_dir} is not empty and holds no sweep ({SWEEP_FILE}); use a new or "
            "empty output directory"
        )


def prepare_directory(
    out_dir: Path,
    record: dict,
    stack: contextlib.ExitStack | None = None,
    plans: list[TrialPlan] | None = None,
) -> dict[str, ManifestRow]:
    """Create or check the sweep directory; return the manifest's rows by trial id.

    With ``stack`` the directory's lock (:func:`directory_lock`) is taken first and held
    until ``stack`` closes.  ``plans`` name the trial files whose stale temporary files
    are removed.  Raises UsageError (or SweepMismatch, DirectoryLocked) when the directory
    cannot be written, is in use, is not empty and holds no sweep, or holds a different
    sweep.
    """
    made = contextlib.ExitStack()
    try:
        made.enter_context(new_directory(out_dir / TRIALS_DIR))
    except OSError as exc:
        raise UsageError(f"cannot create output directory {out_dir}: {exc.strerror}") from None
    with made:  # a refusal in _prepare removes the directories just made
        _refuse_foreign(out_dir)
        if stack is not None:
            stack.enter_context(directory_lock(out_dir))
        _prepare(out_dir, record, plans or [])
    manifest_file = out_dir / MANIFEST_FILE
    if not manifest_file.exists():
        return {}
    try:
        return {row.trial_id: row for row in read_manifest(manifest_file)}
    except ManifestError as exc:
        raise UsageError(str(exc)) from None


def _prepare(out_dir: Path, record: dict, plans: list[TrialPlan]) -> None:
    """Check that ``out_dir`` holds no other sweep (nor anything else); clear the sweep's
    own stale temporary files; write sweep.json."""
    sweep_file = out_dir / SWEEP_FILE
    manifest_file = out_dir / MANIFEST_FILE
    if sweep_file.exists():
        check_same_sweep(sweep_file, record)
    elif manifest_file.exists():
        raise SweepMismatch(
            f"{out_dir} has a {MANIFEST_FILE} but no {SWEEP_FILE}; use a new output directory"
        )
    else:
        _refuse_foreign(out_dir)
    try:
        remove_own_parts(out_dir, plans)
        with atomic_path(sweep_file) as tmp:
            full = {
                **record,
                "paddysim_version": paddysim.__version__,
                "provenance": output_provenance(),
            }
            tmp.write_text(json.dumps(full, indent=2) + "\n", encoding="utf-8")
    except OSError as exc:
        raise UsageError(f"cannot write to output directory {out_dir}: {exc}") from None


def file_is_complete(path: Path, duration_s: float) -> str:
    """Why the trial file ``path`` of a ``duration_s`` (s) trial is not complete ("": it is).

    Complete: it exists, passes :func:`detector.io.mcap_reader.verify_mcap` (magic,
    footer, chunk and data-section CRCs) and its messages span the trial, to within
    :data:`FULL_LENGTH_TOLERANCE_S`.
    """
    from detector.io import ReadError
    from detector.io.mcap_reader import verify_mcap

    if not path.is_file():
        return "file missing"
    try:
        extent = verify_mcap(path)
    except ReadError as exc:
        return str(exc)
    if extent.end_s < duration_s - FULL_LENGTH_TOLERANCE_S:
        return f"holds {extent.end_s:.2f} s of a {duration_s:g} s trial"
    return ""


def is_finished(row: ManifestRow | None, out_dir: Path, duration_s: float | None = None) -> bool:
    """A trial is finished when its row says ok and its file exists; with ``duration_s``
    (the trial's length, s) the file must also be complete (:func:`file_is_complete`)."""
    if row is None or row.summary.status != "ok" or not row.summary.file:
        return False
    path = out_dir / row.summary.file
    if duration_s is None:
        return path.is_file()
    return not file_is_complete(path, duration_s)
