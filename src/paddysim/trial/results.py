"""Plain result types of a simulated trial: its summary and everything it produced.

Frames: world frame W (REP-103: X along the tank's travel direction, Y left, Z up,
origin on the bed surface at the robot's start line). Units SI.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from detector.trace import ImuTrace
from paddysim.physics.ground_truth import GroundTruthSeries


@dataclass(frozen=True, kw_only=True)
class TrialSummary:
    """Outcome of one trial (what the CLI's ``--json`` and a sweep's manifest report).

    Attributes:
        height_mm: ridge height, mm (user-facing unit).
        seed: the trial's seed.
        status: "ok" or "failed".
        error: failure reason ("" when ok).
        t_contact_s: first time the robot-ridge normal force exceeds the contact
            threshold, s from trial start, or None when there was no contact.
        stranded: forward progress below the stranding threshold over the last
            window of motor-on time.
        cleared: the robot's rear passed the ridge's far face.
        duration_s: simulated duration, s.
        wall_s: wall-clock time of the simulation, s.
        peak_ridge_force_n: largest robot-ridge normal force, N.
        ridge_deformation_mm: largest permanent (plastic) cell displacement after the
            trial, mm; 0 without a ridge.
        ridge_volume_displaced_cm3: sum over cells of plastic displacement x cell
            footprint, cm^3 (a measure of compaction and bulldozing).
        mean_speed_before_contact_mps: mean forward speed while driving before contact
            (or over the whole motor-on time without contact), m/s.
        file: the MCAP file written, or "" when none.
        perturbation: the perturbed-physics draws of the trial as a JSON object
            (:class:`paddysim.physics.perturbation.Perturbation` fields), or "" for nominal physics.
        run_up_mm: the trial's run-up, front of the robot to the ridge's near face, mm
            (drawn or fixed; None when not recorded: records made before it was).
    """

    height_mm: float
    seed: int
    status: str = "ok"
    error: str = ""
    t_contact_s: float | None = None
    stranded: bool = False
    cleared: bool = False
    duration_s: float = 0.0
    wall_s: float = 0.0
    peak_ridge_force_n: float = 0.0
    ridge_deformation_mm: float = 0.0
    ridge_volume_displaced_cm3: float = 0.0
    mean_speed_before_contact_mps: float = float("nan")
    file: str = ""
    perturbation: str = ""
    run_up_mm: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (NaN becomes None)."""
        out = asdict(self)
        for key, value in out.items():
            if isinstance(value, float) and not np.isfinite(value):
                out[key] = None
        return out


@dataclass(frozen=True, kw_only=True)
class TrialResult:
    """Everything one trial produced."""

    imu: ImuTrace
    ground_truth: GroundTruthSeries
    summary: TrialSummary
    parameters: dict[str, Any] = field(default_factory=dict)
