"""The checks of an output path that every subcommand shares."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from detector.fileio import NotARegularFile, check_name_length, output_target
from paddysim.errors import UsageError


def _probe_write(directory: Path) -> OSError | None:
    """None when a file can really be created in ``directory`` (a temporary file, removed
    at once: ``os.access`` says yes to root even on read-only mounts), else the error."""
    try:
        with tempfile.TemporaryFile(dir=directory):
            pass
    except OSError as exc:
        return exc
    return None


def check_output(path: str | Path, option: str, suffix: str | None = None) -> Path:
    """Return ``path`` as a Path if a file can be written there; else raise UsageError.

    Checks, in order: the name ends in ``suffix`` (when given), it is not a directory,
    device, FIFO or socket (itself or through a symbolic link: a link is written through
    to its target), the name fits the file-name limit, its directory exists, and a file
    can really be created there (a probe: ``os.access`` says yes to root even on
    read-only mounts).  Nothing is left behind.
    """
    out = Path(path)
    if suffix is not None and out.suffix.lower() != suffix:
        raise UsageError(f"{option} {path}: the file name must end in {suffix}")
    if out.is_dir():
        raise UsageError(f"{option} {path} is a directory; give a file name")
    try:
        target = output_target(out)
        check_name_length(target)
    except NotARegularFile as exc:
        raise UsageError(f"{option} {path} {exc.strerror}") from None
    except OSError as exc:
        raise UsageError(f"{option} {path}: {exc.strerror}") from None
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{option} {path}: directory {parent} does not exist")
    if (err := _probe_write(parent)) is not None:
        raise UsageError(f"{option} {path}: cannot write in {parent}: {err.strerror}")
    return out


def _same_file(a: Path, b: Path) -> bool:
    """``a`` and ``b`` name the same file (resolved path, or the same inode)."""
    if a.resolve() == b.resolve():
        return True
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def check_not_input(out: Path, option: str, inputs: Iterable[Path]) -> None:
    """Raise UsageError when the output ``out`` would replace one of ``inputs``."""
    for path in inputs:
        if _same_file(out, path):
            raise UsageError(
                f"{option} {out} is an input ({path}); give another file name, nothing was written"
            )


def check_output_dir(path: str | Path, option: str) -> Path:
    """Return ``path`` as a Path if it is (or can be created as) a writable directory;
    else raise UsageError.  Creates nothing: a probe file in the directory, or in its
    nearest existing parent, is made and removed."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise UsageError(f"{option} {path} is a file; give a directory")
    where = out
    while not where.exists() and where != where.parent:
        where = where.parent
    if not where.is_dir():
        raise UsageError(f"{option} {path}: cannot create output directory: {where} is a file")
    if (err := _probe_write(where)) is not None:
        verb = "write to" if where == out else "create"
        raise UsageError(
            f"{option} {path}: cannot {verb} output directory ({where}: {err.strerror})"
        )
    return out
