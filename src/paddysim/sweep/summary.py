"""Outcome table and figure of a sweep: stranding per ridge height, beside the paper's.

Heights in mm and speeds in mm/s here (user-facing); the manifest's rows carry SI
values otherwise (times in s, speeds in m/s).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from detector.fileio import atomic_path
from detector.stats import wilson_interval
from paddysim.paper import PAPER_OUTCOMES
from paddysim.sweep.manifest import ManifestRow

#: Confidence level of the stranding-fraction intervals (Wilson score interval).
CONFIDENCE = 0.95
MM_PER_M = 1000.0
#: Figure size, inches, and resolution, dots per inch.
FIGURE_SIZE_IN = (6.4, 4.0)
FIGURE_DPI = 120
#: Horizontal offset between the simulated and the paper's markers, mm (readability).
MARKER_OFFSET_MM = 0.6


@dataclass(frozen=True, kw_only=True)
class HeightOutcome:
    """Outcomes at one ridge height.

    Attributes:
        height_mm: ridge height, mm.
        trials: trials in the manifest at this height.
        ok: trials that ran to the end.
        failed: trials that failed (excluded from the counts below).
        stranded: ok trials that stranded.
        cleared: ok trials whose robot cleared the ridge.
        mean_t_contact_s: mean contact time over ok trials with contact, s (NaN if none).
        mean_speed_mps: mean forward speed before contact over ok trials, m/s (NaN if none).
        paper: the paper's (stranded, trials) at this height, or None.
    """

    height_mm: float
    trials: int
    ok: int
    failed: int
    stranded: int
    cleared: int
    mean_t_contact_s: float
    mean_speed_mps: float
    paper: tuple[int, int] | None

    @property
    def stranded_fraction(self) -> float:
        """Stranded / ok (NaN without ok trials)."""
        return self.stranded / self.ok if self.ok else float("nan")


def _nanmean(values: list[float]) -> float:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.mean(finite)) if finite else float("nan")


def outcome_table(rows: Iterable[ManifestRow]) -> list[HeightOutcome]:
    """Group manifest rows by height (ascending) into per-height outcomes."""
    by_height: dict[float, list[ManifestRow]] = {}
    for row in rows:
        by_height.setdefault(row.summary.height_mm, []).append(row)
    out = []
    for height in sorted(by_height):
        group = by_height[height]
        ok = [r.summary for r in group if r.summary.status == "ok"]
        out.append(
            HeightOutcome(
                height_mm=height,
                trials=len(group),
                ok=len(ok),
                failed=len(group) - len(ok),
                stranded=sum(s.stranded for s in ok),
                cleared=sum(s.cleared for s in ok),
                mean_t_contact_s=_nanmean([s.t_contact_s for s in ok]),
                mean_speed_mps=_nanmean([s.mean_speed_before_contact_mps for s in ok]),
                paper=PAPER_OUTCOMES.get(height),
            )
        )
    return out


def _cell(value: float, fmt: str) -> str:
    return "-" if not math.isfinite(value) else format(value, fmt)


def format_table(outcomes: Iterable[HeightOutcome]) -> str:
    """The outcome table as fixed-width text (heights mm, times s, speeds mm/s)."""
    header = (
        "height_mm",
        "trials",
        "ok",
        "failed",
        "stranded",
        "cleared",
        "mean_t_contact_s",
        "mean_speed_mm_s",
        "paper_stranded",
    )
    lines = [header]
    for o in outcomes:
        paper = "n/r" if o.paper is None else f"{o.paper[0]}/{o.paper[1]}"
        lines.append(
            (
                f"{o.height_mm:g}",
                str(o.trials),
                str(o.ok),
                str(o.failed),
                f"{o.stranded}/{o.ok}",
                f"{o.cleared}/{o.ok}",
                _cell(o.mean_t_contact_s, ".2f"),
                _cell(o.mean_speed_mps * MM_PER_M, ".1f"),
                paper,
            )
        )
    widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
    return "\n".join(
        "  ".join(cell.rjust(w) for cell, w in zip(line, widths, strict=True)) for line in lines
    )


def plot_outcomes(outcomes: list[HeightOutcome], path: str | os.PathLike[str]) -> None:
    """Write the stranding fraction vs height, simulated and the paper's, as a PNG.

    Simulated fractions carry Wilson 95 % intervals; written atomically (Agg backend).
    """
    fig = Figure(figsize=FIGURE_SIZE_IN)
    ax = fig.add_subplot()
    sim = [o for o in outcomes if o.ok]
    if sim:
        h = np.array([o.height_mm for o in sim])
        f = np.array([o.stranded_fraction for o in sim])
        ci = np.array([wilson_interval(o.stranded, o.ok, confidence=CONFIDENCE) for o in sim])
        ax.errorbar(
            h - MARKER_OFFSET_MM,
            f,
            yerr=np.vstack((f - ci[:, 0], ci[:, 1] - f)),
            fmt="o",
            capsize=3,
            label=f"simulation ({int(CONFIDENCE * 100)} % Wilson interval)",
        )
        for o in sim:
            ax.annotate(
                f"{o.stranded}/{o.ok}",
                (o.height_mm - MARKER_OFFSET_MM, o.stranded_fraction),
                textcoords="offset points",
                xytext=(-22, 4),
                fontsize=8,
            )
    paper = [(h, k, n) for h, obs in PAPER_OUTCOMES.items() if obs is not None for k, n in [obs]]
    ax.plot(
        [h + MARKER_OFFSET_MM for h, _, _ in paper],
        [k / n for _, k, n in paper],
        "s",
        mfc="none",
        label="paper (tank experiment)",
    )
    for h, k, n in paper:
        ax.annotate(
            f"{k}/{n}",
            (h + MARKER_OFFSET_MM, k / n),
            textcoords="offset points",
            xytext=(4, -10),
            fontsize=8,
        )
    ax.set_xlabel("ridge height (mm)")
    ax.set_ylabel("stranded fraction")
    ax.set_ylim(-0.05, 1.1)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title("Stranding vs ridge height (55 mm not reported in the paper)", fontsize=9)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=FIGURE_DPI)
