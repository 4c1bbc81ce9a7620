"""The stranding curve: stranded fraction vs ridge height on a fine grid, with many seeds.

    python3 experiments/stranding_curve.py                       # 0..80 mm every 5 mm, 8 seeds
    python3 experiments/stranding_curve.py --step 10 --trials 4 --out experiments/results/quick

Writes ``OUT/stranding_curve.csv`` (one row per height: trials, stranded, cleared, fraction,
mean t_c, mean speed, mean X' visibility ratio) and ``OUT/stranding_curve.png`` (the curve
with the paper's observations), both atomically, and prints the table.  Seeds are the
sweep's (``paddysim.sweep.plan.trial_seed(seed, height_mm, index)``); two worker processes.

The X' visibility ratio is :func:`paddysim.evaluation.visibility.collision_visibility`;
the curve is computed by :mod:`paddysim.studies.stranding_curve`.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import sys
from pathlib import Path

import numpy as np

from detector.fileio import atomic_path
from paddysim.paper import PAPER_OUTCOMES
from paddysim.studies.stranding_curve import CurveRow, stranding_curve


def write_csv(rows: list[CurveRow], path: Path) -> None:
    """The curve as CSV (heights mm, speeds mm/s), written atomically."""
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(
            [
                "height_mm",
                "trials",
                "stranded",
                "cleared",
                "fraction",
                "mean_t_contact_s",
                "mean_speed_mm_s",
                "mean_visibility_x",
            ]
        )
        for r in rows:
            w.writerow(
                [
                    f"{r.height_mm:g}",
                    r.trials,
                    r.stranded,
                    r.cleared,
                    f"{r.fraction:.3f}",
                    f"{r.mean_t_contact_s:.3f}",
                    f"{r.mean_speed_mps * 1e3:.1f}",
                    f"{r.mean_visibility_x:.2f}",
                ]
            )


def write_png(rows: list[CurveRow], path: Path) -> None:
    """Stranded fraction vs height with the paper's observations, written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    h = [r.height_mm for r in rows]
    label = f"paddysim stranded ({rows[0].trials} seeds)"
    ax.plot(h, [r.fraction for r in rows], "o-", label=label)
    ax.plot(h, [r.cleared / r.trials for r in rows], "s--", alpha=0.6, label="paddysim cleared")
    observed = {h: obs for h, obs in PAPER_OUTCOMES.items() if obs is not None}
    ph = list(observed)
    ax.plot(ph, [s / n for s, n in observed.values()], "k^", ms=9, label="paper stranded")
    ax.set_xlabel("ridge height (mm)")
    ax.set_ylabel("fraction of trials")
    ax.set_ylim(-0.05, 1.05)
    ax.grid(alpha=0.3)
    ax.legend(loc="center left")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Run the curve; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max", type=float, default=80.0, help="largest height, mm")
    parser.add_argument("--step", type=float, default=5.0, help="height step, mm")
    parser.add_argument("--trials", type=int, default=8, help="seeds per height")
    parser.add_argument("--seed", type=int, default=0, help="sweep seed")
    parser.add_argument("--duration", type=float, default=18.0, help="s per trial")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="experiments/results/stranding_curve")
    parser.add_argument("--models", help="directory holding a variant scene.xml/robot.xml")
    args = parser.parse_args(argv)
    if args.step <= 0 or args.trials < 1 or not 0 < args.max <= 100:
        print("error: need step > 0, trials >= 1 and 0 < max <= 100 mm", file=sys.stderr)
        return 2
    heights = [float(h) for h in np.arange(0.0, args.max + 1e-9, args.step)]
    rows = stranding_curve(
        heights,
        args.trials,
        seed=args.seed,
        duration_s=args.duration,
        workers=args.workers,
        models=args.models,
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, out / "stranding_curve.csv")
    write_png(rows, out / "stranding_curve.png")
    print(" h_mm trials stranded cleared fraction  t_c_s  v_mm_s  visX")
    for r in rows:
        print(
            f"{r.height_mm:5g} {r.trials:6d} {r.stranded:8d} {r.cleared:7d} {r.fraction:8.2f}"
            f" {r.mean_t_contact_s:6.2f} {r.mean_speed_mps * 1e3:7.1f} {r.mean_visibility_x:5.2f}"
        )
    fractions = [r.fraction for r in rows]
    monotone = all(b >= a for a, b in itertools.pairwise(fractions))
    print(f"monotone non-decreasing: {monotone}; written to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
