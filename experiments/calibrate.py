"""Calibration probe: run trials with parameter overrides and print outcomes and diagnostics.

    python3 experiments/calibrate.py                              # the paper preset, defaults
    python3 experiments/calibrate.py --set '{"ridge": {"friction": 0.25}}' --heights 45,50
    python3 experiments/calibrate.py --models DIR                 # a variant robot.xml in DIR

Seeds are the sweep's (``paddysim.sweep.plan.trial_seed(seed, height_mm, index)``), so the
paper-preset probe reproduces ``paddysim sweep --preset paper`` exactly.  Per trial it
prints the outcome, the final pitch, forward progress, which robot geoms touch the ridge at
the end, the wheel loads over the last 2 s of motor-on time and the X'-visibility ratios
(:func:`paddysim.evaluation.visibility.collision_visibility`).  Two worker processes.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np

from paddysim.evaluation.visibility import collision_visibility
from paddysim.paper import PAPER_PRESET
from paddysim.physics import scene as scene_module
from paddysim.physics.params import (
    BedParams,
    MotorParams,
    RidgeParams,
    RobotParams,
    SceneParams,
)
from paddysim.physics.simulator import Simulator
from paddysim.physics.trial_config import TrialConfig
from paddysim.sweep.plan import trial_seed
from paddysim.trial.outcome import OutcomeParams, trial_outcome
from paddysim.trial.run import drive_trial


@dataclass(frozen=True, kw_only=True)
class Probe:
    """One probe trial's outcome and diagnostics (SI unless named)."""

    height_mm: float
    seed: int
    stranded: bool
    cleared: bool
    t_contact: float | None  # s
    speed: float  # m/s before contact
    x_end: float  # m, base_link x at the end
    pitch_end: float  # rad, nose up positive
    touching: tuple[str, ...]  # robot geoms touching the ridge at the end of motor-on time
    wheel_load: float  # N, mean total wheel load over the last 2 s of motor-on time
    peak_force: float  # N
    vis_x: float  # X' visibility ratio (paddysim.evaluation.visibility)
    vis_other: float  # the largest of the other axes' ratios
    wall: float  # s


def make_config(height_mm: float, overrides: dict, duration: float) -> TrialConfig:
    """A TrialConfig with the JSON-style overrides applied to the defaults."""
    ridge = replace(RidgeParams(), **overrides.get("ridge", {}))
    motor = replace(MotorParams(), **overrides.get("motor", {}))
    robot = replace(RobotParams(motor=motor), **overrides.get("robot", {}))
    bed = replace(BedParams(), **overrides.get("bed", {}))
    scene = SceneParams(ridge=ridge, robot=robot, bed=bed)
    return TrialConfig(height_m=height_mm / 1e3, scene=scene, duration_s=duration)


def _ridge_touching(model: mujoco.MjModel, data: mujoco.MjData) -> set[str]:
    names = set()
    for c in data.contact[: data.ncon]:
        n1, n2 = model.geom(c.geom1).name, model.geom(c.geom2).name
        for a, b in ((n1, n2), (n2, n1)):
            if b.startswith("ridge_cell_") and not a.startswith("ridge_cell_"):
                names.add(a.rsplit("_lobe_", 1)[0])
    return names


def probe(job: tuple[float, int, dict, float, str | None]) -> Probe:
    """Run one trial (height mm, seed, overrides, duration s, models dir)."""
    import time

    height_mm, seed, overrides, duration, models = job
    if models:
        scene_module.SCENE_XML = Path(models) / "scene.xml"
    t0 = time.perf_counter()
    config = make_config(height_mm, overrides, duration)
    dt = 1.0 / config.imu.rate_hz
    touching: set[str] = set()
    t_probe = min(config.motor_off_s, config.duration_s) - 0.1

    def look(sim: Simulator, k: int) -> None:  # the robot geoms on the ridge near motor-off
        if abs(k * dt - t_probe) < dt / 2:
            touching.update(_ridge_touching(sim.model, sim.data))

    sim = drive_trial(config, seed, on_step=look)
    gt = sim.ground_truth()
    out = trial_outcome(gt, sim.scene.ridge, config.motor_on_s, config.motor_off_s, OutcomeParams())
    t_end = min(config.motor_off_s, config.duration_s)
    sel = (gt.t > t_end - 2.0) & (gt.t <= t_end)
    w, x, y, z = gt.quat[-1]
    pitch = float(np.arcsin(np.clip(2 * (w * y - z * x), -1, 1)))
    vis = collision_visibility(sim.imu_trace(), out.t_contact)
    return Probe(
        height_mm=height_mm,
        seed=seed,
        stranded=out.stranded,
        cleared=out.cleared,
        t_contact=out.t_contact,
        speed=out.mean_speed_before_contact,
        x_end=float(gt.pos[-1, 0]),
        pitch_end=-pitch,
        touching=tuple(sorted(touching)),
        wheel_load=float(gt.wheel_load[sel].sum(axis=1).mean()) if sel.any() else float("nan"),
        peak_force=out.peak_ridge_force,
        vis_x=vis.ratios[0] if vis else float("nan"),
        vis_other=max(vis.ratios[1:]) if vis else float("nan"),
        wall=time.perf_counter() - t0,
    )


def _mean(values: list[float]) -> float:
    arr = np.asarray(values, dtype=float)
    return float(arr[np.isfinite(arr)].mean()) if np.isfinite(arr).any() else float("nan")


def main(argv: list[str] | None = None) -> int:
    """Run the probe; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--set", default="{}", help="JSON overrides {section: {field: value}}")
    parser.add_argument("--heights", help="mm, comma-separated (default: the paper preset)")
    parser.add_argument("--trials", type=int, help="trials per height (default: the preset's)")
    parser.add_argument("--seed", type=int, default=0, help="sweep seed")
    parser.add_argument("--duration", type=float, default=18.0, help="s per trial")
    parser.add_argument("--models", help="directory holding a variant scene.xml/robot.xml")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("-v", "--verbose", action="store_true", help="one line per trial")
    args = parser.parse_args(argv)
    overrides = json.loads(args.set)
    if args.heights:
        per = {float(h): args.trials or 5 for h in args.heights.split(",")}
    else:
        per = {h: args.trials or n for h, n in PAPER_PRESET.items()}
    jobs = [
        (h, trial_seed(args.seed, h, i), overrides, args.duration, args.models)
        for h, n in per.items()
        for i in range(1, n + 1)
    ]
    with ProcessPoolExecutor(args.workers) as ex:
        res = list(ex.map(probe, jobs))
    if args.verbose:
        for r in res:
            print(
                f"  h={r.height_mm:4.0f} seed={r.seed:10d} S={int(r.stranded)} C={int(r.cleared)}"
                f" tc={r.t_contact or float('nan'):5.2f} x_end={r.x_end:.3f}"
                f" pitch={r.pitch_end:+.2f} load={r.wheel_load:5.1f}N F={r.peak_force:5.1f}"
                f" visX={r.vis_x:.2f} visO={r.vis_other:.2f} touch={','.join(r.touching)}"
            )
    for h in per:
        rows = [r for r in res if r.height_mm == h]
        tcs = [r.t_contact for r in rows if r.t_contact is not None]
        print(
            f"h={h:4.0f} stranded {sum(r.stranded for r in rows)}/{len(rows)}"
            f" cleared {sum(r.cleared for r in rows)}"
            f" tc {np.mean(tcs) if tcs else float('nan'):.2f}"
            f" v {_mean([r.speed for r in rows]) * 1e3:.0f} mm/s"
            f" visX {_mean([r.vis_x for r in rows]):.2f}"
            f" visO {_mean([r.vis_other for r in rows]):.2f}"
            f" wall {np.mean([r.wall for r in rows]):.1f} s"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
