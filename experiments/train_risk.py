"""Train, choose and score the stranding-risk model; write the profile's ``risk``
section, the held-out table and the reliability diagram (the procedure:
:mod:`paddysim.studies.risk`).

1. Simulate (cached under ``--cache``, :mod:`paddysim.trial.cache`, the tuning script's
   cache: the physics fingerprint, the trial configuration and the seed) the splits of
   :mod:`paddysim.studies.risk_trials`: training, validation and test trials at
   30-70 mm, nominal and perturbed (``Randomization(perturb=True)``), each with its run-up
   drawn from ``RUN_UP_RANGE_M`` (issue 19), one seed per trial: training 10000-19999,
   validation 20000-29999, test 30000-39999, this round's seeds ``ROUND_OFFSET`` into each
   range (docs/risk.md).
2. Run the online collision detector (``--method``, default the best online method) on
   each trial and keep its hit (``paddysim.evaluation.metrics.match_detections``: the detection
   closest to the true contact within the scoring's hit window, [-0.25, +1.0] s); the
   risk features are computed at that detection.
3. Fit an L2 logistic regression on the standardised features of the training trials
   for each horizon and penalty of the grid; choose on the validation trials (ROC AUC
   minus Brier, among the horizons whose estimate is known by contact + 1.0 s in >= 90 %
   of validation trials); Platt-recalibrate on the validation trials.
4. Score the chosen model once on the test trials (40-60 mm; nominal, perturbed, all;
   AUC within 50 mm alone; fraction known by contact + 1.0 s) and write
   ``experiments/results/risk/{heldout.json,heldout.md,reliability.png}`` and the profile.

    python experiments/train_risk.py [--workers 2] [--method logistic|cusum|truth]
        [--no-write-profile]
"""

from __future__ import annotations

import argparse
import datetime as dt_module
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from detector.assessment.risk import FEATURE_NAMES
from detector.pipeline import DEFAULT_ONLINE_METHOD
from detector.profiles import load_profile
from paddysim.studies.risk import (
    calibrate,
    choose_model,
    heldout,
    load_split,
    match_all,
    write_heldout,
    write_model,
)
from paddysim.studies.risk_trials import (
    PERTURBED_OFFSET,
    SEED_BASE,
    TRAIN_HEIGHTS_MM,
    VAL_HEIGHTS_MM,
    contact_offset,
    detector_signature,
    risk_rows,
    run_trials,
    trial_jobs,
)
from paddysim.trial.cache import CACHE_DIR
from paddysim.trial.provenance import git_head, physics_fingerprint

REPO = Path(__file__).resolve().parents[1]
OUT_DIR = REPO / "experiments" / "results" / "risk"
#: The trial cache (git-ignored; :mod:`paddysim.trial.cache`: keyed on the physics
#: fingerprint, the configuration and the seed, so stale trials of other physics are never
#: read); ``--verify`` re-simulates the first cached trial of each split and fails if it
#: differs.
DEFAULT_CACHE = REPO / CACHE_DIR


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--method",
        default=DEFAULT_ONLINE_METHOD,
        help="online detector whose detections the model is trained and scored on "
        "('truth' = true contact + 0.1 s jitter)",
    )
    ap.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    ap.add_argument("--profile", default="paddysim")
    ap.add_argument("--no-write-profile", action="store_true")
    ap.add_argument("--out-dir", type=Path, default=OUT_DIR, help="held-out table and figure")
    ap.add_argument(
        "--verify", action="store_true", help="re-simulate one cached trial per split and compare"
    )
    ap.add_argument("--no-perturb", action="store_true", help="nominal trials only (development)")
    ap.add_argument("--skip-test", action="store_true", help="train and validate only")
    ap.add_argument(
        "--report-on",
        choices=("test", "val"),
        default="test",
        help="split of the final table ('val' to try the reporting without the test seeds)",
    )
    ap.add_argument(
        "--simulate-only",
        action="store_true",
        help="only fill the trial cache (training, validation, test); no detector, no fit",
    )
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    if args.simulate_only:
        for split in ("train", "val", "test"):
            jobs = [j for j in trial_jobs(split) if not (args.no_perturb and j.perturbed)]
            run_trials(jobs, args.cache, args.workers, split)  # outcomes not looked at
        print(f"cache {args.cache} filled in {time.perf_counter() - t0:.0f} s")
        return 0
    profile = load_profile(args.profile)

    def load(split: str) -> list[dict[str, Any]]:
        return load_split(
            split, args.cache, args.workers, no_perturb=args.no_perturb, verify=args.verify
        )

    train, val = load("train"), load("val")
    d_train = match_all(train, args.method, profile, "detect train")
    d_val = match_all(val, args.method, profile, "detect val")
    offset = round(contact_offset(train, d_train), 3)
    print(f"contact offset (median true - detected contact, training): {offset:+.3f} s")
    model, r_va, grid = choose_model(train, d_train, val, d_val, offset)
    model = calibrate(model, r_va)
    n_tr = risk_rows(train, d_train, model.horizon_s, offset, FEATURE_NAMES)
    print(
        f"chosen: horizon {model.horizon_s} s, Platt a={model.platt_a:.3f} "
        f"b={model.platt_b:.3f}; "
        f"coef {dict(zip(FEATURE_NAMES, np.round(model.coef, 3), strict=True))}"
    )
    provenance: dict[str, Any] = {
        "script": "experiments/train_risk.py",
        "date": dt_module.datetime.now(dt_module.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "git_head": git_head(REPO),
        "physics_fingerprint": physics_fingerprint(),
        "detector_method": args.method,
        "detector_signature": detector_signature(profile, args.method),
        "train": {
            "seeds": f"{SEED_BASE['train']}.. (+{PERTURBED_OFFSET} perturbed)",
            "heights_mm": list(TRAIN_HEIGHTS_MM),
            "trials": len(train),
            "estimates": len(n_tr.y),
            "stranded": int(n_tr.y.sum()),
        },
        "validation": {
            "seeds": f"{SEED_BASE['val']}.. (+{PERTURBED_OFFSET} perturbed)",
            "heights_mm": list(VAL_HEIGHTS_MM),
            "trials": len(val),
            "estimates": len(r_va.y),
        },
        "perturbed": not args.no_perturb,
        "selection": "max validation AUC - Brier over horizon x l2 with >= 90 % known by "
        "contact + 1 s; Platt on validation",
        "grid": grid,
    }
    if not args.skip_test:
        test = load(args.report_on)
        d_te = match_all(test, args.method, profile, "detect test")
        held, r_te, p = heldout(test, d_te, model, offset)
        provenance["heldout"] = held
        title = (
            f"stranding risk at t_c + {model.horizon_s:.1f} s, detector '{args.method}', "
            f"held-out seeds {held['seeds']}, drawn run-ups"
        )
        print(write_heldout(args.out_dir, held, r_te, p, grid, title))
    model = replace(model, provenance={k: v for k, v in provenance.items() if k != "grid"})
    write_model(model, args.out_dir, None if args.no_write_profile else args.profile)
    print(f"done in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
