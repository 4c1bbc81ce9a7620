"""Atomic file output: nothing already written is lost or half-written."""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path

#: The longest file name most filesystems take, bytes (ext4, XFS, tmpfs, APFS, NTFS).
NAME_MAX_BYTES = 255
#: The suffix of every temporary file :func:`atomic_path` makes.
PART_SUFFIX = ".part"
#: The longest part of a target's name that goes into its temporary file's name, bytes
#: (the rest: a dot, mkstemp's 8 random characters and the suffix, within NAME_MAX_BYTES).
_PART_STEM_BYTES = NAME_MAX_BYTES - 16


class NotARegularFile(OSError):
    """An output path names a device, FIFO, socket or directory: writing there would
    replace it (or block), so nothing is written."""


def part_prefix(name: str) -> str:
    """The prefix of the temporary files :func:`atomic_path` makes for a target called
    ``name`` (a dot, the name cut to fit the file-name limit, a dot)."""
    stem = os.fsencode(name)[:_PART_STEM_BYTES].decode("utf-8", "ignore")
    return f".{stem}."


def is_part_of(entry_name: str, target_name: str) -> bool:
    """``entry_name`` is a temporary file :func:`atomic_path` made for ``target_name``."""
    prefix = part_prefix(target_name)
    if not (entry_name.startswith(prefix) and entry_name.endswith(PART_SUFFIX)):
        return False
    middle = entry_name[len(prefix) : len(entry_name) - len(PART_SUFFIX)]
    return bool(middle) and all(c.isalnum() or c == "_" for c in middle)  # mkstemp's letters


def output_target(path: str | os.PathLike[str]) -> Path:
    """The file an output to ``path`` really writes: ``path`` itself, or the end of its
    chain of symbolic links (a dangling link: the file it names, created).

    Raises :class:`NotARegularFile` when that is a device, FIFO, socket or directory.
    """
    target = Path(os.path.realpath(path)) if os.path.islink(path) else Path(path)
    try:
        st = os.stat(target)
    except FileNotFoundError:
        return target
    except OSError:  # e.g. a symlink loop or a name too long: the writer reports it
        return target
    if not stat.S_ISREG(st.st_mode):
        kind = (
            "a directory"
            if stat.S_ISDIR(st.st_mode)
            else "a FIFO"
            if stat.S_ISFIFO(st.st_mode)
            else "a socket"
            if stat.S_ISSOCK(st.st_mode)
            else "a device"
        )
        where = "" if str(target) == os.fspath(path) else f" (via a link to {target})"
        raise NotARegularFile(
            errno.EEXIST, f"is {kind}{where}, not a regular file; nothing was written", str(path)
        )
    return target


def check_name_length(path: str | os.PathLike[str]) -> None:
    """Raise ``OSError`` (ENAMETOOLONG, naming ``path``) when its last component is longer
    than :data:`NAME_MAX_BYTES`."""
    size = len(os.fsencode(Path(path).name))
    if size > NAME_MAX_BYTES:
        raise OSError(
            errno.ENAMETOOLONG,
            f"file name too long ({size} bytes, at most {NAME_MAX_BYTES})",
            str(path),
        )


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``'s target; rename it onto the target on
    success.

    The target is ``path``, or the file a symbolic link at ``path`` leads to (the link
    stays); an existing target keeps its permission bits and, where the process may set
    them, its owner and group (a new one gets the usual ``0666 & ~umask``).  A device,
    FIFO, socket or directory at ``path`` is refused (:class:`NotARegularFile`) before
    any work.  On any exception the temporary file is
    removed and the target is left as it was; an ``OSError`` of the writing that names no
    file (a full disk) or the temporary one is raised again naming ``path``.  Raises
    ``OSError`` early when the target directory is not writable.  (A hard-linked target
    is replaced, not written into: its other names keep the old content.)
    """
    target = output_target(path)
    check_name_length(target)
    directory = target.parent if str(target.parent) else Path(".")
    if not directory.is_dir():
        raise FileNotFoundError(errno.ENOENT, "output directory does not exist", str(directory))
    fd, tmp_name = tempfile.mkstemp(
        prefix=part_prefix(target.name), suffix=PART_SUFFIX, dir=directory
    )
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        try:
            st = os.stat(target)
        except FileNotFoundError:
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a new file: the usual mode
        else:
            with contextlib.suppress(OSError):  # only root may give a file away: best effort
                os.chown(tmp, st.st_uid, st.st_gid)
            os.chmod(tmp, stat.S_IMODE(st.st_mode))  # after chown, which may clear set-id bits
        output_target(target)  # nothing became a device or FIFO meanwhile
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        if isinstance(exc, OSError) and exc.filename in (None, str(tmp), tmp):
            # a full disk or a quota while writing: name the output, not the temporary
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
        raise


@contextlib.contextmanager
def new_directory(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Create the directory ``path`` (and missing parents) for output; yield it.

    On any exception, the directories this call created are removed again if they are
    still empty, so a run refused after this point leaves nothing behind.  Raises
    ``OSError`` when the directory cannot be created.
    """
    target = Path(path)
    missing = []
    for d in (target, *target.parents):
        if d.exists():
            break
        missing.append(d)
    target.mkdir(parents=True, exist_ok=True)
    try:
        yield target
    except BaseException:
        for d in missing:  # deepest first
            with contextlib.suppress(OSError):
                d.rmdir()  # only when empty
        raise
