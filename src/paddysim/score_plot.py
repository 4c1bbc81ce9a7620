"""Figure of detector scores: timing error and latency against ridge height, per method."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from detector.fileio import atomic_path
from paddysim.scoring import TrialScore


def plot_scores(
    per_trial: Mapping[str, Sequence[TrialScore]], out_path: str | Path, *, title: str = ""
) -> Path:
    """Two panels: timing error (s) and detection rate per height, one colour per method."""
    fig = Figure(figsize=(10, 4), dpi=100)
    ax_err, ax_rate = fig.subplots(1, 2)
    for k, (method, scores) in enumerate(per_trial.items()):
        hits = [s for s in scores if s.hit]
        jitter = (k - (len(per_trial) - 1) / 2) * 0.6
        ax_err.scatter(
            [s.height_mm + jitter for s in hits],
            [s.timing_error_s for s in hits],
            s=14,
            label=method,
        )
        heights = sorted({s.height_mm for s in scores if s.t_contact_s is not None})
        rates = [
            np.mean([s.hit for s in scores if s.height_mm == h and s.t_contact_s is not None])
            for h in heights
        ]
        ax_rate.plot(heights, rates, marker="o", label=method)
    ax_err.axhline(0.0, color="k", lw=0.8)
    ax_err.set_xlabel("ridge height (mm)")
    ax_err.set_ylabel("estimated - true contact time (s)")
    ax_err.set_title("timing error of hits")
    ax_rate.set_xlabel("ridge height (mm)")
    ax_rate.set_ylabel("detection rate")
    ax_rate.set_ylim(-0.05, 1.05)
    ax_rate.set_title("detection rate (trials with contact)")
    ax_rate.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(out_path) as tmp:
        fig.savefig(tmp, format="png")
    return Path(out_path)
