"""Train, choose and score the stranding-risk model (the profile's ``risk`` section).

The steps: the trials of :mod:`paddysim.studies.risk_trials` (cached), the online
detector's hit on each (:func:`~paddysim.studies.risk_trials.matched`), an L2 logistic
regression on the standardised risk features of the training trials per horizon and
penalty (:func:`choose_model`: chosen on the validation trials by ROC AUC minus Brier,
among the horizons whose estimate is known by contact + 1.0 s in >= 90 % of validation
trials), Platt recalibration on the validation trials (:func:`calibrate`), one score on
the held-out trials (:func:`heldout`) and the held-out report (:func:`write_heldout`).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from detector.assessment.risk import FEATURE_NAMES, RiskFeatureParams, RiskModel
from detector.decision import Detection
from detector.fileio import atomic_path
from detector.profiles import PROFILE_DIR
from detector.stats import fit_platt, reliability
from paddysim.markdown import md_table
from paddysim.physics.runup import RUN_UP_BANDS_M
from paddysim.studies.risk_trials import (
    KNOWN_BY_S,
    PERTURBED_OFFSET,
    SEED_BASE,
    TEST_HEIGHTS_MM,
    choose_known,
    detections,
    fit_risk_model,
    matched,
    risk_rows,
    risk_scores,
    run_trials,
    trial_jobs,
    verify_cache,
)
from paddysim.studies.risk_trials import RiskRows as Rows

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


# -- the steps ----------------------------------------------------------------------------


def load_split(
    split: str, cache: Path, workers: int, *, no_perturb: bool = False, verify: bool = False
) -> list[dict[str, Any]]:
    """The trials of ``split`` (nominal only when ``no_perturb``), from the cache or
    simulated; ``verify`` re-simulates the first and compares (SystemExit on a change)."""
    jobs = [j for j in trial_jobs(split) if not (no_perturb and j.perturbed)]
    trials = run_trials(jobs, cache, workers, split)
    if verify:
        verify_cache(trials)
    return trials


def match_all(
    trials: list[dict[str, Any]], method: str, profile: Any, desc: str
) -> list[Detection | None]:
    """The hit of ``method`` on every trial (None: no hit), with progress."""
    return [matched(t, detections(t, method, profile)) for t in tqdm(trials, desc=desc)]


def choose_model(
    train: list[dict[str, Any]],
    d_train: list[Detection | None],
    val: list[dict[str, Any]],
    d_val: list[Detection | None],
    offset: float,
) -> tuple[RiskModel, Rows, list[dict[str, Any]]]:
    """The best (horizon, l2) of the grid by validation AUC - Brier among the horizons
    known by contact + 1 s in >= MIN_KNOWN of the validation trials (or, when none is,
    among those known most often: :func:`choose_known`): (its model, the
    validation rows at its horizon, every grid point's validation scores)."""
    candidates: list[tuple[float, float, tuple[RiskModel, Rows]]] = []
    grid: list[dict[str, Any]] = []
    for horizon in HORIZONS_S:
        if horizon + offset > RiskFeatureParams().max_horizon_s:
            continue
        r_tr, r_va = (
            risk_rows(train, d_train, horizon, offset, FEATURE_NAMES),
            risk_rows(val, d_val, horizon, offset, FEATURE_NAMES),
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
            candidates.append((known, obj, (m, r_va)))
    model, r_va = choose_known(candidates, "train_risk")
    return model, r_va, grid


def calibrate(model: RiskModel, r_va: Rows) -> RiskModel:
    """``model`` with Platt's a, b fitted on its validation logits."""
    logits = np.array([model.logit(x) for x in r_va.X])
    a, b = fit_platt(logits, r_va.y)
    return replace(model, platt_a=a, platt_b=b)


def heldout(
    test: list[dict[str, Any]], d_te: list[Detection | None], model: RiskModel, offset: float
) -> tuple[dict[str, Any], Rows, np.ndarray]:
    """The held-out summary (nominal, perturbed, all; the trials, seeds and heights), the
    held-out rows and their p_stranded."""
    r_te = risk_rows(test, d_te, model.horizon_s, offset, FEATURE_NAMES)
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
    return held, r_te, p


def write_heldout(
    out_dir: Path,
    held: dict[str, Any],
    r_te: Rows,
    p: np.ndarray,
    grid: list[dict[str, Any]],
    title: str,
) -> str:
    """Write ``heldout.md``, ``reliability.png`` (titled ``title``) and ``heldout.json``
    (the summary, the validation grid, every held-out trial); returns the Markdown."""
    out_dir.mkdir(parents=True, exist_ok=True)
    md = table_md(held) + "\n" + height_table_md(r_te, p) + "\n" + run_up_table_md(r_te, p)
    with atomic_path(out_dir / "heldout.md") as tmp:
        tmp.write_text(md)
    figure(r_te, p, out_dir / "reliability.png", title)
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
    return md


def write_model(model: RiskModel, out_dir: Path, profile: str | None) -> None:
    """Write ``risk_model.json`` into ``out_dir`` and, unless ``profile`` is None, the
    ``risk`` section (only that) of the named profile."""
    out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_path(out_dir / "risk_model.json") as tmp:
        tmp.write_text(json.dumps(model.to_dict(), indent=2, sort_keys=True) + "\n")
    if profile is not None:
        path = PROFILE_DIR / f"{profile}.json"
        data = json.loads(path.read_text())
        data["risk"] = model.to_dict()  # only the risk section is this study's
        with atomic_path(path) as tmp:
            tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
        print(f"wrote the risk section of {path}")


# -- reports ------------------------------------------------------------------------------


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


#: The held-out risk tables' score columns (after the physics, or the model and physics).
SCORE_HEADER = (
    "trials with contact",
    "estimates",
    "stranded",
    "ROC AUC",
    "Brier",
    "AUC at 50 mm (n, stranded)",
    "known by contact + 1.0 s",
)


def score_cells(s: dict[str, Any]) -> list[str]:
    """The :data:`SCORE_HEADER` cells of one held-out score record."""
    return [
        str(s["n_trials"]),
        str(s["n_estimates"]),
        str(s["stranded"]),
        f"{s['auc']:.3f}",
        f"{s['brier']:.3f}",
        f"{s['auc_50mm']:.3f} ({s['n_50mm']}, {s['stranded_50mm']})",
        f"{s['known_by_1s']}/{s['n_trials']} = {s['known_by_1s'] / max(s['n_trials'], 1):.2f}",
    ]


def table_md(res: dict[str, Any]) -> str:
    """The held-out table in Markdown."""
    rows = [[name, *score_cells(res[name])] for name in ("nominal", "perturbed", "all")]
    return md_table(("physics", *SCORE_HEADER), rows) + "\n"


def height_table_md(r: Rows, p: np.ndarray) -> str:
    """Per height: estimates, stranded, mean and range of p_stranded (nominal / perturbed)."""
    rows = []
    for h in sorted(set(r.h.tolist())):
        for name, pert in (("nominal", False), ("perturbed", True)):
            sel = (r.h == h) & (r.perturbed == pert)
            if not sel.any():
                continue
            rows.append(
                [
                    f"{h:g}",
                    name,
                    str(int(sel.sum())),
                    str(int(r.y[sel].sum())),
                    f"{p[sel].mean():.2f}",
                    f"{p[sel].min():.2f}-{p[sel].max():.2f}",
                ]
            )
    header = ("height mm", "physics", "estimates", "stranded", "mean p_stranded", "min-max")
    return md_table(header, rows) + "\n"


def run_up_table_md(r: Rows, p: np.ndarray) -> str:
    """Per run-up band: estimates, stranded, ROC AUC and Brier (nominal and perturbed)."""
    rows = []
    for name, (lo, hi) in RUN_UP_BANDS_M.items():
        sel = (r.run_up >= lo) & (r.run_up <= hi)
        if not sel.any():
            continue
        s = scores(r, p, sel)
        rows.append(
            [
                f"{name} {lo:.2f}-{hi:.2f} m",
                str(s["n_estimates"]),
                str(s["stranded"]),
                f"{s['auc']:.3f}",
                f"{s['brier']:.3f}",
            ]
        )
    header = ("run-up band", "estimates", "stranded", "ROC AUC", "Brier")
    return md_table(header, rows) + "\n"
