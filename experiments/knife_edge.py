"""How robust is the stranding outcome to sub-millimetre changes the physics should not see?

Runs the same trials (paper layout: 0.30 m run-up, the full schedule; trial seeds derived
from a calibration sweep seed as ``paddysim sweep`` derives them) under variants of the
compiled model that differ by what is *not* physics: both float bows moved by +-0.2 mm
along x, and a 10x tighter convex-collision tolerance.  Prints, per variant, the stranded
fraction with its 95 % Wilson interval, the trials that ended neither stranded nor
cleared, and against the first variant the number of single outcomes that flipped.

    python experiments/knife_edge.py --heights 50 --trials 100 --seed 72000
    python experiments/knife_edge.py --variants base,bow+0.2 --set '{"robot": {...}}'

Variants: ``base``; ``bow+D`` / ``bow-D`` (D in mm: the bows' mesh vertices, or their
primitive facets, moved by D along x); ``tol/N`` (``ccd_tolerance`` divided by N).
``--set`` applies :class:`~paddysim.physics.params.SceneParams` overrides (JSON, as
experiments/calibrate.py takes them) to every variant: a candidate model is judged by how
little the variants move its rate.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import paddysim  # noqa: F401  (first: the OpenBLAS kernels the traces are tuned with)
from detector.stats import wilson_interval
from paddysim.physics.trial_config import TrialConfig
from paddysim.seeds import seed_range
from paddysim.sweep.plan import trial_seed

OUT = Path(__file__).resolve().parent / "results" / "knife_edge"


@dataclass(frozen=True, kw_only=True)
class Outcome:
    variant: str
    height_mm: float
    index: int
    seed: int
    stranded: bool
    cleared: bool
    t_contact_s: float | None
    speed_mps: float
    wall_s: float


def _apply_variant(spec, variant: str) -> None:
    """Edit the scene spec before it compiles (a variant of what is not physics)."""
    if variant == "base":
        return
    if variant.startswith("bow"):
        shift = float(variant[3:]) * 1e-3  # mm -> m
        for name in ("float_front_bow_mesh", "float_rear_bow_mesh"):
            mesh = spec.mesh(name) if _has_mesh(spec, name) else None
            if mesh is not None:
                vert = list(mesh.uservert)
                for k in range(0, len(vert), 3):
                    vert[k] += shift
                mesh.uservert = vert
        for geom in spec.geoms:
            if geom.name.startswith("float_") and "_bow_facet" in geom.name:
                geom.pos = [geom.pos[0] + shift, geom.pos[1], geom.pos[2]]
        return
    if variant.startswith("tol/"):
        spec.option.ccd_tolerance = spec.option.ccd_tolerance / float(variant[4:])
        return
    raise SystemExit(f"unknown variant {variant!r}")


def _has_mesh(spec, name: str) -> bool:
    return any(m.name == name for m in spec.meshes)


def _config(height_mm: float, overrides: dict) -> TrialConfig:
    config = TrialConfig(height_m=height_mm * 1e-3)
    return replace(config, scene=config.scene.with_overrides(overrides))


def _run(job: tuple[str, float, int, int, str]) -> Outcome:
    variant, height_mm, index, seed, overrides = job
    from paddysim.physics import scene as scene_module
    from paddysim.trial.run import run_trial

    original = scene_module.add_ridge

    def add_ridge(spec, params, layout):
        _apply_variant(spec, variant)
        return original(spec, params, layout)

    scene_module.add_ridge = add_ridge
    try:
        t0 = time.perf_counter()
        r = run_trial(_config(height_mm, json.loads(overrides)), seed)
        wall = time.perf_counter() - t0
    finally:
        scene_module.add_ridge = original
    s = r.summary
    return Outcome(
        variant=variant,
        height_mm=height_mm,
        index=index,
        seed=seed,
        stranded=bool(s.stranded),
        cleared=bool(s.cleared),
        t_contact_s=s.t_contact_s,
        speed_mps=float(s.mean_speed_before_contact_mps),
        wall_s=wall,
    )


def _rate_line(rows: list[Outcome]) -> str:
    n = len(rows)
    k = sum(r.stranded for r in rows)
    lo, hi = wilson_interval(k, n)
    neither = sum(not (r.stranded or r.cleared) for r in rows)
    return f"{k:3d}/{n} stranded = {k / n:.2f} [{lo:.2f}, {hi:.2f}], {neither} neither"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", default="base,bow+0.2,bow-0.2,tol/10")
    ap.add_argument("--heights", default="50", help="ridge heights, mm, comma-separated")
    ap.add_argument("--trials", type=int, default=100, help="trials per height and variant")
    ap.add_argument(
        "--seed",
        type=int,
        default=seed_range("calibration").first,
        help="sweep seed (default: the registry's calibration block)",
    )
    ap.add_argument("--set", default="{}", help="SceneParams overrides (JSON) for every variant")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None, help="write the outcomes as JSON here")
    args = ap.parse_args(argv)
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    heights = [float(h) for h in args.heights.split(",")]
    jobs = [
        (v, h, i, trial_seed(args.seed, h, i), args.set)
        for h in heights
        for i in range(1, args.trials + 1)
        for v in variants
    ]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(_run, jobs, chunksize=2))
    print(f"{len(rows)} trials in {time.perf_counter() - t0:.0f} s; overrides {args.set}")
    for h in heights:
        base = {r.index: r for r in rows if r.height_mm == h and r.variant == variants[0]}
        for v in variants:
            sel = [r for r in rows if r.height_mm == h and r.variant == v]
            flips = sum(r.stranded != base[r.index].stranded for r in sel)
            tc = [r.t_contact_s for r in sel if r.t_contact_s is not None]
            speed = sum(r.speed_mps for r in sel) / len(sel)
            print(
                f"{h:4.0f} mm {v:>9}: {_rate_line(sel)}; {flips:3d} flipped vs {variants[0]}; "
                f"contact {sum(tc) / max(len(tc), 1):.2f} s, {speed * 1e3:.0f} mm/s"
            )
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps([r.__dict__ for r in rows], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
