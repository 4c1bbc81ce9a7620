"""One record of a simulated trial, whether it comes from a run, a trial file or the cache.

Times are in s from the trial's start (the IMU time base).  The motor schedule has one
name per meaning: ``motor_on_s`` and ``motor_off_s`` are *instants* (as in
:class:`paddysim.physics.trial_config.TrialConfig`), ``drive_s`` is the *duration* of the
motor-on time (motor off - motor on).  Ground truth (``gt``) is the simulator's series at
60 Hz (a run, the cache) or :func:`paddysim.trial.mcap_file.read_ground_truth`'s dict (a
file); None when not read.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from detector.trace import ImuTrace
from paddysim.trial.mcap_file import read_ground_truth, read_trial_metadata
from paddysim.trial.results import TrialResult

#: The stored-record format :meth:`TrialRecord.to_cache` writes (records without the key
#: are the first format, read by :meth:`TrialRecord.from_cache` too).
CACHE_FORMAT = 2
#: Keys of every record :meth:`TrialRecord.to_cache` writes.
RECORD_KEYS = (
    "format",
    "imu",
    "t_contact_s",
    "stranded",
    "cleared",
    "motor_on_s",
    "motor_off_s",
    "drive_s",
    "run_up_m",
    "perturbation",
    "ridge_scale",
    "gt",
)
#: The first format's names of the schedule: its ``motor_on_s`` was the *duration* and
#: ``motor_start_s`` the instant (new name -> first-format name).
FIRST_FORMAT_NAMES = {"drive_s": "motor_on_s", "motor_on_s": "motor_start_s"}


class NoTrialMetadata(ValueError):
    """A file without the ``paddysim.trial`` metadata record (not a simulated trial)."""


def trial_label(height_mm: float, seed: int, perturbed: bool) -> str:
    """A trial's short name for tables and scores: ``h50_s12345`` (``_p``: perturbed)."""
    return f"h{height_mm:g}_s{seed}{'_p' if perturbed else ''}"


@dataclass(frozen=True, kw_only=True)
class TrialRecord:
    """A trial's IMU trace, outcome, schedule, draws and ground truth.

    Attributes:
        height_mm: ridge height, mm.
        seed: the trial's seed.
        perturbed: whether the physics was perturbed.
        imu: the IMU trace (with the wheel channels), or None when not read.
        t_contact_s: first robot-ridge contact, s, or None without contact.
        stranded: the ground-truth outcome.
        cleared: the robot's rear passed the ridge's far face (None: not recorded).
        motor_on_s: the instant the motor went on, s (None: not recorded).
        motor_off_s: the instant the motor went off, s (None: not recorded, as in
            first-format cache records).
        drive_s: the motor-on duration, s (None: not recorded).
        run_up_m: front of the robot to the ridge's near face, m (None: not recorded).
        perturbation: the perturbed-physics draws (a dict), or None.
        ridge_scale: the ridge's drawn scale (None: not recorded).
        gt: the ground truth (see the module), or None when not read.
        parameters: the trial's parameters as recorded in its file ({} otherwise).
    """

    height_mm: float
    seed: int
    perturbed: bool
    imu: ImuTrace | None
    t_contact_s: float | None
    stranded: bool
    cleared: bool | None = None
    motor_on_s: float | None = None
    motor_off_s: float | None = None
    drive_s: float | None = None
    run_up_m: float | None = None
    perturbation: dict[str, Any] | None = None
    ridge_scale: float | None = None
    gt: Mapping[str, Any] | None = None
    parameters: Mapping[str, Any] = field(default_factory=dict)

    @property
    def label(self) -> str:
        """Short name for tables and scores (:func:`trial_label`)."""
        return trial_label(self.height_mm, self.seed, self.perturbed)

    @classmethod
    def from_result(cls, result: TrialResult) -> TrialRecord:
        """The record of a run (:func:`paddysim.trial.run.run_trial`): the schedule the
        trial ran (stretched by its run-up), the ground truth at 60 Hz in float32 (times
        in float64): base position (m, W), orientation quaternion (w, x, y, z; W <- body),
        linear velocity (m/s, W), body angular velocity (rad/s), ridge normal force (N),
        net ridge force (N, W) and the wheel loads (N)."""
        gt = result.ground_truth
        params = result.parameters
        return cls(
            height_mm=result.summary.height_mm,
            seed=result.summary.seed,
            perturbed=params.get("perturbation") is not None,
            imu=result.imu,
            t_contact_s=result.summary.t_contact_s,
            stranded=bool(result.summary.stranded),
            cleared=bool(result.summary.cleared),
            motor_on_s=params["motor_on_s"],
            motor_off_s=params["motor_off_s"],
            drive_s=params["motor_off_s"] - params["motor_on_s"],
            run_up_m=float(params["run_up_m"]),
            perturbation=params.get("perturbation"),
            ridge_scale=float(params["ridge_scale"]),
            gt={
                "t": np.asarray(gt.t, dtype=float),
                "pos": np.asarray(gt.pos, dtype=np.float32),
                "quat": np.asarray(gt.quat, dtype=np.float32),
                "linvel": np.asarray(gt.linvel, dtype=np.float32),
                "angvel": np.asarray(gt.angvel, dtype=np.float32),
                "ridge_normal": np.asarray(gt.ridge_normal, dtype=np.float32),
                "ridge_force": np.asarray(gt.ridge_force, dtype=np.float32),
                "wheel_load": np.asarray(gt.wheel_load, dtype=np.float32),
            },
        )

    @classmethod
    def from_cache(
        cls, stored: Mapping[str, Any], *, height_mm: float, seed: int, perturbed: bool
    ) -> TrialRecord:
        """The record of a stored cache entry (either format; the cache key, not the entry,
        holds the trial's height, seed and physics)."""
        first = "format" not in stored

        def get(name: str) -> Any:
            return stored.get(FIRST_FORMAT_NAMES.get(name, name) if first else name)

        return cls(
            height_mm=height_mm,
            seed=seed,
            perturbed=perturbed,
            imu=stored["imu"],
            t_contact_s=stored["t_contact_s"],
            stranded=stored["stranded"],
            cleared=stored.get("cleared"),
            motor_on_s=get("motor_on_s"),
            motor_off_s=get("motor_off_s"),
            drive_s=get("drive_s"),
            run_up_m=stored.get("run_up_m"),
            perturbation=stored.get("perturbation"),
            ridge_scale=stored.get("ridge_scale"),
            gt=stored.get("gt"),
        )

    def to_cache(self) -> dict[str, Any]:
        """The plain dict the cache stores (the current format: :data:`RECORD_KEYS`; the
        detector's own classes and plain types only, so any importer reads it)."""
        return {
            "format": CACHE_FORMAT,
            "imu": self.imu,
            "t_contact_s": self.t_contact_s,
            "stranded": self.stranded,
            "cleared": self.cleared,
            "motor_on_s": self.motor_on_s,
            "motor_off_s": self.motor_off_s,
            "drive_s": self.drive_s,
            "run_up_m": self.run_up_m,
            "perturbation": self.perturbation,
            "ridge_scale": self.ridge_scale,
            "gt": self.gt,
        }

    @classmethod
    def from_file(cls, path: str | os.PathLike[str], *, ground_truth: bool = True) -> TrialRecord:
        """The record of a simulated trial's MCAP file: its metadata (summary, parameters)
        and, when ``ground_truth``, its ground-truth topics; the IMU trace is not read
        (read it with :func:`detector.io.read_trace`, as a real recording is read).

        Raises:
            NoTrialMetadata: the file has no ``paddysim.trial`` metadata.
        """
        p = Path(path)
        meta = read_trial_metadata(p)
        if "summary" not in meta:
            raise NoTrialMetadata(f"{p}: no paddysim.trial metadata (not a simulated trial?)")
        summary, par = meta["summary"], meta.get("parameters", {})
        on, off = par.get("motor_on_s"), par.get("motor_off_s")
        return cls(
            height_mm=float(summary.get("height_mm", float("nan"))),
            seed=int(summary.get("seed", meta.get("seed", -1))),
            perturbed=bool(summary.get("perturbation")),
            imu=None,
            t_contact_s=summary.get("t_contact_s"),
            stranded=summary.get("stranded"),
            cleared=summary.get("cleared"),
            motor_on_s=None if on is None else float(on),
            motor_off_s=None if off is None else float(off),
            drive_s=None if on is None or off is None else float(off) - float(on),
            run_up_m=par.get("run_up_m"),
            perturbation=par.get("perturbation"),
            ridge_scale=par.get("ridge_scale"),
            gt=read_ground_truth(p) if ground_truth else None,
            parameters=par,
        )
