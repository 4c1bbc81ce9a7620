"""The ``provenance`` record of a built-in detector profile, read straight from its JSON
file: what an output's provenance stamp and the engine check need, without building the
profile (:func:`detector.profiles.load_profile` imports the whole detector, about 1.5 s,
which ``paddysim --version`` and every command's start-up do not need)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

#: Where the built-in profiles live (``detector.profiles.PROFILE_DIR``).
PROFILE_DIR = Path(__file__).resolve().parent / "profiles"


def builtin_provenance(name: str) -> dict[str, Any]:
    """The ``provenance`` object of the built-in profile ``name`` (``profiles/<name>.json``),
    the same dict as ``load_profile(name).provenance``; {} when the file has none.

    Raises:
        ValueError: no such built-in profile, unreadable file, bad JSON, or a provenance
            that is not an object (one line).
    """
    path = PROFILE_DIR / f"{name}.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError) as exc:
        reason = " ".join(str(exc).split())
        raise ValueError(f"profile {path.name}: cannot read: {reason}") from None
    provenance = data.get("provenance", {}) if isinstance(data, dict) else None
    if not isinstance(provenance, dict):
        raise ValueError(f"profile {path.name}: provenance must be a JSON object")
    return provenance
