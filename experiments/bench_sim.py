"""Benchmark the simulator: wall time, real-time factor and per-step cost split.

Runs an 18 s trial (motor 2-14 s) without a ridge and one with a 50 mm ridge and prints
wall time, real-time factor, and microseconds per physics step for ``mj_step`` and for our
own per-step work (buoyancy + drag, ridge hardening, IMU model, sensor reads, ground truth,
logging), measured by wrapping those calls with ``time.perf_counter``.  Then the
real-time factor as ``paddysim simulate`` runs a trial (``runner.simulate_to_file``: the
trial, its outcome and summary and the MCAP file): the wall time of an 18 s trial minus
that of a 1 s one (the model build and per-process start-up cancel), and the start-up
itself (the first trial of a process; with numba, loading the compiled kernels).

Targets (issue 17, for the 50 mm trial on the 2-core machine): real-time factor >= 60 as
``simulate`` runs it, our own per-step work <= 0.5 x ``mj_step``'s time.  The wrappers add
about 1 us per call; ``PADDYSIM_COMPILED=0`` measures the numpy forms.
``sample us`` is the cost of one 50 ms IMU sample (one ``Simulator.step``, one env step of
``RidgeCrossing-v0`` before the task's own work); issue 11 asks >= 600 env steps/s.
Wall times on a shared machine vary by 2x or more with the other processes: compare runs
made back to back; ``per cpu-s`` (samples per second of this process's CPU time) varies less.

    python experiments/bench_sim.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import mujoco

import paddysim.physics.simulator as simmod
from paddysim.physics import kernels
from paddysim.physics.params import TRIAL_DURATION_S
from paddysim.physics.simulator import Simulator
from paddysim.physics.trial_config import TrialConfig
from paddysim.trial.run import simulate_to_file


def _timed(fn, bucket: dict[str, float], key: str):
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            bucket[key] += time.perf_counter() - t0

    return wrapper


def bench(height_m: float, seed: int = 1) -> dict[str, float]:
    """Run one trial and return timings (s) and the physics step count."""
    cfg = TrialConfig(height_m=height_m)
    sim = Simulator(cfg.scene_params(), imu=cfg.imu, randomization=cfg.randomization)
    t = defaultdict(float)
    real_step = mujoco.mj_step
    simmod.mujoco.mj_step = _timed(real_step, t, "mj_step")  # type: ignore[attr-defined]
    sim.hydro.apply_into = _timed(sim.hydro.apply_into, t, "hydro")  # type: ignore[method-assign]
    sim.update_hardening = _timed(sim.update_hardening, t, "ridge")  # type: ignore[method-assign]
    try:
        t0 = time.perf_counter()
        c0 = time.process_time()
        sim.reset(seed)
        sim.imu.push_inputs = _timed(sim.imu.push_inputs, t, "imu")  # type: ignore[method-assign]
        dt = 1.0 / cfg.imu.rate_hz
        n = round(cfg.duration_s / dt)
        for k in range(1, n):
            u = cfg.motor_at(k * dt)
            sim.step(u, u)
        sim.ground_truth()
        sim.imu_trace()
        t["total"] = time.perf_counter() - t0
        t["cpu"] = time.process_time() - c0
    finally:
        simmod.mujoco.mj_step = real_step  # type: ignore[attr-defined]
    t["steps"] = (n - 1) * cfg.scene.sim.substeps * sim.blocks_per_sample
    t["samples"] = n - 1
    t["duration"] = cfg.duration_s
    t["nv"] = sim.model.nv
    return t


def simulate_rtf(height_m: float = 0.05, seed: int = 1) -> tuple[float, float, float]:
    """Real-time factor as ``paddysim simulate`` runs a trial (18 s minus 1 s trial wall
    times, MCAP file included), the 18 s and the 1 s trial's wall time, s."""
    walls = {}
    with tempfile.TemporaryDirectory(prefix="bench_sim_") as tmp:
        for duration in (TRIAL_DURATION_S, 1.0):
            cfg = TrialConfig(height_m=height_m, duration_s=duration)
            walls[duration] = simulate_to_file(cfg, seed, Path(tmp) / "t.mcap").wall_s
    long, short = walls[TRIAL_DURATION_S], walls[1.0]
    return (TRIAL_DURATION_S - 1.0) / (long - short), long, short


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per case (best is reported)")
    args = parser.parse_args()
    first = simulate_to_file(
        TrialConfig(height_m=0.05, duration_s=1.0),
        1,
        Path(tempfile.gettempdir()) / "bench_sim_first.mcap",
    ).wall_s
    print(f"compiled kernels: {kernels.AVAILABLE}; first 1 s trial of the process {first:.2f} s")
    print(
        f"{'case':>10} {'nv':>4} {'wall s':>7} {'RTF':>6} {'mj_step us':>10} {'ours us':>8} "
        f"{'ours/mj':>7} | {'hydro':>6} {'ridge':>6} {'imu':>6} {'rest':>6}  (us/step) | "
        f"{'sample us':>9} {'samples/s':>9} {'per cpu-s':>9}"
    )
    for name, h in (("flat", 0.0), ("ridge50", 0.05)):
        best = min((bench(h) for _ in range(args.repeat)), key=lambda r: r["total"])
        n = best["steps"]
        mj = best["mj_step"] / n * 1e6
        ours = (best["total"] - best["mj_step"]) / n * 1e6
        parts = {k: best[k] / n * 1e6 for k in ("hydro", "ridge", "imu")}
        rest = ours - sum(parts.values())
        print(
            f"{name:>10} {best['nv']:>4.0f} {best['total']:>7.2f} "
            f"{best['duration'] / best['total']:>6.1f} {mj:>10.1f} {ours:>8.1f} "
            f"{ours / mj:>7.2f} | "
            f"{parts['hydro']:>6.1f} {parts['ridge']:>6.1f} {parts['imu']:>6.1f} {rest:>6.1f}"
            f"            | {best['total'] / best['samples'] * 1e6:>9.0f} "
            f"{best['samples'] / best['total']:>9.0f} {best['samples'] / best['cpu']:>9.0f}"
        )
    rtf, long, short = max((simulate_rtf() for _ in range(args.repeat)), key=lambda r: r[0])
    print(
        f"simulate 50 mm: 18 s trial {long:.2f} s, 1 s trial {short:.2f} s, "
        f"real-time factor {rtf:.1f} (target >= 60)"
    )


if __name__ == "__main__":
    main()
