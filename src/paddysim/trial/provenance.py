"""What a tuned detector profile was tuned on: the physics fingerprint, the trace digest of
the reference trials, and the re-fingerprint after a change that keeps the traces.

The **physics fingerprint** (16 hex, :func:`paddysim.trial.stamp.physics_fingerprint`)
hashes what defines a simulated trial's physics: the MJCF files, the trial and outcome
dataclass defaults, the ridge and outcome code and the MuJoCo release.  It
keys the trial cache (:mod:`paddysim.trial.cache`) and is stored in the detector profile
(``provenance.physics_fingerprint``, and the risk section's): a test fails when it moves,
so a tuned profile is never shipped on other physics unknowingly.

The **trace digest** (16 hex) hashes the IMU arrays, contact time and outcome of three
reference trials (training seeds used nowhere else).  A code change that moves the
fingerprint but keeps these traces byte-identical (a refactor, a comment) needs no re-tune:
:func:`refingerprint` stores the new fingerprint and keeps the former one as an
*equivalent* fingerprint (``provenance.equivalent_fingerprints``), under which the trial
cache still finds the trials it holds.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from detector.profiles import (
    Profile,
    load_profile,
    profile_from_dict,
    profile_to_dict,
    save_profile,
)
from paddysim.engine import profile_record
from paddysim.physics.trial_config import TrialConfig
from paddysim.trial.config import trial_config
from paddysim.trial.stamp import physics_fingerprint


@dataclass(frozen=True, kw_only=True)
class ReferenceTrial:
    """One reference trial: ridge height (mm), seed and whether the physics is perturbed."""

    height_mm: float
    seed: int
    perturbed: bool = False

    def config(self) -> TrialConfig:
        """The trial's configuration: the full schedule, the run-up drawn from
        ``RUN_UP_RANGE_M`` (as every tuning trial's), perturbed physics when set."""
        return trial_config(self.height_mm * 1e-3, perturbed=self.perturbed)


#: The trials whose traces are hashed into the profile (training seeds used nowhere else).
REFERENCE_TRIALS = (
    ReferenceTrial(height_mm=50, seed=10_004),
    ReferenceTrial(height_mm=60, seed=10_005, perturbed=True),
    ReferenceTrial(height_mm=0, seed=10_006, perturbed=True),
)


def trace_digest(trials: tuple[ReferenceTrial, ...] = REFERENCE_TRIALS) -> str:
    """SHA-256 (16 hex) of the reference trials' IMU arrays, contact time and outcome."""
    from paddysim.trial.run import run_trial  # the simulator, only when traces are hashed

    h = hashlib.sha256()
    for trial in trials:
        r = run_trial(trial.config(), trial.seed)
        for a in (r.imu.t, r.imu.accel, r.imu.gyro):
            h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
        h.update(json.dumps([r.summary.t_contact_s, r.summary.stranded]).encode())
    return h.hexdigest()[:16]


def equivalent_fingerprints(profile: Profile) -> tuple[str, ...]:
    """The fingerprints a profile's trials are valid under: its own, then the equivalent
    ones a re-fingerprint kept (the same reference traces, byte for byte)."""
    prov = profile.provenance
    own = [prov["physics_fingerprint"]] if "physics_fingerprint" in prov else []
    return tuple(dict.fromkeys([*own, *prov.get("equivalent_fingerprints", [])]))


def cache_fingerprints(profile: Profile | None = None) -> tuple[str, ...]:
    """The fingerprints a trial cache may use: the current one, then the equivalent ones
    of the profile (default: the shipped ``paddysim`` profile) when the profile is current
    (re-fingerprinted on these physics)."""
    current = physics_fingerprint()
    profile = profile if profile is not None else load_profile("paddysim")
    known = equivalent_fingerprints(profile)
    if not known or known[0] != current:
        return (current,)
    return known


def git_head(root: str | os.PathLike[str]) -> str:
    """The commit checked out at ``root`` (provenance of a tuning run), or "unknown"."""
    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


class TracesChanged(RuntimeError):
    """The reference traces differ from the profile's digest: the profile needs a re-tune."""


def _renamed(node: Any, old: set[str], new: str) -> Any:
    """``node`` (parsed JSON) with every ``physics_fingerprint`` value in ``old`` set to
    ``new`` (the top level's and each trained section's, e.g. the risk models')."""
    if isinstance(node, dict):
        return {
            k: new if k == "physics_fingerprint" and v in old else _renamed(v, old, new)
            for k, v in node.items()
        }
    if isinstance(node, list):
        return [_renamed(v, old, new) for v in node]
    return node


def refingerprint(path: str | os.PathLike[str]) -> tuple[str, str]:
    """After a behaviour-preserving change of the physics code: re-simulate the reference
    trials; if their traces equal the profile's digest, store the new fingerprint (at the
    top and in every section trained on those trials, e.g. the risk models) and keep the
    former one as equivalent.  A profile without a digest gets one when its fingerprint is
    still current.

    Returns ``(fingerprint, digest)``; raises :class:`TracesChanged` otherwise.
    """
    profile = load_profile(Path(path))
    prov = profile.provenance
    digest, fingerprint = trace_digest(), physics_fingerprint()
    if "trace_digest" in prov:
        if prov["trace_digest"] != digest:
            raise TracesChanged(f"traces changed ({digest} != {prov['trace_digest']}): re-tune")
    elif prov.get("physics_fingerprint") != fingerprint:
        raise TracesChanged("profile has no trace digest and its physics is not current: re-tune")
    former = set(equivalent_fingerprints(profile)) - {fingerprint}
    data = _renamed(profile_to_dict(profile), former, fingerprint)
    top = data["provenance"]
    top.update(physics_fingerprint=fingerprint, trace_digest=digest, **profile_record())
    if former:
        top["equivalent_fingerprints"] = [
            f for f in equivalent_fingerprints(profile) if f in former
        ]
    save_profile(profile_from_dict(data), Path(path))
    return fingerprint, digest
