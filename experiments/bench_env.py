"""Benchmark: env steps per second of paddysim/RidgeCrossing-v0 under full forward.

Heights are drawn from the env's default range (0-70 mm) by the reset seeds; resets (and
their 2 s settle) count in the wall time, as they do in training.  Four settings: one
env and ``gym.make_vec(..., num_envs=2, vectorization_mode="async")``, detector features
off and on.  Also prints the per-step cost of the detector features (on minus off, one
env) and the 2-env speed-up.  Targets (issue 11): 2 async envs >= 1.6x one env, features
on adding <= 1 ms per step.

    python experiments/bench_env.py [--steps 2000] [--seed 60000]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import paddysim  # noqa: F401  (registers the env id)
from paddysim.envs import RIDGE_CROSSING_ID


def bench_single(steps: int, seed: int, features: bool) -> float:
    """Env steps per second of one env under full forward."""
    env = gym.make(RIDGE_CROSSING_ID, detector_features=features)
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
    env.close()
    return rate


def bench_async(steps: int, seed: int, features: bool, num_envs: int = 2) -> float:
    """Env steps per second (summed over the envs) of an async vector env, full forward."""
    envs = gym.make_vec(
        RIDGE_CROSSING_ID,
        num_envs=num_envs,
        vectorization_mode="async",
        detector_features=features,
    )
    forward = np.ones((num_envs, 2))
    envs.reset(seed=seed)
    n = steps // num_envs
    t0 = time.perf_counter()
    for _ in range(n):
        envs.step(forward)
    rate = n * num_envs / (time.perf_counter() - t0)
    envs.close()
    return rate


def main(argv: list[str] | None = None) -> int:
    """Run the four settings and print steps/s, the speed-up and the feature cost."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000, help="env steps per setting")
    ap.add_argument("--seed", type=int, default=60000, help="first reset seed")
    args = ap.parse_args(argv)
    rates: dict[tuple[str, bool], float] = {}
    print(f"{'setting':<22} {'steps/s':>8}")
    for features in (False, True):
        for name, fn in (("1 env", bench_single), ("2 async envs", bench_async)):
            r = fn(args.steps, args.seed, features)
            rates[name, features] = r
            label = f"{name}, features {'on' if features else 'off'}"
            print(f"{label:<22} {r:8.0f}", flush=True)
    for features in (False, True):
        s = rates["2 async envs", features] / rates["1 env", features]
        print(f"speed-up 2 async / 1 env, features {'on' if features else 'off'}: {s:.2f}x")
    extra_ms = 1e3 * (1 / rates["1 env", True] - 1 / rates["1 env", False])
    print(f"detector features: +{extra_ms:.2f} ms per step (1 env)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
