"""The held-out figure: detection rate and median latency per height of the main rows,
nominal and perturbed."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from detector.fileio import atomic_path

FIGURE_ROWS = (
    "logistic/paul/online",
    "cusum/paul/online",
    "paper/paul/online",
    "paper/paul/offline",
    "paper-gyro/paul/offline",
)


def plot_held_out(scores: dict[str, dict], path: Path) -> Path:
    """Detection rate and median latency per height of the main rows, nominal and
    perturbed (from the profile's held-out scores, ``MethodScore.to_dict()`` form)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 6.5), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    width = 0.8 / len(FIGURE_ROWS)
    for col, cond in enumerate(("nominal", "perturbed")):
        for i, row in enumerate(FIGURE_ROWS):
            sc = scores.get(f"{row}/{cond}")
            if sc is None:
                continue
            hs = sorted((float(h), v) for h, v in sc["heights"].items() if float(h) > 0)
            x = np.arange(len(hs)) + (i - (len(FIGURE_ROWS) - 1) / 2) * width
            rate = [v["detection_rate"] or 0.0 for _, v in hs]
            lat = [
                np.nan if v["latency_median_s"] is None else v["latency_median_s"] for _, v in hs
            ]
            method, _, mode = row.split("/")
            label = f"{method} {mode}"
            axes[0, col].bar(x, rate, width, label=label)
            axes[1, col].bar(x, lat, width, label=label)
            axes[1, col].set_xticks(np.arange(len(hs)), [f"{h:g} mm" for h, _ in hs])
        axes[0, col].axhline(0.95, color="k", lw=0.8, ls="--")
        axes[1, col].axhline(0.5, color="k", lw=0.8, ls="--")
        fa = ", ".join(
            f"{r.split('/')[0]} {scores[f'{r}/{cond}']['false_alarms_per_trial']:.2f}"
            for r in FIGURE_ROWS
            if f"{r}/{cond}" in scores
        )
        axes[0, col].set_title(
            f"held-out test trials, {cond} physics\nFA/trial: {fa}", fontsize="medium"
        )
        axes[0, col].set_ylabel("detection rate ([-0.25, +1.0] s)")
        axes[1, col].set_ylabel("median decision latency after contact (s)")
        axes[1, col].set_yscale("log")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, [lb.split(" (")[0] for lb in labels], loc="outside lower center", ncols=4)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=90)
    return path
