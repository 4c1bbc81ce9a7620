"""Measure candidates for fewer / cheaper physics steps against today's traces (issue 17, item 2).

Each candidate changes the numerics (timestep, solver, contact pairs, ridge cells); none
is adopted here.  For the paper preset's 28 trials (sweep seed 0, 18 s, nominal physics)
it prints, per candidate against today's physics: the stranded count per height, the
contact-time shift (mean and largest |dt|), the RMS difference of the accelerometer and
pitch traces (over all samples of all trials), trials that diverged, and the CPU time per
trial (both processes' ``time.process_time``) with its ratio to today's.

    python experiments/fewer_steps.py [--workers 2] [--candidates today,dt16,...]

Candidates: ``dt16`` 16.7 ms physics step (``substeps=1``: half the steps); ``iter4`` at
most 4 Newton iterations; ``tol1e-5`` solver tolerance 1e-5 instead of 1e-8;
``nobody`` the hull, deck and motor box not colliding with the ridge cells (they never
touch them in these trials); ``nofloats`` only the wheels collide with the ridge (the
floats pass through it); ``cells35`` / ``cells50`` 35 / 50 mm ridge cells (25 mm today).
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import time
from dataclasses import replace
from typing import Any

import numpy as np

from paddysim.paper import PAPER_PRESET
from paddysim.physics.params import SimParams
from paddysim.physics.trial_config import TrialConfig
from paddysim.sweep.plan import trial_seed

#: Robot geoms that never meet the ridge in the paper trials (top of the robot).
BODY_GEOMS = ("motor_box", "deck", "hull")
#: MuJoCo collision bit of the ridge cells (their conaffinity, models/scene.xml).
RIDGE_BIT = 2
#: Candidate names, in print order.
CANDIDATES = ("today", "dt16", "iter4", "tol1e-5", "nobody", "nofloats", "cells35", "cells50")


def _config(candidate: str, height_m: float) -> TrialConfig:
    cfg = TrialConfig(height_m=height_m)
    if candidate == "dt16":
        sim = SimParams(timestep=0.05 / 3, substeps=1)
        return replace(cfg, scene=replace(cfg.scene, sim=sim))
    if candidate.startswith("cells"):
        size = float(candidate.removeprefix("cells")) * 1e-3
        return replace(
            cfg, scene=replace(cfg.scene, ridge=replace(cfg.scene.ridge, cell_size=size))
        )
    return cfg


def _patch_model(candidate: str) -> None:
    """Modify every compiled model of this process for a model-level candidate."""
    import paddysim.physics.simulator as simmod
    from paddysim.physics.scene import build_scene

    def build(params: Any) -> Any:
        scene = build_scene(params)
        m = scene.model
        if candidate == "iter4":
            m.opt.iterations = 4
        elif candidate == "tol1e-5":
            m.opt.tolerance = 1e-5
        elif candidate in ("nobody", "nofloats"):
            for g in range(m.ngeom):
                name = m.geom(g).name
                drop = name in BODY_GEOMS or (candidate == "nofloats" and "float" in name)
                if drop and m.geom_contype[g] & RIDGE_BIT:
                    m.geom_contype[g] &= ~RIDGE_BIT
        return scene

    simmod.build_scene = build  # type: ignore[attr-defined]


def _run(task: tuple[str, float, int]) -> dict[str, Any]:
    from paddysim.errors import SimulationDiverged
    from paddysim.trial.run import run_trial

    candidate, height_m, seed = task
    _patch_model(candidate)
    c0 = time.process_time()
    try:
        r = run_trial(_config(candidate, height_m), seed)
    except SimulationDiverged as exc:
        return {"diverged": str(exc), "cpu": time.process_time() - c0, "h": height_m}
    return {
        "h": height_m,
        "cpu": time.process_time() - c0,
        "stranded": bool(r.summary.stranded),
        "t_contact": r.summary.t_contact_s,
        "accel": r.imu.accel,
        "pitch": r.imu.angles[:, 1],
    }


def _tasks(candidate: str) -> list[tuple[str, float, int]]:
    return [
        (candidate, h / 1e3, trial_seed(0, h, i))
        for h, n in PAPER_PRESET.items()
        for i in range(1, n + 1)
    ]


def main(argv: list[str] | None = None) -> int:
    """Run the candidates and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--candidates", default=",".join(CANDIDATES))
    args = ap.parse_args(argv)
    names = args.candidates.split(",")
    if names[0] != "today":
        names = ["today", *names]
    results: dict[str, list[dict[str, Any]]] = {}
    ctx = mp.get_context("spawn")
    with ctx.Pool(args.workers, maxtasksperchild=None) as pool:
        for name in names:
            results[name] = pool.map(_run, _tasks(name), chunksize=1)
            print(f"{name}: done", flush=True)
    heights = list(PAPER_PRESET)
    ref = results["today"]
    ref_cpu = np.mean([r["cpu"] for r in ref])
    print(
        "| candidate | stranded per height (" + ", ".join(f"{h:g}" for h in heights) + " mm) "
        "| contact shift mean / max, s | accel RMS diff, m/s^2 | pitch RMS diff, deg "
        "| diverged | CPU s per trial | speed-up |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name in names:
        rows = results[name]
        stranded = [
            sum(1 for r in rows if r["h"] == h / 1e3 and r.get("stranded")) for h in heights
        ]
        shifts, acc2, pit2, n = [], 0.0, 0.0, 0
        for a, b in zip(ref, rows, strict=True):
            if "diverged" in b or "diverged" in a:
                continue
            ta, tb = a["t_contact"], b["t_contact"]
            if ta is not None and tb is not None and math.isfinite(ta) and math.isfinite(tb):
                shifts.append(abs(tb - ta))
            k = min(len(a["accel"]), len(b["accel"]))
            acc2 += float(np.sum((a["accel"][:k] - b["accel"][:k]) ** 2))
            pit2 += float(np.sum((a["pitch"][:k] - b["pitch"][:k]) ** 2))
            n += k
        diverged = sum(1 for r in rows if "diverged" in r)
        cpu = np.mean([r["cpu"] for r in rows])
        shift = f"{np.mean(shifts):.3f} / {np.max(shifts):.3f}" if shifts else "-"
        acc = math.sqrt(acc2 / (3 * n)) if n else float("nan")
        pit = math.degrees(math.sqrt(pit2 / n)) if n else float("nan")
        print(
            f"| {name} | {', '.join(map(str, stranded))} | {shift} | {acc:.3f} | {pit:.3f} "
            f"| {diverged} | {cpu:.2f} | {ref_cpu / cpu:.2f}x |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
