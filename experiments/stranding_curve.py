"""The stranding curve: stranded fraction vs ridge height on a fine grid, with many seeds.

    python3 experiments/stranding_curve.py                       # 0..80 mm every 5 mm, 8 seeds
    python3 experiments/stranding_curve.py --step 10 --trials 4 --out experiments/results/quick

Writes ``OUT/stranding_curve.csv`` (one row per height: trials, stranded, cleared, fraction,
mean t_c, mean speed, mean X' visibility ratio) and ``OUT/stranding_curve.png`` (the curve
with the paper's observations), both atomically, and prints the table.  Seeds are the
sweep's (``paddysim.sweep.plan.trial_seed(seed, height_mm, index)``); two worker processes.

The X' visibility ratio is :func:`paddysim.evaluation.visibility.collision_visibility`.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from detector.fileio import atomic_path
from paddysim.evaluation.visibility import collision_visibility
from paddysim.paper import PAPER_OUTCOMES


@dataclass(frozen=True, kw_only=True)
class CurveRow:
    """One height of the stranding curve."""

    height_mm: float
    trials: int
    stranded: int
    cleared: int
    mean_t_contact_s: float
    mean_speed_mps: float
    mean_visibility_x: float

    @property
    def fraction(self) -> float:
        """Stranded fraction, 0..1."""
        return self.stranded / self.trials


def _one(
    job: tuple[float, int, float, str | None],
) -> tuple[float, bool, bool, float, float, float]:
    from paddysim.physics import scene as scene_module
    from paddysim.physics.trial_config import TrialConfig
    from paddysim.trial.run import run_trial

    height_mm, seed, duration, models = job
    if models:  # a variant scene.xml/robot.xml (calibration experiments only)
        scene_module.SCENE_XML = Path(models) / "scene.xml"
    r = run_trial(TrialConfig(height_m=height_mm / 1e3, duration_s=duration), seed)
    s = r.summary
    vis = collision_visibility(r.imu, s.t_contact_s)
    return (
        height_mm,
        s.stranded,
        s.cleared,
        float("nan") if s.t_contact_s is None else s.t_contact_s,
        s.mean_speed_before_contact_mps,
        float("nan") if vis is None else vis.ratios[0],
    )


def stranding_curve(
    heights_mm: list[float],
    trials: int,
    *,
    seed: int = 0,
    duration_s: float = 18.0,
    workers: int = 2,
    models: str | None = None,
) -> list[CurveRow]:
    """Run ``trials`` default-parameter trials per height (mm) and tabulate the outcomes."""
    from paddysim.sweep.plan import trial_seed

    jobs = [
        (h, trial_seed(seed, h, i), duration_s, models)
        for h in heights_mm
        for i in range(1, trials + 1)
    ]
    with ProcessPoolExecutor(workers) as ex:
        res = list(ex.map(_one, jobs))
    rows = []
    for h in heights_mm:
        rs = [r for r in res if r[0] == h]
        rows.append(
            CurveRow(
                height_mm=h,
                trials=len(rs),
                stranded=sum(r[1] for r in rs),
                cleared=sum(r[2] for r in rs),
                mean_t_contact_s=_nanmean([r[3] for r in rs]),
                mean_speed_mps=_nanmean([r[4] for r in rs]),
                mean_visibility_x=_nanmean([r[5] for r in rs]),
            )
        )
    return rows


def _nanmean(values: list[float]) -> float:
    arr = np.asarray(values, dtype=float)
    return float(np.mean(arr[np.isfinite(arr)])) if np.isfinite(arr).any() else float("nan")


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
