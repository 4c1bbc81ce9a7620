"""Ground-truth outcome of a trial: contact time, stranding, clearing, ridge deformation.

Definitions (the project's; docs/model.md, "Ground truth"):
* contact time t_c: the first time the robot-ridge normal force (sum over contacts)
  exceeds ``contact_threshold`` (0.05 N);
* stranded: forward progress of base_link under ``strand_progress`` (10 mm) over the last
  ``strand_window`` (2 s) of motor-on time, after a ridge contact (without a contact a
  stall is not a stranding on the ridge).  Progress is the difference of the mean x over
  the last and the first ``progress_average`` (0.5 s) of the window, so a stuck robot
  rocking on its lobes (+-8 mm at 1.3 Hz) does not read as moving;
* cleared: the robot's rear has passed the ridge's far face by the end of the trial.

:func:`window_progress` and :func:`is_stranded` are the one stranding rule: the trial
outcome applies it once, to the window that ends when the motor stops;
:class:`StrandingWindow` applies it at every sample of a stream (the Gymnasium env).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from paddysim.physics.ground_truth import GroundTruthSeries
from paddysim.physics.ridge import RidgeLayout
from paddysim.physics.scene import ROBOT_REAR_OFFSET


@dataclass(frozen=True, kw_only=True)
class OutcomeParams:
    """Thresholds of the ground-truth definitions [design notes sec. 2]."""

    contact_threshold: float = 0.05  # N
    strand_progress: float = 0.010  # m
    strand_window: float = 2.0  # s
    robot_rear_offset: float = ROBOT_REAR_OFFSET  # m, base_link origin to the rear float's stern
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
    progress = window_progress(t, x, start_window, end_drive, p)
    stranded = is_stranded(t_contact is not None, progress, p)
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


def window_progress(
    t: NDArray[np.float64],
    x: NDArray[np.float64],
    start: float,
    end: float,
    params: OutcomeParams | None = None,
) -> float:
    """Forward progress (m) of x over the window [start, end] (s): the mean of x over the
    last ``progress_average`` s of the window minus its mean over the first (each at most
    half the window); 0 when either end holds no sample.

    Args:
        t: sample times, s (increasing).
        x: base-link world X at those times, m.
    """
    p = params if params is not None else OutcomeParams()
    avg = min(p.progress_average, 0.5 * (end - start))
    first = (t >= start) & (t < start + avg)
    last = (t > end - avg) & (t <= end)
    if not (first.any() and last.any()):
        return 0.0
    return float(x[last].mean() - x[first].mean())


def is_stranded(contacted: bool, progress: float, params: OutcomeParams | None = None) -> bool:
    """The stranding rule: a ridge contact at any time so far and ``progress`` (m, from
    :func:`window_progress` over the last ``strand_window`` of driving) under
    ``strand_progress``."""
    p = params if params is not None else OutcomeParams()
    return bool(contacted and progress < p.strand_progress)


class StrandingWindow:
    """The stranding rule on a stream of equally spaced samples (one :meth:`push` each).

    Keeps the last ``strand_window`` of (t, x); :meth:`push` returns whether the robot is
    stranded at this sample by :func:`is_stranded` over :func:`window_progress` of that
    window.  It is False until the window is full (``strand_window / dt`` samples since
    :meth:`clear`), like the trial outcome's window that starts at motor-on.
    """

    def __init__(self, dt: float, params: OutcomeParams | None = None) -> None:
        self.params = params if params is not None else OutcomeParams()
        self.dt = dt
        self.steps = max(1, round(self.params.strand_window / dt))
        self._t: deque[float] = deque(maxlen=self.steps + 1)
        self._x: deque[float] = deque(maxlen=self.steps + 1)
        self.contacted = False

    def clear(self, t: float, x: float) -> None:
        """Start a new window at time t (s) and position x (m); forget the contact."""
        self._t.clear()
        self._x.clear()
        self._t.append(t)
        self._x.append(x)
        self.contacted = False

    def push(self, t: float, x: float, touching: bool) -> bool:
        """Add a sample (t s, x m, touching the ridge now); True when stranded now."""
        self._t.append(t)
        self._x.append(x)
        self.contacted = self.contacted or touching
        if len(self._t) <= self.steps:
            return False
        ts, xs = np.fromiter(self._t, float), np.fromiter(self._x, float)
        progress = window_progress(ts, xs, ts[0], ts[-1], self.params)
        return is_stranded(self.contacted, progress, self.params)
