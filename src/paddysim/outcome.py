"""Ground-truth outcome of a trial: contact time, stranding, clearing, ridge deformation.

Definitions (../shared/design/model.md sec. 2):
* contact time t_c: the first time the robot-ridge normal force (sum over contacts)
  exceeds ``contact_threshold`` (0.05 N);
* stranded: forward progress of base_link under ``strand_progress`` (10 mm) over the last
  ``strand_window`` (2 s) of motor-on time, after a ridge contact (without a contact a
  stall is not a stranding on the ridge).  Progress is the difference of the mean x over
  the last and the first ``progress_average`` (0.5 s) of the window, so a stuck robot
  rocking on its lobes (+-8 mm at 1.3 Hz) does not read as moving;
* cleared: the robot's rear has passed the ridge's far face by the end of the trial.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from paddysim.results import GroundTruthSeries
from paddysim.ridge import RidgeLayout


@dataclass(frozen=True, kw_only=True)
class OutcomeParams:
    """Thresholds of the ground-truth definitions [design notes sec. 2]."""

    contact_threshold: float = 0.05  # N
    strand_progress: float = 0.010  # m
    strand_window: float = 2.0  # s
    robot_rear_offset: float = 0.1825  # m, base_link origin to the rear float's stern
    # s, the window's ends are averaged over this long: more than one lobe period (0.75 s
    # at 1.33 Hz would cancel the rocking exactly; 0.5 s keeps the window's ends apart) [est]
    progress_average: float = 0.5


@dataclass(frozen=True, kw_only=True)
class Outcome:
    """What happened in a trial (SI units; times from trial start)."""

    t_contact: float | None  # s
    stranded: bool
    cleared: bool
    peak_ridge_force: float  # N
    mean_speed_before_contact: float  # m/s


def trial_outcome(
    gt: GroundTruthSeries,
    ridge: RidgeLayout,
    motor_on: float,
    motor_off: float,
    params: OutcomeParams | None = None,
) -> Outcome:
    """Evaluate the ground-truth definitions on a recorded trial."""
    p = params if params is not None else OutcomeParams()
    t = gt.t
    touching = np.nonzero(gt.ridge_normal > p.contact_threshold)[0]
    t_contact = float(t[touching[0]]) if touching.size else None
    x = gt.pos[:, 0]
    end_drive = min(motor_off, float(t[-1]))
    start_window = max(motor_on, end_drive - p.strand_window)
    avg = min(p.progress_average, 0.5 * (end_drive - start_window))
    first = (t >= start_window) & (t < start_window + avg)
    last = (t > end_drive - avg) & (t <= end_drive)
    if first.any() and last.any():
        progress = float(x[last].mean() - x[first].mean())
    else:
        progress = 0.0
    stranded = bool(t_contact is not None and progress < p.strand_progress)
    cleared = bool(ridge.height > 0 and x[-1] - p.robot_rear_offset > ridge.x_far)
    drive_end = t_contact if t_contact is not None else end_drive
    sel = (t >= motor_on + 0.5) & (t < drive_end)
    if np.count_nonzero(sel) >= 2:
        ts, xs = t[sel], x[sel]
        speed = float((xs[-1] - xs[0]) / (ts[-1] - ts[0]))
    else:
        speed = float("nan")
    return Outcome(
        t_contact=t_contact,
        stranded=stranded,
        cleared=cleared,
        peak_ridge_force=float(gt.ridge_normal.max()) if gt.ridge_normal.size else 0.0,
        mean_speed_before_contact=speed,
    )
