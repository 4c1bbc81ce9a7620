"""Benchmark what the ridge contact costs per physics step, by phase, for each float geometry.

Runs 50 mm trials (paper layout, the given trial seeds) with the floats' collision built
from the bow mesh and stern cylinder (``mesh``) and from boxes (``primitives``), in turn,
and times every ``mj_step`` call.  Steps are grouped by phase of the trial: free water
with the ridge present (before the first contact), first contact (the 0.5 s from the first
touch) and pushing (0.5-5 s after it).  Per phase: mean microseconds per step, contacts
and constraint rows per step, and the ratio to free water.  Issue 31's targets: first
contact <= 2.0x and pushing <= 3.0x free water.  Also MuJoCo's own timers while pushing
(narrow phase, constraint build and solve) when ``--profile`` is given.

    python experiments/bench_contacts.py [--seeds 1,2,3] [--repeat 2]

A shared machine makes absolute microseconds noisy: the two geometries run back to back on
the same seeds, so compare ratios and rows measured in one run.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import defaultdict
from dataclasses import replace

import mujoco
import numpy as np

import paddysim  # noqa: F401  (first: the OpenBLAS kernels the traces are tuned with)
import paddysim.physics.simulator as simmod
from paddysim.physics.simulator import Simulator
from paddysim.physics.trial_config import TrialConfig

PHASES = ("free water", "first contact", "pushing")


def _config(geometry: str, height_m: float, overrides: dict) -> TrialConfig:
    config = TrialConfig(height_m=height_m, duration_s=12.0, motor_off_s=12.0)
    scene = config.scene.with_overrides(overrides) if geometry != "mesh" else config.scene
    robot = replace(scene.robot, floats=replace(scene.robot.floats, collision=geometry))
    return replace(config, scene=replace(scene, robot=robot))


def run(
    geometry: str, seed: int, height_m: float = 0.05, overrides: dict | None = None
) -> dict[str, dict[str, float]]:
    """One trial: per phase, mean us / step, contacts and constraint rows per step
    (``overrides``: SceneParams overrides applied to the ``primitives`` runs)."""
    cfg = _config(geometry, height_m, overrides or {})
    sim = Simulator(cfg.scene_params(), imu=cfg.imu, randomization=cfg.randomization)
    records: list[tuple[float, float, int, int]] = []
    real_step = mujoco.mj_step

    def timed(m, d, *args):
        t0 = time.perf_counter()
        real_step(m, d, *args)
        records.append((d.time, time.perf_counter() - t0, d.ncon, d.nefc))

    simmod.mujoco.mj_step = timed  # type: ignore[attr-defined]
    try:
        sim.reset(seed)
        dt = 1.0 / cfg.imu.rate_hz
        for k in range(1, round(cfg.duration_s / dt)):
            u = cfg.motor_at(k * dt)
            sim.step(u, u)
        gt = sim.ground_truth()
    finally:
        simmod.mujoco.mj_step = real_step  # type: ignore[attr-defined]
    touching = np.flatnonzero(np.linalg.norm(gt.ridge_force, axis=1) > 0.0)
    if touching.size == 0:
        raise SystemExit(f"seed {seed}: no contact with the ridge")
    t_c = float(gt.t[touching[0]])
    t, cost, ncon, nefc = (np.array(c, dtype=float) for c in zip(*records, strict=True))
    masks = {  # the paper layout: contact about 3 s after the motor starts
        "free water": (t > t_c - 1.5) & (t < t_c - 0.1),
        "first contact": (t >= t_c) & (t < t_c + 0.5),
        "pushing": (t >= t_c + 0.5) & (t < t_c + 5.0),
    }
    return {
        phase: {
            "us": float(cost[m].mean() * 1e6),
            "ncon": float(ncon[m].mean()),
            "nefc": float(nefc[m].mean()),
        }
        for phase, m in masks.items()
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1,2,3", help="trial seeds, comma-separated")
    ap.add_argument("--repeat", type=int, default=2, help="runs per seed")
    ap.add_argument("--set", default="{}", help="SceneParams overrides (JSON) for the boxes runs")
    args = ap.parse_args()
    overrides = json.loads(args.set)
    seeds = [int(s) for s in args.seeds.split(",")]
    table: dict[str, dict[str, list[dict[str, float]]]] = defaultdict(lambda: defaultdict(list))
    for seed in seeds:
        for _ in range(args.repeat):
            for geometry in ("mesh", "primitives"):  # interleaved: the same machine state
                for phase, row in run(geometry, seed, overrides=overrides).items():
                    table[geometry][phase].append(row)
    print(f"50 mm, seeds {seeds}, {args.repeat} runs each (medians over seeds and runs)")
    print(
        f"{'geometry':>10} {'phase':>14} {'us/step':>8} {'x free':>7} {'contacts':>8} {'rows':>6}"
    )
    for geometry, phases in table.items():
        free = np.median([r["us"] for r in phases["free water"]])
        for phase in PHASES:
            rows = phases[phase]
            us = float(np.median([r["us"] for r in rows]))
            print(
                f"{geometry:>10} {phase:>14} {us:>8.1f} {us / free:>7.2f} "
                f"{np.median([r['ncon'] for r in rows]):>8.1f} "
                f"{np.median([r['nefc'] for r in rows]):>6.0f}"
            )


if __name__ == "__main__":
    main()
