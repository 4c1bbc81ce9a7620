"""The one check of an output file path that every subcommand shares."""

from __future__ import annotations

import tempfile
from pathlib import Path

from paddysim.errors import UsageError


def check_output(path: str | Path, option: str, suffix: str | None = None) -> Path:
    """Return ``path`` as a Path if a file can be written there; else raise UsageError.

    Checks, in order: the name ends in ``suffix`` (when given), it is not a directory, its
    directory exists, and a file can really be created there (a probe: ``os.access`` says
    yes to root even on read-only mounts).  Nothing is left behind.
    """
    out = Path(path)
    if suffix is not None and out.suffix.lower() != suffix:
        raise UsageError(f"{option} {path}: the file name must end in {suffix}")
    if out.is_dir():
        raise UsageError(f"{option} {path} is a directory; give a file name")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{option} {path}: directory {parent} does not exist")
    try:
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as exc:
        raise UsageError(f"{option} {path}: cannot write in {parent}: {exc.strerror}") from None
    return out
