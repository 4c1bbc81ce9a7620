"""Text for a terminal line (no numpy: the command line's error path imports it)."""

from __future__ import annotations


def printable(text: str, limit: int | None = None) -> str:
    """``text`` safe for a terminal line: control and other non-printable characters as
    escapes (``\x00``, ``\n``, ``\u202e``), cut to ``limit`` characters with '...'."""
    out = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
    if limit is not None and len(out) > limit:
        out = out[:limit] + "..."
    return out
