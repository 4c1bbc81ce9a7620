"""A cache key for a sweep directory (``paddysim sweep --cache-key``), for CI caches.

A sweep's trials depend only on what the sweep record holds (the seed, the heights and
trials per height with each trial's seed, the duration, orientation, run-ups,
perturbation, the trial function), the physics (:func:`paddysim.trial.provenance.
physics_fingerprint`: the MJCF files, the trial and outcome defaults, the ridge and
outcome code), the code that steps it (the sources of :mod:`paddysim.physics` and
:mod:`paddysim.trial`, hashed here because the fingerprint leaves them out) and the
engine (the installed ``mujoco`` version).  The key hashes exactly these, so a CI job
can restore a sweep directory saved under the same key instead of re-simulating it
(``paddysim sweep --out`` then finds every trial finished and skips it).
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
from pathlib import Path
from typing import Any

#: Prefix of every key (a cache entry's name says what it holds).
KEY_PREFIX = "paddysim-sweep-"


def engine_version() -> str:
    """The simulation engine and its installed version, e.g. ``mujoco 3.3.0``."""
    return f"mujoco {importlib.metadata.version('mujoco')}"


def code_digest() -> str:
    """SHA-256 (16 hex) of the simulation code: every ``.py`` and ``.xml`` file of
    :mod:`paddysim.physics` and every ``.py`` file of :mod:`paddysim.trial`, by relative
    path and content."""
    import paddysim.physics
    import paddysim.trial

    h = hashlib.sha256()
    for package, patterns in ((paddysim.physics, ("*.py", "*.xml")), (paddysim.trial, ("*.py",))):
        root = Path(package.__file__).parent
        files = sorted({f for pattern in patterns for f in root.rglob(pattern)})
        for f in files:
            h.update(f"{package.__name__}/{f.relative_to(root).as_posix()}".encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def key_inputs(spec: Any) -> dict[str, Any]:
    """What the key of sweep ``spec`` (:class:`paddysim.sweep.plan.SweepSpec`, run with the
    default trial function) hashes: its sweep record, the physics fingerprint, the code
    digest and the engine version."""
    from paddysim.sweep.run import sweep_record
    from paddysim.trial.provenance import physics_fingerprint

    return {
        "record": sweep_record(spec),
        "physics_fingerprint": physics_fingerprint(),
        "code": code_digest(),
        "engine": engine_version(),
    }


def sweep_cache_key(spec: Any) -> str:
    """The cache key of sweep ``spec``: :data:`KEY_PREFIX` + 24 hex of SHA-256 over
    :func:`key_inputs` (canonical JSON)."""
    text = json.dumps(key_inputs(spec), sort_keys=True, separators=(",", ":"))
    return KEY_PREFIX + hashlib.sha256(text.encode()).hexdigest()[:24]
