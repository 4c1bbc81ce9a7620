"""The information bound of the stranding-risk estimate: how well the outcome can be
predicted at all from what is known within a second (or two) of the ridge contact.

The trials are the cached training and validation trials of the risk model
(:mod:`paddysim.studies.risk_trials`; the test seeds are never read), scored on the
40-60 mm trials, nominal and perturbed, every fitted score nested-cross-validated
(:func:`detector.stats.nested_cv`).  The information sets, each a feature matrix per
horizon after the true contact (``None``: no horizon): (a) the true ridge height; (b) the
height + the drawn ridge strength, then + every scene and perturbation draw, linear and
quadratic; (c) ground-truth kinematics over [t_c, t_c + h]; (d) the IMU risk features of
:mod:`detector.assessment.risk` anchored on the true contact; (e) the raw IMU window, 10 Hz.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from detector.assessment.risk import RiskFeatureParams, risk_features
from detector.fileio import atomic_path
from detector.stats import bootstrap_ci, brier, nested_cv, quadratic_features, roc_auc
from paddysim.markdown import md_table
from paddysim.studies.risk_trials import run_trials, trial_jobs

HORIZONS_S = (0.5, 0.75, 1.0, 1.5, 2.0)  # s after the true contact
L2_GRID = (0.1, 1.0, 10.0, 100.0, 1000.0)
#: raw windows (60-180 features on ~400 trials separate the training folds: small
#: penalties only slow the fit down and are never chosen)
L2_GRID_RAW = (1.0, 10.0, 100.0, 1000.0, 10000.0)
SCORED_MM = (40.0, 60.0)  # the scored height range, mm (inclusive)
RAW_PRE_S = 1.0  # s of IMU before the contact in the raw window (e)
RAW_DECIMATE = 2  # 20 Hz IMU -> 10 Hz (mean of 2 samples)
AUC_TARGET, BRIER_TARGET = 0.90, 0.12

#: One information set: a feature matrix (trials, features) per horizon, s (None: static).
FeatureSets = dict[str, dict[float | None, np.ndarray]]


# -- data ----------------------------------------------------------------------------------


def scene_draws(seed: int) -> dict[str, float]:
    """The per-seed scene draws of the simulator's reset (default Randomization), from the
    same stream (``paddysim.physics.simulator.draw_scene``): ridge and damping scale, lateral offset
    (m), heading (rad), common wheel phase (rad) and left-right phase offset (rad)."""
    from paddysim.physics.params import Randomization
    from paddysim.physics.simulator import draw_scene, seed_streams

    d = draw_scene(Randomization(), seed_streams(seed)[0])
    return {
        "ridge_scale": d.ridge_scale,
        "damp_scale": d.damping_scale,
        "y0_m": d.lateral_offset,
        "yaw_rad": d.heading,
        "wheel_phase_rad": d.wheel_phase,
        "phase_offset_rad": d.wheel_phase_offset,
    }


NOMINAL_PERTURBATION = {
    "ridge_strength": 1.0,
    "bed_timeconst": 1.0,
    "bed_friction": 1.0,
    "water_depth_m": 0.05,
    "imu_roll_rad": 0.0,
    "imu_pitch_rad": 0.0,
    "motor_speed": 1.0,
    "imu_noise": 1.0,
}


def pitch_up(quat: np.ndarray) -> np.ndarray:
    """Nose-up pitch of the body X axis above the world horizontal, rad, from (w, x, y, z)."""
    w, x, y, z = (quat[:, i].astype(float) for i in range(4))
    fx = 1.0 - 2.0 * (y * y + z * z)  # world x of the body X axis
    fz = 2.0 * (x * z - w * y)  # world z of the body X axis
    return np.arctan2(fz, fx)


def gt_features(tr: dict[str, Any], h: float) -> np.ndarray:
    """Ground-truth kinematics over [t_c, t_c + h] (SI units), see GT_NAMES."""
    g = tr["gt"]
    t = g["t"]
    tc = tr["t_contact_s"]
    th = pitch_up(g["quat"])
    x = g["pos"][:, 0].astype(float)
    z = g["pos"][:, 2].astype(float)
    vx = g["linvel"][:, 0].astype(float)
    fn = g["ridge_normal"].astype(float)
    fr = g["ridge_force"].astype(float)
    load = g["wheel_load"].astype(float).sum(axis=1)
    pre = (t >= tc - 1.0) & (t < tc)
    win = (t >= tc) & (t <= tc + h + 1e-9)
    end = (t >= tc + h - 0.25) & (t <= tc + h + 1e-9)
    k_end = int(np.flatnonzero(win)[-1])
    k_c = int(np.flatnonzero(t >= tc)[0])
    return np.array(
        [
            th[end].mean() - th[pre].mean(),  # pitch rise at the end, rad
            th[win].max() - th[pre].mean(),  # peak pitch rise, rad
            x[k_end] - x[k_c],  # forward progress, m
            vx[end].mean(),  # forward velocity at the end, m/s
            vx[pre].mean(),  # approach speed, m/s
            z[end].mean() - z[pre].mean(),  # heave at the end, m
            fn[win].mean(),  # mean ridge normal force, N
            fn[end].mean(),  # ridge normal force at the end, N
            fr[win, 0].mean(),  # mean net ridge force along x (W), N
            fr[win, 2].mean(),  # mean net ridge force along z (W), N
            load[end].mean(),  # wheel load at the end, N
        ]
    )


GT_NAMES = (
    "pitch_rise_end",
    "pitch_rise_peak",
    "progress",
    "vx_end",
    "vx_pre",
    "heave_end",
    "ridge_normal_mean",
    "ridge_normal_end",
    "ridge_fx_mean",
    "ridge_fz_mean",
    "wheel_load_end",
)


def imu_features(tr: dict[str, Any], h: float) -> np.ndarray:
    """detector.assessment.risk's features anchored on the true contact, horizon h (the 1 s bound
    of RiskFeatureParams lifted to h for this experiment)."""
    p = RiskFeatureParams(horizon_s=h, max_horizon_s=max(h, 1.0))
    imu = tr["imu"]
    return risk_features(imu.t, imu.accel, imu.gyro, tr["t_contact_s"], p)


def raw_window(tr: dict[str, Any], h: float) -> np.ndarray:
    """All six IMU channels on [t_c - RAW_PRE_S, t_c + h], averaged to 10 Hz, flattened."""
    imu = tr["imu"]
    t = np.asarray(imu.t)
    tc = tr["t_contact_s"]
    k0 = int(np.searchsorted(t, tc - RAW_PRE_S))
    n = round((RAW_PRE_S + h) / imu.dt)
    n -= n % RAW_DECIMATE
    sig = np.column_stack([imu.accel, imu.gyro])[k0 : k0 + n]
    if sig.shape[0] < n:
        return np.full(n // RAW_DECIMATE * 6, np.nan)
    return sig.reshape(-1, RAW_DECIMATE, 6).mean(axis=1).ravel()


def load_trials(cache: Path) -> list[dict[str, Any]]:
    """The training and validation trials with a contact (never the test split), each
    with its ground truth (SystemExit when the cache has none)."""
    trials = []
    for split in ("train", "val"):  # never the test split
        trials += run_trials(trial_jobs(split), cache, 1, split)
    trials = [t for t in trials if t["t_contact_s"] is not None]
    for tr in trials:
        if "gt" not in tr:
            raise SystemExit("risk_bound: cache without ground truth: re-simulate (train_risk)")
    return trials


def draws_matrix(trials: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
    """(ridge strength per trial: the seed's ridge scale x the perturbation's strength;
    every scene and perturbation draw, the wheel phase as sin/cos of 8 x phase)."""
    draws = []
    for tr in trials:
        d = scene_draws(tr["job"].seed)
        if abs(d["ridge_scale"] - tr["ridge_scale"]) > 1e-12:
            raise SystemExit("risk_bound: scene draws do not reproduce the simulator's")
        pp = tr["perturbation"] or NOMINAL_PERTURBATION
        draws.append({**d, **{f"pert_{k}": float(pp[k]) for k in NOMINAL_PERTURBATION}})
    strength = np.array([d["ridge_scale"] * d["pert_ridge_strength"] for d in draws])
    all_draws = np.array(
        [
            [
                *(v for k, v in d.items() if k not in ("wheel_phase_rad",)),
                math.sin(8 * d["wheel_phase_rad"]),
                math.cos(8 * d["wheel_phase_rad"]),
            ]
            for d in draws
        ]
    )
    return strength, all_draws


def feature_sets(trials: list[dict[str, Any]], h_mm: np.ndarray) -> FeatureSets:
    """Every information set's feature matrix (see the module docstring)."""
    hm = h_mm * 1e-3
    strength, all_draws = draws_matrix(trials)
    sets: FeatureSets = {
        "(a) height": {None: hm[:, None]},
        "(b1) height + ridge strength": {None: np.column_stack([hm, strength])},
        "(b1q) height + ridge strength, quadratic": {
            None: quadratic_features(np.column_stack([hm, strength]))
        },
        "(b2) height + all scene/perturbation draws": {
            None: np.column_stack([hm, strength, all_draws])
        },
        "(b2q) height + all draws, quadratic": {
            None: quadratic_features(np.column_stack([hm, strength, all_draws]))
        },
    }
    per_trial: tuple[tuple[str, Callable[[dict[str, Any], float], np.ndarray] | None, bool], ...]
    per_trial = (
        ("(c) ground-truth kinematics", gt_features, False),
        ("(d) IMU risk features at true contact", imu_features, False),
        ("(dq) IMU risk features, quadratic", imu_features, True),
        ("(e) raw IMU window", raw_window, False),
        ("(e+d) raw IMU window + risk features", None, False),
    )
    for label, fn, quad in per_trial:
        sets[label] = {}
        for h in HORIZONS_S:
            if fn is None:
                X = np.column_stack(
                    [
                        sets["(e) raw IMU window"][h],
                        sets["(d) IMU risk features at true contact"][h],
                    ]
                )
            else:
                X = np.array([fn(tr, h) for tr in trials])
                if quad:
                    X = quadratic_features(np.nan_to_num(X))
            sets[label][h] = X
    sets["(c+a) ground truth + height + strength"] = {
        h: np.column_stack([sets["(c) ground-truth kinematics"][h], hm, strength])
        for h in HORIZONS_S
    }
    return sets


# -- scoring ------------------------------------------------------------------------------


def score_sets(
    sets: FeatureSets,
    y: np.ndarray,
    h_mm: np.ndarray,
    pert: np.ndarray,
    scored: np.ndarray,
    rng: np.random.Generator,
    *,
    repeats: int,
    folds: int,
    only: Sequence[str] | None = None,
) -> list[dict[str, Any]]:
    """One result row per (set, horizon) whose label starts with one of ``only`` (all by
    default): nested-CV AUC and Brier on the ``scored`` rows (mean of ``repeats``), by
    physics and at 50 mm, the bootstrap CI of the averaged forecast, the median penalty."""
    results: list[dict[str, Any]] = []
    jobs = [
        (lab, h)
        for lab, by_h in sets.items()
        for h in by_h
        if only is None or any(lab.startswith(o) for o in only)
    ]
    for lab, h in tqdm(jobs, desc="nested CV"):
        X = sets[lab][h]
        ok = np.all(np.isfinite(X), axis=1)
        X = np.where(np.isfinite(X), X, 0.0)
        aucs, briers, auc_n, auc_p, auc50, l2s = [], [], [], [], [], []
        p_all = np.zeros(len(y))
        for _ in range(repeats):
            grid = L2_GRID_RAW if "raw" in lab else L2_GRID
            p, chosen = nested_cv(X, y, scored, rng, folds, grid)
            p_all += p / repeats
            s = scored
            aucs.append(roc_auc(y[s], p[s]))
            briers.append(brier(y[s], p[s]))
            auc_n.append(roc_auc(y[s & ~pert], p[s & ~pert]))
            auc_p.append(roc_auc(y[s & pert], p[s & pert]))
            at50 = s & (h_mm == 50.0)
            auc50.append(roc_auc(y[at50], p[at50]))
            l2s += chosen
        raw_auc = roc_auc(y[scored], X[scored, 0]) if lab == "(a) height" else None
        lo, hi = bootstrap_ci(y[scored], p_all[scored], rng)
        row = {
            "set": lab,
            "horizon_s": h,
            "n_features": int(X.shape[1]),
            "undefined_rows": int((~ok).sum()),
            "auc": float(np.mean(aucs)),
            "auc_sd_repeats": float(np.std(aucs)),
            "auc_ci95": [lo, hi],
            "brier": float(np.mean(briers)),
            "auc_nominal": float(np.mean(auc_n)),
            "auc_perturbed": float(np.mean(auc_p)),
            "auc_50mm": float(np.mean(auc50)),
            "l2_median": float(np.median(l2s)),
        }
        if raw_auc is not None:
            row["auc_no_fit"] = raw_auc
        results.append(row)
        tqdm.write(
            f"{lab} h={h}: AUC {row['auc']:.3f} Brier {row['brier']:.3f} "
            f"(nominal {row['auc_nominal']:.3f}, perturbed {row['auc_perturbed']:.3f})"
        )
    return results


def per_height_rates(
    y: np.ndarray, h_mm: np.ndarray, pert: np.ndarray, scored: np.ndarray
) -> tuple[list[dict[str, Any]], float]:
    """Trials and stranded per scored height and physics, and the in-sample Brier score of
    the per-height stranding rate as the forecast (a perfect height sensor's best)."""
    per_height = []
    for hh in sorted(set(h_mm[scored].tolist())):
        for name, sel in (("nominal", ~pert), ("perturbed", pert)):
            m = scored & sel & (h_mm == hh)
            per_height.append(
                {"height_mm": hh, "physics": name, "n": int(m.sum()), "stranded": int(y[m].sum())}
            )
    rate = np.array([y[scored & (h_mm == hh)].mean() for hh in h_mm[scored]])
    return per_height, brier(y[scored], rate)


# -- reports ------------------------------------------------------------------------------


def write_report(doc: dict[str, Any], out_dir: Path) -> str:
    """Write ``bound.json``, ``bound.md`` and ``bound.png`` of ``doc`` into ``out_dir``;
    returns the Markdown."""
    out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_path(out_dir / "bound.json") as tmp:
        tmp.write_text(json.dumps(doc, indent=1) + "\n")
    md = bound_md(doc["results"], doc["per_height"], doc["height_rate_brier_in_sample"], doc)
    with atomic_path(out_dir / "bound.md") as tmp:
        tmp.write_text(md)
    figure(doc["results"], out_dir / "bound.png")
    return md


SET_ORDER = (
    "(a) height",
    "(b1) height + ridge strength",
    "(b1q) height + ridge strength, quadratic",
    "(b2) height + all scene/perturbation draws",
    "(b2q) height + all draws, quadratic",
    "(c) ground-truth kinematics",
    "(c+a) ground truth + height + strength",
    "(d) IMU risk features at true contact",
    "(dq) IMU risk features, quadratic",
    "(e) raw IMU window",
    "(e+d) raw IMU window + risk features",
)


def merge_docs(docs: list[dict[str, Any]]) -> dict[str, Any]:
    """One bound document from the documents of runs on disjoint sets of the same trials
    (SystemExit when their trials differ)."""
    doc = dict(docs[0])
    doc["results"] = [r for d in docs for r in d["results"]]
    doc["cpu_s"] = sum(d["cpu_s"] for d in docs)
    doc["wall_s"] = max(d["wall_s"] for d in docs)
    doc["merged_from"] = [d["cv"] for d in docs]
    for key in ("trials", "scored_trials_40_60mm", "stranded_40_60mm"):
        if any(d[key] != doc[key] for d in docs):
            raise SystemExit(f"risk_bound --merge: the runs differ in {key}")
    order = {lab: i for i, lab in enumerate(SET_ORDER)}
    doc["results"].sort(key=lambda r: (order.get(r["set"], 99), r["horizon_s"] or 0.0))
    return doc


def bound_md(
    results: list[dict[str, Any]],
    per_height: list[dict[str, Any]],
    in_sample_brier: float,
    doc: dict[str, Any],
) -> str:
    """The report in Markdown: the trials, the table of every set, the per-height rates."""
    rows = []
    for r in results:
        h = "-" if r["horizon_s"] is None else f"{r['horizon_s']:g}"
        extra = f" (no fit: {r['auc_no_fit']:.3f})" if "auc_no_fit" in r else ""
        rows.append(
            [
                r["set"],
                h,
                str(r["n_features"]),
                f"{r['auc']:.3f} ({r['auc_ci95'][0]:.2f}-{r['auc_ci95'][1]:.2f}){extra}",
                f"{r['brier']:.3f}",
                f"{r['auc_nominal']:.3f}",
                f"{r['auc_perturbed']:.3f}",
                f"{r['auc_50mm']:.3f}",
            ]
        )
    header = (
        "information",
        "horizon s",
        "features",
        "CV ROC AUC (95 % CI)",
        "Brier",
        "AUC nominal",
        "AUC perturbed",
        "AUC at 50 mm",
    )
    heights = [
        [f"{r['height_mm']:g}", r["physics"], str(r["n"]), str(r["stranded"])] for r in per_height
    ]
    lines = [
        f"Trials: {doc['seeds']}; {doc['trials']} with contact, scored on the "
        f"{doc['scored_trials_40_60mm']} at 40-60 mm ({doc['stranded_40_60mm']} stranded); "
        f"{doc['cv']}.",
        "",
        md_table(header, rows),
        "",
        f"Per-height stranding rate as the forecast (in-sample, the best any height sensor "
        f"can do): Brier {in_sample_brier:.3f}.",
        "",
        md_table(("height mm", "physics", "trials", "stranded"), heights),
    ]
    return "\n".join(lines) + "\n"


def figure(results: list[dict[str, Any]], path: Path) -> None:
    """AUC (with its bootstrap CI) and Brier score against the horizon, per set (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.8))
    static = [r for r in results if r["horizon_s"] is None]
    curves: dict[str, list[dict[str, Any]]] = {}
    for r in results:
        if r["horizon_s"] is not None:
            curves.setdefault(r["set"], []).append(r)
    for i, (lab, rs) in enumerate(curves.items()):
        hs = [r["horizon_s"] for r in rs]
        ax.errorbar(
            hs,
            [r["auc"] for r in rs],
            yerr=np.array(
                [[r["auc"] - r["auc_ci95"][0], r["auc_ci95"][1] - r["auc"]] for r in rs]
            ).T,
            marker="o",
            capsize=2,
            label=lab,
            color=f"C{i}",
        )
        bx.plot(hs, [r["brier"] for r in rs], "o-", label=lab, color=f"C{i}")
    for j, r in enumerate(static):
        ls = (":", "--", "-.", (0, (5, 1)), (0, (1, 3)))[j % 5]
        ax.axhline(r["auc"], color="0.3", ls=ls, lw=1, label=r["set"])
        bx.axhline(r["brier"], color="0.3", ls=ls, lw=1, label=r["set"])
    for a, target, name in ((ax, AUC_TARGET, "AUC"), (bx, BRIER_TARGET, "Brier")):
        a.axhline(target, color="red", lw=1.5, label=f"target {name}")
        a.axvline(1.0, color="red", lw=0.8, ls=":")
        a.set_xlabel("horizon after the true contact, s (red dotted: the 1 s rule)")
    ax.set_ylabel("cross-validated ROC AUC, 40-60 mm")
    bx.set_ylabel("cross-validated Brier score, 40-60 mm")
    ax.legend(fontsize=6.5, loc="lower right")
    bx.legend(fontsize=6.5, loc="upper right")
    fig.suptitle(
        "stranding predictability (training + validation trials, nested CV; 95 % bootstrap CI)",
        fontsize=10,
    )
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
