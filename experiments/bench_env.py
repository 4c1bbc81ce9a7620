"""Benchmark: env steps per second of paddysim/RidgeCrossing-v0 under full forward.

Heights are drawn from the env's default range (0-70 mm) by the reset seeds (60000+,
the env/PPO training range); resets and their 2 s settle count in the time, as they do in
training.  Four settings: one env and ``gym.make_vec(..., num_envs=2,
vectorization_mode="async")``, detector features off and on.  Printed per setting: wall
steps/s, and CPU ms per step of the process(es) that step the envs (measured inside each
env with ``time.process_time``, so it does not depend on what else runs on the machine).

Also printed: the 2-env speed-up, the per-step cost of the detector features, and the
*lockstep bound*: a vector env waits for its slowest env at every step, and a step that
touches the ridge costs about 3x one in free water, a reset about 40 steps (the settle).
Pairing the one-env per-step CPU times of two halves of the run gives the speed-up two
perfectly parallel workers could reach in lockstep: sum(a + b) / sum(max(a, b)), and the
main process's own CPU time per vector step (sending actions, receiving the results,
merging the infos), which a lockstep vector env adds to every step.
Targets (issue 11): 2 async envs >= 1.6x one env, features on adding <= 1 ms per step;
(issue 17): one env >= 1 200 steps/s.  ``--vector`` (issue 17) instead measures, features
off, one env and the vector envs at 2, 4 and 8 envs: Gymnasium's async env with the full
and with a lean info (``info_keys=("end_reason",)``), and
:class:`paddysim.envs.vector.GroupedVectorEnv` (the envs split over 2 worker processes).
The machine's load average is printed too: on a shared 2-core machine the wall numbers
of the async setting only mean something when the load is below about 1.
``--cheetah`` (issue 31) instead compares one env (features off, full forward) with
Gymnasium's ``HalfCheetah-v5`` under seeded random actions, in alternating rounds of the
same run: steps per wall s and per CPU s of each, and their ratio (target >= 0.13x).

    python experiments/bench_env.py [--steps 2000] [--seed 60000] [--vector | --cheetah]

The measuring parts are :mod:`paddysim.studies.env_bench`.
"""

from __future__ import annotations

import argparse
import os
import time

import gymnasium as gym
import numpy as np

import paddysim  # registers the env id
from paddysim.envs.vector import GroupedVectorEnv, make_env_fns
from paddysim.studies.env_bench import CpuClock, lockstep_bound, time_forward

#: The lean info of the vector measurements.
LEAN_INFO = ("end_reason",)


def bench_single(steps: int, seed: int, features: bool) -> tuple[float, np.ndarray]:
    """Wall steps/s of one env under full forward, and the CPU s of each step."""
    env = CpuClock(gym.make(paddysim.RIDGE_CROSSING_ID, detector_features=features))
    forward = np.ones(2)
    env.reset(seed=seed)
    episode = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(forward)
        if terminated or truncated:
            episode += 1
            env.reset(seed=seed + episode)
    rate = steps / (time.perf_counter() - t0)
    cpu = np.array(env.cpu_times())
    env.close()
    return rate, cpu


def bench_async(
    steps: int,
    seed: int,
    features: bool,
    num_envs: int = 2,
    info_keys: tuple[str, ...] | None = None,
) -> tuple[float, float, float]:
    """Wall steps/s (summed over the envs) of an async vector env, the mean CPU s of a step
    inside the workers, and the main process's CPU s per vector step (pipes, info merge)."""
    envs = gym.make_vec(
        paddysim.RIDGE_CROSSING_ID,
        num_envs=num_envs,
        vectorization_mode="async",
        wrappers=[CpuClock],
        detector_features=features,
        info_keys=info_keys,
    )
    rate, main_cpu = time_forward(envs, steps, seed, num_envs)
    cpu = np.concatenate([np.array(c) for c in envs.call("cpu_times")])
    envs.close()
    return rate, float(cpu.mean()), main_cpu


def bench_grouped(
    steps: int, seed: int, num_envs: int, num_workers: int = 2
) -> tuple[float, float]:
    """Wall steps/s (summed over the envs) of a GroupedVectorEnv (lean info, features
    off) and the main process's CPU s per vector step."""
    envs = GroupedVectorEnv(make_env_fns(num_envs, info_keys=LEAN_INFO), num_workers=num_workers)
    rate, main_cpu = time_forward(envs, steps, seed, num_envs)
    envs.close()
    return rate, main_cpu


def main_vector(steps: int, seed: int) -> None:
    """One env, then async (full info, lean info) and grouped vector envs at 2, 4, 8."""
    print(f"load average before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    one, _ = bench_single(steps, seed, False)
    print(f"{'setting':<34} {'steps/s':>8} {'x one env':>9} {'main CPU ms/vector step':>24}")
    print(f"{'1 env':<34} {one:8.0f} {1.0:9.2f}")
    for n in (2, 4, 8):
        for label, keys in (("full info", None), ("lean info", LEAN_INFO)):
            rate, _, main_cpu = bench_async(steps, seed, False, num_envs=n, info_keys=keys)
            name = f"{n} async, {label}"
            print(f"{name:<34} {rate:8.0f} {rate / one:9.2f} {1e3 * main_cpu:24.2f}", flush=True)
        rate, main_cpu = bench_grouped(steps, seed, n)
        name = f"{n} grouped on 2 workers, lean"
        print(f"{name:<34} {rate:8.0f} {rate / one:9.2f} {1e3 * main_cpu:24.2f}", flush=True)
    print(f"load average after: {os.getloadavg()[0]:.2f}")


def _steps_per_s(env: gym.Env, steps: int, seed: int, action) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    """Steps per wall s and per CPU s of ``steps`` steps of ``env`` (resets counted)
    with ``action()`` as the policy."""
    env.reset(seed=seed)
    episode = 0
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(action())
        if terminated or truncated:
            episode += 1
            env.reset(seed=seed + episode)
    return steps / (time.perf_counter() - t0), steps / (time.process_time() - c0)


def main_cheetah(steps: int, seed: int, rounds: int = 3) -> None:
    """One env (features off, full forward) against HalfCheetah-v5 with random actions,
    alternating ``rounds`` times; medians of steps per wall s and per CPU s, and ratios."""
    ours = gym.make(paddysim.RIDGE_CROSSING_ID)
    cheetah = gym.make("HalfCheetah-v5")
    cheetah.action_space.seed(seed)
    forward = np.ones(2)
    load0 = os.getloadavg()[0]
    rows: dict[str, list[tuple[float, float]]] = {"ours": [], "cheetah": []}
    for k in range(rounds):
        rows["ours"].append(_steps_per_s(ours, steps, seed + 1000 * k, lambda: forward))
        rows["cheetah"].append(
            _steps_per_s(cheetah, steps, seed + 1000 * k, cheetah.action_space.sample)
        )
    med = {
        name: (float(np.median([w for w, _ in r])), float(np.median([c for _, c in r])))
        for name, r in rows.items()
    }
    print(
        f"{steps} steps x {rounds} rounds each, alternating; load average {load0:.2f} -> "
        f"{os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)"
    )
    print(f"{'env':<44} {'steps/s':>8} {'steps/CPU-s':>12}")
    print(
        f"{'RidgeCrossing-v0, features off, full forward':<44} {med['ours'][0]:8.0f} "
        f"{med['ours'][1]:12.0f}"
    )
    print(
        f"{'HalfCheetah-v5, random actions':<44} {med['cheetah'][0]:8.0f} {med['cheetah'][1]:12.0f}"
    )
    print(
        f"ratio ours / HalfCheetah: {med['ours'][0] / med['cheetah'][0]:.3f}x wall, "
        f"{med['ours'][1] / med['cheetah'][1]:.3f}x CPU (target >= 0.13x)"
    )
    ours.close()
    cheetah.close()


def main(argv: list[str] | None = None) -> int:
    """Run the four settings and print steps/s, CPU per step, speed-ups, feature cost."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000, help="env steps per setting")
    ap.add_argument("--seed", type=int, default=60000, help="first reset seed")
    ap.add_argument("--vector", action="store_true", help="2, 4, 8 envs: async and grouped")
    ap.add_argument("--cheetah", action="store_true", help="one env against HalfCheetah-v5")
    args = ap.parse_args(argv)
    if args.cheetah:
        main_cheetah(args.steps, args.seed)
        return 0
    if args.vector:
        main_vector(args.steps, args.seed)
        return 0
    print(f"load average before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    rates: dict[tuple[str, bool], float] = {}
    cpu_ms: dict[tuple[str, bool], float] = {}
    bounds: dict[bool, float] = {}
    main_ms: dict[bool, float] = {}
    print(f"{'setting':<26} {'steps/s':>8} {'CPU ms/step':>12}")
    for features in (False, True):
        rate, cpu = bench_single(args.steps, args.seed, features)
        rates["1 env", features], cpu_ms["1 env", features] = rate, 1e3 * cpu.mean()
        bounds[features] = lockstep_bound(cpu)
        rate, mean_cpu, main_cpu = bench_async(args.steps, args.seed, features)
        main_ms[features] = 1e3 * main_cpu
        rates["2 async", features], cpu_ms["2 async", features] = rate, 1e3 * mean_cpu
        for name in ("1 env", "2 async"):
            label = f"{name}, features {'on' if features else 'off'}"
            r, c = rates[name, features], cpu_ms[name, features]
            print(f"{label:<26} {r:8.0f} {c:12.2f}", flush=True)
    for features in (False, True):
        s = rates["2 async", features] / rates["1 env", features]
        print(
            f"features {'on ' if features else 'off'}: 2 async / 1 env = {s:.2f}x wall; "
            f"lockstep bound {bounds[features]:.2f}x; main process "
            f"{main_ms[features]:.2f} ms CPU per vector step"
        )
    extra = cpu_ms["1 env", True] - cpu_ms["1 env", False]
    print(f"detector features: +{extra:.2f} ms CPU per step (1 env)")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
