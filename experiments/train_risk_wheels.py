"""Fit, choose and score the detector's wheel-channel outputs: the
stranding-risk model with wheel features (profile section ``risk_wheels``), beside the
IMU-only model (``risk``, unchanged), and the stranded-now rule (section ``stranded``).

Trials: those of experiments/train_risk.py (same cache, same seeds: training
14750-14879 / 19750-19879, validation 24750-24821 / 29750-29821, each with the wheel
channels), and its test block 34750-34849 / 39750-39849 (seed registry ``risk_test``),
scored once after every choice was made.

1. The online detector (``--method``; default: the profile's online default for
   recordings with wheel channels, ``wheel-logistic`` when the profile has it) runs on
   every trial; its hit (the scorer's rule) anchors the features, as in train_risk.py
   (same contact offset: the median timing bias on the training trials).
2. Risk: for each feature set (wheels only; IMU + wheels), horizon and L2 penalty, fit on
   the training trials, score on validation (AUC - Brier among the horizons known by
   contact + 1 s in >= 90 % of the validation trials); Platt on validation.
3. Stranded now: a grid of the rule's thresholds (detector.assessment.stranded) on the training
   trials, objective = detected within 4 s of the ground-truth stranding time minus 3 x
   false alarms per crossing trial; the best 40 are compared on validation by the same
   objective.  The clock null: "stranded" at a fixed
   delay after the detected contact (the delay with the most training hits).
4. Test block: both risk models (AUC, Brier, 40-60 mm, nominal / perturbed) and the
   stranded-now rule with its clock null; writes ``--out-dir`` (default
   experiments/results/risk_wheels/) and the profile's ``risk_wheels`` and ``stranded``
   sections (only those keys).  ``--test-blocks risk wheel`` also scores the wheel-aware
   detector's fresh block (``wheel_detector_test_*``, its 40-60 mm trials); ``--figure``
   draws the reliability diagram of the wheel model on the last test block.

The procedure is :mod:`paddysim.studies.risk_wheels`.

    python experiments/train_risk_wheels.py [--workers 2] [--cache DIR] [--no-write-profile]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from detector.fileio import atomic_path
from detector.pipeline import default_method
from detector.profiles import load_profile
from paddysim.studies import risk_trials as tr
from paddysim.studies.risk_wheels import (
    FA_WEIGHT,
    N_TO_VALIDATION,
    base_stranded_params,
    choose_risk_wheels,
    choose_stranded,
    clock_delay,
    detections_cached,
    feature_rows,
    heldout_risk,
    heldout_stranded,
    in_range,
    plot_reliability,
    predict,
    prepare,
    reliability,
    risk_table_md,
    stranded_table_md,
    write_profile_sections,
)
from paddysim.trial.cache import CACHE_DIR
from paddysim.trial.provenance import git_head, physics_fingerprint

REPO = Path(__file__).resolve().parents[1]
OUT_DIR = REPO / "experiments" / "results" / "risk_wheels"


def _test_trials(block: str, args: argparse.Namespace) -> list[dict[str, Any]]:
    """The trials of a test block as the risk study's records (with their ``job``)."""
    if block == "risk":
        return tr.run_trials(tr.trial_jobs("test"), args.cache, args.workers, "test")
    from paddysim.studies.tuning.trials import trial_config, wheel_test_specs
    from paddysim.trial.cache import open_cache
    from paddysim.trial.provenance import cache_fingerprints

    cache = open_cache(args.cache, cache_fingerprints())
    out = []
    for spec in wheel_test_specs():
        record = cache.trial(trial_config(spec), spec.seed, tr.RISK_RECORD_KEYS)
        job = tr.Job("test", spec.height_mm, spec.seed, spec.perturbed)
        out.append({**record, "job": job})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cache", type=Path, default=REPO / CACHE_DIR)
    ap.add_argument("--profile", default="paddysim")
    ap.add_argument("--no-write-profile", action="store_true")
    ap.add_argument("--out-dir", type=Path, default=OUT_DIR)
    ap.add_argument("--skip-test", action="store_true", help="train and validate only")
    ap.add_argument("--method", default=None, help="the online detector the features anchor on")
    ap.add_argument(
        "--test-blocks",
        nargs="+",
        choices=("risk", "wheel"),
        default=["risk"],
        help="test blocks: risk (risk_test_*), wheel (wheel_detector_test_*, 40-60 mm)",
    )
    ap.add_argument("--figure", type=Path, default=None, help="reliability diagram (PNG)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    profile = load_profile(args.profile)
    method = args.method or default_method("online", has_wheels=True, profile=profile)
    print(f"detector: {method}")
    split_data = {}
    for split in ("train", "val"):
        trials = tr.run_trials(tr.trial_jobs(split), args.cache, args.workers, split)
        dets = detections_cached(trials, profile, args.cache, split, method)
        split_data[split] = (trials, dets)
    train, d_train = split_data["train"]
    val, d_val = split_data["val"]
    offset = round(tr.contact_offset(train, d_train), 3)
    print(f"contact offset {offset:+.3f} s")
    wmodel, set_name, grid = choose_risk_wheels(train, d_train, val, d_val, offset)

    base = base_stranded_params(train)
    prepared_train = prepare(train, base)
    sparams, o_tr, o_va = choose_stranded(train, val, base, prepared_train, prepare(val, base))
    clock_best = clock_delay(train, d_train, prepared_train[1])

    provenance: dict[str, Any] = {
        "script": "experiments/train_risk_wheels.py",
        "git_head": git_head(REPO),
        "physics_fingerprint": physics_fingerprint(),
        "detector_method": method,
        "detector_signature": tr.detector_signature(profile, method),
        "train_seeds": f"{tr.SEED_BASE['train']}.. (+{tr.PERTURBED_OFFSET} perturbed)",
        "validation_seeds": f"{tr.SEED_BASE['val']}.. (+{tr.PERTURBED_OFFSET} perturbed)",
    }
    result: dict[str, Any] = {
        "validation_grid": grid,
        "stranded_train": o_tr,
        "stranded_val": o_va,
        "clock_delay_s": clock_best,
    }
    if not args.skip_test:
        md, curves = "", {}
        for block in args.test_blocks:
            trials = _test_trials(block, args)
            test = [t for t in trials if in_range(t)]
            d_te = detections_cached(test, profile, args.cache, f"test_{block}", method)
            d_imu = detections_cached(test, profile, args.cache, f"test_{block}", "logistic")
            # each model on the contact times it is deployed with: the new wheel model on
            # ``method``'s, the IMU-only model and the previous wheel model on logistic's
            runs = {
                f"wheels (risk_wheels, {method} contact)": (wmodel, d_te),
                "wheels, previous (risk_wheels, logistic contact)": (profile.risk_wheels, d_imu),
                "IMU only (risk, logistic contact)": (profile.risk, d_imu),
            }
            held_risk: dict[str, Any] = {}
            curves = {}
            for name, (model, dets) in runs.items():
                if model is None:
                    continue
                held_risk.update(heldout_risk(test, dets, {name: model}))
                off = model.features.contact_offset_s
                rows = feature_rows(test, dets, model.horizon_s, off)
                curves[name] = reliability(predict(model, rows), rows["y"])
            held_str = heldout_stranded(test, d_te, base, sparams, clock_best)
            seeds = f"{min(t['job'].seed for t in test)}-{max(t['job'].seed for t in test)}"
            md += f"\nTest block {block} (seeds {seeds}, 40-60 mm):\n\n"
            md += risk_table_md(held_risk) + "\n" + stranded_table_md(held_str)
            result[f"heldout_{block}"] = {
                "seeds": seeds,
                "risk": held_risk,
                "stranded": held_str,
                "reliability": curves,
            }
            # the risk study's block under the key the earlier rounds used
            provenance["heldout" if block == "risk" else f"heldout_{block}"] = {
                "seeds": seeds,
                "risk_wheels": held_risk[f"wheels (risk_wheels, {method} contact)"],
                "risk": held_risk.get("IMU only (risk, logistic contact)"),
                "stranded": held_str["stranded now (rule)"],
            }
        print(md)
        args.out_dir.mkdir(parents=True, exist_ok=True)
        with atomic_path(args.out_dir / "heldout.md") as tmp:
            tmp.write_text(md)
        if args.figure is not None and curves:
            title = f"p_stranded on test block {args.test_blocks[-1]} (40-60 mm), {method}"
            print(f"wrote {plot_reliability(curves, args.figure, title)}")
    args.out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.out_dir / "result.json") as tmp:
        tmp.write_text(json.dumps(result, indent=1, default=str) + "\n")
    wmodel = replace(
        wmodel,
        provenance={
            **provenance,
            "feature_set": set_name,
            "selection": "max validation AUC - Brier over set x "
            "horizon x l2, >= 90 % known by contact + 1 s; Platt "
            "on validation",
        },
    )
    sparams = replace(
        sparams,
        provenance={
            **provenance,
            "train": o_tr,
            "validation": o_va,
            "selection": f"best {N_TO_VALIDATION} of the grid on "
            f"training by detected - {FA_WEIGHT} x FA per "
            "crossing trial, the best of them on validation",
        },
    )
    if not args.no_write_profile:
        path = write_profile_sections(args.profile, wmodel, sparams)
        print(f"wrote the risk_wheels and stranded sections of {path}")
    print(f"done in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
