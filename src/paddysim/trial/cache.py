"""A disk cache of simulated trials for the tuning and training scripts, with one identity.

A trial is identified by the physics fingerprint (:mod:`paddysim.trial.provenance`), its
configuration (``TrialConfig.to_dict()``) and its seed: the key is the first 24 hex of the
SHA-256 of ``[fingerprint, config, seed]`` as sorted JSON, and the file ``<key>.pkl`` in the
cache directory.  A lookup tries the current fingerprint first, then each equivalent one
(a re-fingerprint that kept the reference traces byte-identical), and accepts a file named
``<label>_<key>.pkl`` too (the tuning script's former naming).  Directories are given by
the caller (no default location on any machine).

A stored record (:func:`trial_record`, :meth:`paddysim.trial.record.TrialRecord.to_cache`)
holds plain types and the detector's own classes only (``ImuTrace`` with its wheel
channels), so any importer reads it: the IMU trace, the outcome, the schedule the trial
ran, its draws and its ground truth at the simulator's 60 Hz (float32); read it back as a
:class:`~paddysim.trial.record.TrialRecord` with ``TrialRecord.from_cache``.  Records of
the first format (the motor-on duration stored as ``motor_on_s``, the instant as
``motor_start_s``) are read too.  Records are written atomically.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from detector.fileio import atomic_path
from paddysim.physics.trial_config import TrialConfig
from paddysim.trial.record import FIRST_FORMAT_NAMES, TrialRecord
from paddysim.trial.results import TrialResult
from paddysim.trial.run import run_trial

#: Where a checkout keeps its trial cache (git-ignored), relative to the repository.
CACHE_DIR = Path("experiments") / "results" / "trial_cache"
#: The former per-script caches, read (never written) when they sit beside the cache.
FORMER_CACHE_NAMES = ("tune_cache", "risk_cache")
#: What :meth:`TrialCache.trial` requires of a cached record by default: every field of a
#: :class:`~paddysim.trial.record.TrialRecord` both stored formats hold (the schedule by
#: its current names: a first-format record holds them under its own, see
#: :data:`~paddysim.trial.record.FIRST_FORMAT_NAMES`).
READ_KEYS = (
    "imu",
    "t_contact_s",
    "stranded",
    "cleared",
    "motor_on_s",
    "drive_s",
    "run_up_m",
    "perturbation",
    "ridge_scale",
    "gt",
)


def trial_key(fingerprint: str, config: TrialConfig, seed: int) -> str:
    """The cache key of a trial: 24 hex of SHA-256 over [fingerprint, config, seed]."""
    text = json.dumps([fingerprint, config.to_dict(), seed], sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def trial_record(result: TrialResult) -> dict[str, Any]:
    """What the cache keeps of a trial: :meth:`TrialRecord.from_result` stored as a plain
    dict (:meth:`TrialRecord.to_cache`)."""
    return TrialRecord.from_result(result).to_cache()


def has_keys(record: dict[str, Any], needs: Collection[str]) -> bool:
    """True when a stored record holds every key in ``needs`` (current names; a
    first-format record's schedule under its own names)."""
    first = "format" not in record
    return all(k in record or (first and FIRST_FORMAT_NAMES.get(k, k) in record) for k in needs)


@dataclass(frozen=True)
class TrialCache:
    """The trials of one physics in ``directory``.

    Attributes:
        directory: where records are written (created on the first write).
        fingerprints: the current physics fingerprint first, then equivalent ones.
        also: directories read too, never written (another script's cache).
    """

    directory: Path
    fingerprints: tuple[str, ...]
    also: tuple[Path, ...] = ()

    def __post_init__(self) -> None:
        if not self.fingerprints:
            raise ValueError("a trial cache needs the physics fingerprint")
        object.__setattr__(self, "directory", Path(self.directory))
        object.__setattr__(self, "also", tuple(Path(d) for d in self.also))

    def path(self, config: TrialConfig, seed: int) -> Path:
        """Where the record of a trial is written (under the current fingerprint)."""
        return self.directory / f"{trial_key(self.fingerprints[0], config, seed)}.pkl"

    def _candidates(self, config: TrialConfig, seed: int) -> list[Path]:
        out: list[Path] = []
        for fingerprint in self.fingerprints:
            key = trial_key(fingerprint, config, seed)
            for directory in (self.directory, *self.also):
                out.append(directory / f"{key}.pkl")
                if directory.is_dir():
                    out.extend(sorted(directory.glob(f"*_{key}.pkl")))
        return out

    def load(
        self, config: TrialConfig, seed: int, needs: Collection[str] = ()
    ) -> dict[str, Any] | None:
        """The cached record of a trial that has every key in ``needs``, or None."""
        for path in self._candidates(config, seed):
            if not path.is_file():
                continue
            record = pickle.loads(path.read_bytes())
            if isinstance(record, dict) and has_keys(record, needs):
                return record
        return None

    def store(self, config: TrialConfig, seed: int, record: dict[str, Any]) -> Path:
        """Write a record (atomically) under the current fingerprint; returns its path."""
        path = self.path(config, seed)
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp:
            tmp.write_bytes(pickle.dumps(record))
        return path

    def trial(
        self, config: TrialConfig, seed: int, needs: Collection[str] = READ_KEYS
    ) -> dict[str, Any]:
        """The record of a trial: from the cache when it holds one with ``needs``, else
        simulated (:func:`paddysim.trial.run.run_trial`) and stored."""
        record = self.load(config, seed, needs)
        if record is None:
            record = trial_record(run_trial(config, seed))
            self.store(config, seed, record)
        return record


def same_trial(cached: dict[str, Any], fresh: dict[str, Any]) -> bool:
    """True when two records hold byte-identical IMU arrays and the same outcome."""
    same = all(
        np.array_equal(getattr(cached["imu"], k), getattr(fresh["imu"], k))
        for k in ("t", "accel", "gyro")
    )
    return same and cached["stranded"] == fresh["stranded"]


def open_cache(directory: str | os.PathLike[str], fingerprints: tuple[str, ...]) -> TrialCache:
    """The trial cache in ``directory``, also reading the former per-script caches beside
    it (``tune_cache``, ``risk_cache``) when they exist."""
    directory = Path(directory)
    also = tuple(
        directory.parent / name
        for name in FORMER_CACHE_NAMES
        if (directory.parent / name).is_dir() and name != directory.name
    )
    return TrialCache(directory, fingerprints, also)
