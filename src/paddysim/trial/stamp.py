"""The provenance stamp of an output: which code, engine and physics a number came from.

:func:`output_provenance` is the ``provenance`` object of every ``--json`` output, of the
sweep record (``sweep.json``), of score reports, of the replicate report and of a
simulated trial file's ``paddysim.provenance`` metadata record; :func:`physics_fingerprint`
is the hash that keys the trial cache and the tuned profile (:mod:`paddysim.trial.provenance`).
"""

from __future__ import annotations

import copy
import functools
import hashlib
import inspect
import json
from dataclasses import asdict
from typing import Any

from detector.profiles import load_profile
from paddysim import __version__
from paddysim.engine import (
    TRACE_ENGINE,
    engine_versions,
    git_commit,
    installed_version,
    tuned_engine,
)
from paddysim.physics import ridge as ridge_module
from paddysim.physics.scene import MODELS_DIR
from paddysim.physics.trial_config import TrialConfig
from paddysim.trial import outcome as outcome_module
from paddysim.trial.outcome import OutcomeParams


def physics_fingerprint() -> str:
    """SHA-256 (hex, 16 chars) of what defines a simulated trial's physics: the MJCF files,
    the scene / trial / outcome dataclass defaults, the ridge and outcome code and the
    installed MuJoCo version (another release integrates the same model differently)."""
    h = hashlib.sha256()
    h.update(f"{TRACE_ENGINE}=={installed_version(TRACE_ENGINE)}".encode())
    for path in sorted(MODELS_DIR.glob("*.xml")):
        h.update(path.name.encode() + path.read_bytes())
    defaults = {
        "trial": TrialConfig().to_dict(),
        "outcome": asdict(OutcomeParams()),
    }
    h.update(json.dumps(defaults, sort_keys=True, default=str).encode())
    for module in (ridge_module, outcome_module):
        h.update(inspect.getsource(module).encode())
    return h.hexdigest()[:16]


def output_provenance() -> dict[str, Any]:
    """Where an output came from (the ``provenance`` object of every ``--json`` output, the
    sweep record, score reports, the replicate report and simulated trial files).

    Keys: ``paddysim`` (version), ``git_commit`` (None outside a checkout), ``engine``
    (installed versions, :func:`paddysim.engine.engine_versions`), ``physics_fingerprint``,
    and ``profile``: the shipped detector profile's ``trace_digest``,
    ``physics_fingerprint`` and ``engine`` (what it was tuned on).
    """
    return {
        "paddysim": __version__,
        "git_commit": git_commit(),
        "engine": engine_versions(),
        "physics_fingerprint": physics_fingerprint(),
        "profile": copy.deepcopy(_profile_stamp()),
    }


@functools.cache
def _profile_stamp() -> dict[str, Any]:
    """What the shipped profile was tuned on (read once per process)."""
    prov = load_profile("paddysim").provenance
    return {
        "trace_digest": prov.get("trace_digest"),
        "physics_fingerprint": prov.get("physics_fingerprint"),
        "engine": tuned_engine(),
    }


def provenance_columns(provenance: dict[str, Any] | None = None) -> dict[str, str]:
    """:func:`output_provenance` as flat CSV columns (the same value in every row):
    ``paddysim_version, git_commit, engine_<name>..., physics_fingerprint,
    profile_trace_digest``; a missing value is an empty cell."""
    p = output_provenance() if provenance is None else provenance
    cols = {"paddysim_version": p["paddysim"], "git_commit": p["git_commit"] or ""}
    cols.update({f"engine_{name}": v for name, v in p["engine"].items()})
    cols["physics_fingerprint"] = p["physics_fingerprint"]
    cols["profile_trace_digest"] = p["profile"]["trace_digest"] or ""
    return cols


def version_text(provenance: dict[str, Any] | None = None) -> str:
    """The text of ``paddysim --version`` (from :func:`output_provenance` by default)."""
    p = output_provenance() if provenance is None else provenance
    commit = f" (git {p['git_commit']})" if p["git_commit"] else ""
    engine = ", ".join(f"{k} {v}" for k, v in p["engine"].items())
    profile = p["profile"]
    tuned = ", ".join(f"{k} {v}" for k, v in profile["engine"].items()) or "not recorded"
    return (
        f"paddysim {p['paddysim']}{commit}\n"
        f"engine: {engine}\n"
        f"physics fingerprint: {p['physics_fingerprint']}\n"
        f"detector profile: trace digest {profile['trace_digest']}, tuned on {tuned}"
    )
