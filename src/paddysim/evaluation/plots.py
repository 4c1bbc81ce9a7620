"""Figure of detector scores: timing error and detection rate against ridge height, per
method, and (when stranding-risk estimates exist) their reliability diagram."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from detector.fileio import atomic_path
from paddysim.evaluation.metrics import TrialScore
from paddysim.evaluation.risk_scoring import reliability

#: Width of one panel and the figure's height, inches; resolution, dots per inch.
PANEL_WIDTH_IN, HEIGHT_IN, DPI = 5.0, 4.0, 100


def _rated(scores: Sequence[TrialScore]) -> list[TrialScore]:
    return [s for s in scores if s.p_stranded is not None and s.stranded is not None]


def _reliability_panel(ax: Axes, per_trial: Mapping[str, Sequence[TrialScore]]) -> None:
    """Observed stranded fraction against the mean p_stranded per bin, per method."""
    ax.plot([0.0, 1.0], [0.0, 1.0], color="k", lw=0.8, ls="--", label="perfectly calibrated")
    for method, scores in per_trial.items():
        rated = _rated(scores)
        if not rated:
            continue
        bins = [
            b
            for b in reliability([bool(s.stranded) for s in rated], [s.p_stranded for s in rated])  # type: ignore[misc]
            if b.n
        ]
        ax.plot(
            [b.mean_p for b in bins],
            [b.observed for b in bins],
            marker="o",
            label=f"{method} ({len(rated)} hits)",
        )
        for b in bins:
            ax.annotate(str(b.n), (b.mean_p, b.observed), fontsize=7, xytext=(3, 3),
                        textcoords="offset points")  # fmt: skip
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("predicted p_stranded (bin mean)")
    ax.set_ylabel("observed stranded fraction")
    ax.set_title("stranding risk: reliability (trials per bin)")
    ax.legend(fontsize=7)


def plot_scores(
    per_trial: Mapping[str, Sequence[TrialScore]], out_path: str | Path, *, title: str = ""
) -> Path:
    """Timing error (s) and detection rate per height, one colour per method; a third
    panel, the risk reliability diagram, when any hit carries a risk estimate."""
    with_risk = any(_rated(v) for v in per_trial.values())
    panels = 3 if with_risk else 2
    fig = Figure(figsize=(PANEL_WIDTH_IN * panels, HEIGHT_IN), dpi=DPI)
    axes = fig.subplots(1, panels)
    ax_err, ax_rate = axes[0], axes[1]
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
    if with_risk:
        _reliability_panel(axes[2], per_trial)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(out_path) as tmp:
        fig.savefig(tmp, format="png")
    return Path(out_path)
