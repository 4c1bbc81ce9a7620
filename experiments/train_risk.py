"""Train, choose and score the stranding-risk model (issue 9 item 1); write the profile's
``risk`` section, the held-out table and the reliability diagram.

1. Simulate (cached under ``--cache``, :mod:`paddysim.trial.cache`, the tuning script's
   cache: the physics fingerprint, the trial configuration and the seed) the splits of
   :mod:`paddysim.evaluation.risk_trials`: training, validation and test trials at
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
import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from detector.decision import Detection
from detector.fileio import atomic_path
from detector.pipeline import DEFAULT_ONLINE_METHOD
from detector.profiles import PROFILE_DIR, load_profile
from detector.risk import FEATURE_NAMES, RiskFeatureParams, RiskModel
from detector.stats import fit_platt, reliability
from paddysim.evaluation.risk_trials import (
    KNOWN_BY_S,
    MIN_KNOWN,
    PERTURBED_OFFSET,
    SEED_BASE,
    TEST_HEIGHTS_MM,
    TRAIN_HEIGHTS_MM,
    VAL_HEIGHTS_MM,
    contact_offset,
    detections,
    detector_signature,
    fit_risk_model,
    matched,
    risk_scores,
    run_trials,
    trial_jobs,
    verify_cache,
)
from paddysim.evaluation.risk_trials import RiskRows as Rows
from paddysim.evaluation.risk_trials import risk_rows as rows
from paddysim.physics.runup import RUN_UP_BANDS_M
from paddysim.trial.cache import CACHE_DIR
from paddysim.trial.provenance import git_head, physics_fingerprint

REPO = Path(__file__).resolve().parents[1]
OUT_DIR = REPO / "experiments" / "results" / "risk"
#: The trial cache (git-ignored; :mod:`paddysim.trial.cache`: keyed on the physics
#: fingerprint, the configuration and the seed, so stale trials of other physics are never
#: read); ``--verify`` re-simulates the first cached trial of each split and fails if it
#: differs.
DEFAULT_CACHE = REPO / CACHE_DIR

HORIZONS_S = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3)  # s after the offset contact time
L2_GRID = (0.1, 1.0, 10.0, 30.0)


def fit_model(train: Rows, horizon_s: float, offset_s: float, l2: float) -> RiskModel:
    """L2 logistic regression on standardised training features."""
    return fit_risk_model(train.X, train.y, FEATURE_NAMES, horizon_s, offset_s, l2)


def predict(model: RiskModel, r: Rows) -> np.ndarray:
    """p_stranded for every row."""
    return np.array([model.probability(x) for x in r.X])


def scores(r: Rows, p: np.ndarray, sel: np.ndarray | None = None) -> dict[str, Any]:
    """AUC, Brier, AUC at 50 mm, fraction known by contact + 1 s (of trials with contact)."""
    sel = np.ones(len(r.y), dtype=bool) if sel is None else sel
    return risk_scores(r.y[sel], p[sel], r.h[sel], r.t_risk_after_contact[sel])


def figure(r: Rows, p: np.ndarray, path: Path, title: str) -> None:
    """Reliability diagram (nominal / perturbed) and p_stranded against height."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.6))
    ax.plot([0, 1], [0, 1], color="0.6", lw=1, ls="--", label="perfect calibration")
    for name, sel, c in (("nominal", ~r.perturbed, "C0"), ("perturbed", r.perturbed, "C3")):
        rb = reliability(r.y[sel], p[sel], bins=5)
        ok = rb.count > 0
        ax.plot(rb.mean_p[ok], rb.frequency[ok], "o-", color=c, label=f"{name} (n={sel.sum()})")
        for mp, fr, n in zip(rb.mean_p[ok], rb.frequency[ok], rb.count[ok], strict=True):
            ax.annotate(str(n), (mp, fr), textcoords="offset points", xytext=(4, -10), fontsize=7)
    ax.set_xlabel("forecast p_stranded (bin mean)")
    ax.set_ylabel("observed stranding frequency")
    ax.set_xlim(0, 1)
    ax.set_ylim(-0.02, 1.02)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title("reliability (held-out, 5 bins; numbers = trials)")
    rng = np.random.default_rng(0)  # horizontal jitter of the dots only
    jit = rng.uniform(-0.6, 0.6, size=len(p))
    for val, mk, lab in ((0.0, "o", "crossed"), (1.0, "x", "stranded")):
        sel = r.y == val
        bx.scatter(
            r.h[sel] + jit[sel],
            p[sel],
            marker=mk,
            s=18,
            label=lab,
            c=np.where(r.perturbed[sel], "C3", "C0"),
        )
    bx.set_xlabel("ridge height, mm (blue nominal, red perturbed)")
    bx.set_ylabel("p_stranded")
    bx.set_ylim(-0.02, 1.02)
    bx.legend(fontsize=8)
    bx.set_title("estimate per held-out trial")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)


def table_md(res: dict[str, Any]) -> str:
    """The held-out table in Markdown."""
    lines = [
        "| physics | trials with contact | estimates | stranded | ROC AUC | Brier | AUC at 50 mm "
        "(n, stranded) | known by contact + 1.0 s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in ("nominal", "perturbed", "all"):
        s = res[name]
        lines.append(
            f"| {name} | {s['n_trials']} | {s['n_estimates']} | {s['stranded']} | "
            f"{s['auc']:.3f} | {s['brier']:.3f} | {s['auc_50mm']:.3f} ({s['n_50mm']}, "
            f"{s['stranded_50mm']}) | {s['known_by_1s']}/{s['n_trials']} = "
            f"{s['known_by_1s'] / max(s['n_trials'], 1):.2f} |"
        )
    return "\n".join(lines) + "\n"


def height_table_md(r: Rows, p: np.ndarray) -> str:
    """Per height: estimates, stranded, mean and range of p_stranded (nominal / perturbed)."""
    lines = [
        "| height mm | physics | estimates | stranded | mean p_stranded | min-max |",
        "|---|---|---|---|---|---|",
    ]
    for h in sorted(set(r.h.tolist())):
        for name, pert in (("nominal", False), ("perturbed", True)):
            sel = (r.h == h) & (r.perturbed == pert)
            if not sel.any():
                continue
            lines.append(
                f"| {h:g} | {name} | {int(sel.sum())} | {int(r.y[sel].sum())} | "
                f"{p[sel].mean():.2f} | {p[sel].min():.2f}-{p[sel].max():.2f} |"
            )
    return "\n".join(lines) + "\n"


def run_up_table_md(r: Rows, p: np.ndarray) -> str:
    """Per run-up band: estimates, stranded, ROC AUC and Brier (nominal and perturbed)."""
    lines = [
        "| run-up band | estimates | stranded | ROC AUC | Brier |",
        "|---|---|---|---|---|",
    ]
    for name, (lo, hi) in RUN_UP_BANDS_M.items():
        sel = (r.run_up >= lo) & (r.run_up <= hi)
        if not sel.any():
            continue
        s = scores(r, p, sel)
        lines.append(
            f"| {name} {lo:.2f}-{hi:.2f} m | {s['n_estimates']} | {s['stranded']} | "
            f"{s['auc']:.3f} | {s['brier']:.3f} |"
        )
    return "\n".join(lines) + "\n"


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
        jobs = [j for j in trial_jobs(split) if not (args.no_perturb and j.perturbed)]
        trials = run_trials(jobs, args.cache, args.workers, split)
        if args.verify:
            verify_cache(trials)
        return trials

    def match(trials: list[dict[str, Any]], desc: str) -> list[Detection | None]:
        return [matched(t, detections(t, args.method, profile)) for t in tqdm(trials, desc=desc)]

    train, val = load("train"), load("val")
    d_train, d_val = match(train, "detect train"), match(val, "detect val")
    best: tuple[float, RiskModel, Rows] | None = None
    grid: list[dict[str, Any]] = []
    offset = round(contact_offset(train, d_train), 3)
    print(f"contact offset (median true - detected contact, training): {offset:+.3f} s")
    for horizon in HORIZONS_S:
        if horizon + offset > RiskFeatureParams().max_horizon_s:
            continue
        r_tr, r_va = (
            rows(train, d_train, horizon, offset, FEATURE_NAMES),
            rows(val, d_val, horizon, offset, FEATURE_NAMES),
        )
        known = float(np.mean(r_va.t_risk_after_contact <= KNOWN_BY_S + 1e-9)) * (
            len(r_va.y) / max(r_va.n_trials, 1)
        )
        for l2 in L2_GRID:
            m = fit_model(r_tr, horizon, offset, l2)
            p = predict(m, r_va)
            s = scores(r_va, p)
            obj = s["auc"] - s["brier"]
            grid.append({"horizon_s": horizon, "l2": l2, "known": known, **s})
            print(
                f"  horizon {horizon:.1f} s, l2 {l2:g}: val AUC {s['auc']:.3f} Brier "
                f"{s['brier']:.3f} known {known:.2f}"
            )
            if known >= MIN_KNOWN and (best is None or obj > best[0]):
                best = (obj, m, r_va)
    if best is None:
        raise SystemExit(
            "train_risk: no horizon gives an estimate by contact + 1 s in 90 % of validation trials"
        )
    _, model, r_va = best
    logits = np.array([model.logit(x) for x in r_va.X])
    a, b = fit_platt(logits, r_va.y)
    model = replace(model, platt_a=a, platt_b=b)
    n_tr = rows(train, d_train, model.horizon_s, offset, FEATURE_NAMES)
    print(
        f"chosen: horizon {model.horizon_s} s, Platt a={a:.3f} b={b:.3f}; "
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
        d_te = match(test, "detect test")
        r_te = rows(test, d_te, model.horizon_s, offset, FEATURE_NAMES)
        p = predict(model, r_te)
        held: dict[str, Any] = {}
        for name, sel in (
            ("nominal", ~r_te.perturbed),
            ("perturbed", r_te.perturbed),
            ("all", np.ones(len(r_te.y), dtype=bool)),
        ):
            s = scores(r_te, p, sel)
            n_with_contact = sum(
                1
                for t in test
                if t["t_contact_s"] is not None
                and (name == "all" or t["job"].perturbed == (name == "perturbed"))
            )
            held[name] = {**s, "n_trials": n_with_contact}
        held["trials"] = len(test)
        held["seeds"] = f"{SEED_BASE['test']}.. (+{PERTURBED_OFFSET} perturbed)"
        held["heights_mm"] = list(TEST_HEIGHTS_MM)
        provenance["heldout"] = held
        out_dir = args.out_dir
        out_dir.mkdir(parents=True, exist_ok=True)
        md = table_md(held) + "\n" + height_table_md(r_te, p) + "\n" + run_up_table_md(r_te, p)
        print(md)
        with atomic_path(out_dir / "heldout.md") as tmp:
            tmp.write_text(md)
        figure(
            r_te,
            p,
            out_dir / "reliability.png",
            f"stranding risk at t_c + {model.horizon_s:.1f} s, detector '{args.method}', "
            f"held-out seeds {held['seeds']}, drawn run-ups",
        )
        per_trial = [
            {
                "height_mm": float(h),
                "perturbed": bool(q),
                "stranded": bool(y),
                "p": float(pp),
                "t_risk_after_contact_s": float(la),
            }
            for h, q, y, pp, la in zip(
                r_te.h, r_te.perturbed, r_te.y, p, r_te.t_risk_after_contact, strict=True
            )
        ]
        with atomic_path(out_dir / "heldout.json") as tmp:
            doc = {"summary": held, "validation_grid": grid, "trials": per_trial}
            tmp.write_text(json.dumps(doc, indent=1) + "\n")
    model = replace(model, provenance={k: v for k, v in provenance.items() if k != "grid"})
    args.out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.out_dir / "risk_model.json") as tmp:
        tmp.write_text(json.dumps(model.to_dict(), indent=2, sort_keys=True) + "\n")
    if not args.no_write_profile:
        path = PROFILE_DIR / f"{args.profile}.json"
        data = json.loads(path.read_text())
        data["risk"] = model.to_dict()  # only the risk section is this script's
        with atomic_path(path) as tmp:
            tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
        print(f"wrote the risk section of {path}")
    print(f"done in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
