"""Information bound of the stranding-risk estimate: how well can the outcome be predicted
at all from what is known within a second (or two) of the ridge contact?

The procedure is :mod:`paddysim.studies.risk_bound` (statistics in :mod:`detector.stats`).

On the cached training + validation trials of ``experiments/train_risk.py`` only (seeds
10000-29999; the test seeds are not read), scored on the 40-60 mm trials (the issue's
range), nominal and perturbed, every score cross-validated where anything is fitted
(nested: the L2 penalty is chosen inside each outer training fold):

(a) the true ridge height alone (a perfect height sensor; AUC needs no fit, the Brier
    score uses a CV logistic fit of the height);
(b) the height + the drawn ridge strength (per-seed ``ridge_scale`` x the perturbation's
    ridge strength), then + every scene and perturbation draw (damping scale, lateral
    offset, heading, wheel phase, bed, water, motor speed, ...), linear and quadratic;
(c) ground-truth kinematics in [t_contact, t_contact + h] (base pitch, forward progress
    and velocity, heave, ridge normal and net force, wheel loads) for h = 0.5 ... 2.0 s;
(d) the IMU features of ``detector.assessment.risk`` anchored on the true contact time, same h
    (linear and quadratic);
(e) a flexible classifier on the raw IMU window: L2 logistic regression on the
    standardised, 10 Hz-averaged window [t_c - 1 s, t_c + h] of all six IMU channels (and
    the window + the features of (d)).

Writes ``experiments/results/risk_bound/{bound.json,bound.md,bound.png}``.

    python experiments/risk_bound.py [--repeats 2] [--folds 10]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from paddysim.studies.risk_bound import (
    SCORED_MM,
    feature_sets,
    load_trials,
    merge_docs,
    per_height_rates,
    score_sets,
    write_report,
)
from paddysim.trial.cache import CACHE_DIR

REPO = Path(__file__).resolve().parents[1]
OUT_DIR = REPO / "experiments" / "results" / "risk_bound"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", type=Path, default=REPO / CACHE_DIR)
    ap.add_argument("--repeats", type=int, default=2, help="outer CV repetitions")
    ap.add_argument("--folds", type=int, default=10)
    ap.add_argument("--seed", type=int, default=7, help="seed of the fold assignment")
    ap.add_argument("--out-dir", type=Path, default=OUT_DIR)
    ap.add_argument(
        "--only", nargs="+", default=None, help="score only the sets whose label starts so"
    )
    ap.add_argument(
        "--merge",
        type=Path,
        nargs="+",
        default=None,
        help="only combine these bound.json files (runs of disjoint --only sets) into --out-dir",
    )
    args = ap.parse_args(argv)
    if args.merge:
        return merge(args.merge, args.out_dir)
    t0, c0 = time.perf_counter(), time.process_time()
    trials = load_trials(args.cache)
    y = np.array([float(t["stranded"]) for t in trials])
    h_mm = np.array([t["job"].height_mm for t in trials])
    pert = np.array([t["job"].perturbed for t in trials])
    scored = (h_mm >= SCORED_MM[0] - 1e-9) & (h_mm <= SCORED_MM[1] + 1e-9)
    print(
        f"{len(trials)} trials with contact (train + val), {int(scored.sum())} at 40-60 mm "
        f"({int(y[scored].sum())} stranded)"
    )
    sets = feature_sets(trials, h_mm)
    rng = np.random.default_rng(args.seed)
    results = score_sets(
        sets, y, h_mm, pert, scored, rng, repeats=args.repeats, folds=args.folds, only=args.only
    )
    per_height, in_sample_brier = per_height_rates(y, h_mm, pert, scored)
    doc: dict[str, Any] = {
        "trials": len(trials),
        "scored_trials_40_60mm": int(scored.sum()),
        "stranded_40_60mm": int(y[scored].sum()),
        "seeds": "training 10000-19999 + validation 20000-29999 (cached trials of train_risk.py)",
        "cv": f"nested, {args.folds}-fold outer x {args.repeats} repeats, inner 5-fold L2 choice",
        "height_rate_brier_in_sample": in_sample_brier,
        "per_height": per_height,
        "results": results,
        "cpu_s": time.process_time() - c0,
        "wall_s": time.perf_counter() - t0,
    }
    print(write_report(doc, args.out_dir))
    print(f"done in {doc['wall_s']:.0f} s wall, {doc['cpu_s']:.0f} s CPU")
    return 0


def merge(paths: list[Path], out_dir: Path) -> int:
    """Combine the bound.json of runs on disjoint sets (same trials) into one report."""
    doc = merge_docs([json.loads(Path(p).read_text()) for p in paths])
    print(write_report(doc, out_dir))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
