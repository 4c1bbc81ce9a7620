"""The paper's Fig. 4 and Fig. 5 from simulated trials: IMU signals per ridge height.

One row per ridge height (one trial each), three columns: X', Y', Z' specific force
(Fig. 4, m/s^2) or the pitch (Y'), roll (X') and yaw (Z') rates (Fig. 5, rad/s), against
time (s from the first sample), with the motor start and stop (dashed, as the paper's
two edge lines) and the simulator's true contact time (solid, the paper's centre line,
which it determined visually).  PNGs written atomically (Agg canvas, no pyplot state).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from detector.decision import motor_edges
from detector.fileio import atomic_path
from detector.trace import MOTOR_ON_LEVEL, ImuTrace

#: Figure width per column and height per row, inches; resolution, dots per inch.
COLUMN_WIDTH_IN, ROW_HEIGHT_IN, DPI = 3.6, 1.6, 90
#: Columns of Fig. 4 and Fig. 5: (title, signal, axis index) in the paper's order.
FIG4_COLUMNS = (("X'", "accel", 0), ("Y'", "accel", 1), ("Z'", "accel", 2))
FIG5_COLUMNS = (("pitch (Y')", "gyro", 1), ("roll (X')", "gyro", 0), ("yaw (Z')", "gyro", 2))
UNITS = {"accel": "m/s$^2$", "gyro": "rad/s"}
#: Subplot margins and gaps, fractions of the figure.
MARGINS = {"left": 0.06, "right": 0.99, "bottom": 0.06, "top": 0.93, "wspace": 0.18, "hspace": 0.12}


@dataclass(frozen=True, kw_only=True)
class TraceRow:
    """One row of the figure: a trial's trace, its label and its true contact time (s)."""

    label: str
    trace: ImuTrace
    t_contact_s: float | None


def motor_start_stop(trace: ImuTrace) -> tuple[float | None, float | None]:
    """The first motor start and the last motor stop of ``trace``, s (None if absent)."""
    if trace.motor is None:
        return None, None
    edges = motor_edges(trace.t, trace.motor)
    idx = np.clip(np.searchsorted(trace.t, edges), 0, trace.n - 1)
    on = [float(e) for e, k in zip(edges, idx, strict=True) if trace.motor[k] > MOTOR_ON_LEVEL]
    off = [float(e) for e, k in zip(edges, idx, strict=True) if trace.motor[k] <= MOTOR_ON_LEVEL]
    return (on[0] if on else None), (off[-1] if off else None)


def plot_imu_grid(
    rows: Sequence[TraceRow],
    out_path: str | os.PathLike[str],
    *,
    columns: Sequence[tuple[str, str, int]],
    title: str,
) -> Path:
    """Write a rows x 3 grid of IMU signals (``columns``: FIG4_COLUMNS or FIG5_COLUMNS)."""
    fig = Figure(
        figsize=(COLUMN_WIDTH_IN * len(columns), ROW_HEIGHT_IN * max(len(rows), 1) + 0.6),
        dpi=DPI,
    )
    fig.subplots_adjust(**MARGINS)  # fixed margins: a constrained layout costs seconds
    axes = np.atleast_2d(fig.subplots(len(rows), len(columns), sharex=True, squeeze=False))
    for r, row in enumerate(rows):
        on, off = motor_start_stop(row.trace)
        for c, (name, signal, axis) in enumerate(columns):
            ax = axes[r, c]
            ax.plot(row.trace.t, getattr(row.trace, signal)[:, axis], lw=0.6, color="tab:blue")
            for t_edge in (on, off):
                if t_edge is not None:
                    ax.axvline(t_edge, color="k", ls="--", lw=0.8)
            if row.t_contact_s is not None:
                ax.axvline(row.t_contact_s, color="tab:red", lw=1.0)
            ax.tick_params(labelsize=7)
            if r == 0:
                ax.set_title(f"{name} ({UNITS[signal]})", fontsize=9)
            if c == 0:
                ax.set_ylabel(row.label, fontsize=8)
            if r == len(rows) - 1:
                ax.set_xlabel("time (s)", fontsize=8)
    fig.suptitle(f"{title}: motor start/stop dashed, true contact red", fontsize=10)
    with atomic_path(out_path) as tmp:
        fig.savefig(tmp, format="png")
    return Path(out_path)
