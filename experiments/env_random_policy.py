"""Example: scripted and random policies on paddysim/RidgeCrossing-v0, returns per height.

Policies (actions are the two wheel commands in [-1, 1]):

* ``random``: uniform random commands (the env's ``action_space.sample()``, seeded);
* ``forward``: full forward always (push through);
* ``detector``: full forward until the online detector's collision flag (observation
  index 14) turns 1, then back off at full reverse for ``--back-off`` s and stop;
* ``avoid``: like ``detector`` but backs off at the first ground-truth ridge contact from
  ``info`` (privileged, whatever the height: the return of always avoiding, a
  reference rather than a real policy).

Prints, per policy and ridge height, the mean return and how the episodes ended.
With ``--sb3-steps N`` it also trains a stable-baselines3 PPO agent for N steps and
evaluates it the same way; without stable-baselines3 installed that part is skipped.

    python experiments/env_random_policy.py [--heights-mm 0 30 50 70] [--seeds 2]
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

import paddysim.envs  # noqa: F401  (registers the env id)
from paddysim.envs import RIDGE_CROSSING_ID
from paddysim.envs.ridge_crossing import OBS_DETECTOR

Policy = Callable[[np.ndarray, dict[str, Any]], np.ndarray]
FORWARD = np.ones(2)
REVERSE = -np.ones(2)
STOP = np.zeros(2)
FLAG = OBS_DETECTOR.start + 4  # collision flag in the observation


def back_off_policy(trigger: Callable[[np.ndarray, dict[str, Any]], bool], back_off_s: float):
    """Forward until ``trigger(obs, info)``, then reverse for ``back_off_s`` s, then stop."""
    state: dict[str, float | None] = {"t0": None}

    def policy(obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        if info["t"] == 0.0:
            state["t0"] = None  # a new episode
        if state["t0"] is None and trigger(obs, info):
            state["t0"] = info["t"]
        t0 = state["t0"]
        if t0 is None:
            return FORWARD
        return REVERSE if info["t"] < t0 + back_off_s else STOP

    return policy


def run_episode(env: gym.Env, policy: Policy, seed: int, height_m: float) -> tuple[float, str]:
    """Return and end reason of one episode."""
    obs, info = env.reset(seed=seed, options={"ridge_height_m": height_m})
    total = 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        total += float(reward)
        if terminated or truncated:
            return total, info["end_reason"]


def main(argv: list[str] | None = None) -> int:
    """Run every policy at every height over the seeds and print a table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--heights-mm", type=float, nargs="+", default=[0.0, 30.0, 50.0, 70.0])
    ap.add_argument("--seeds", type=int, default=2, help="episodes per policy and height")
    ap.add_argument("--back-off", type=float, default=2.0, help="s of reverse after a trigger")
    ap.add_argument("--sb3-steps", type=int, default=0, help="train PPO for this many steps")
    args = ap.parse_args(argv)
    env = gym.make(RIDGE_CROSSING_ID, detector_features=True)
    env.action_space.seed(0)
    policies: dict[str, Policy] = {
        "random": lambda obs, info: env.action_space.sample(),
        "forward": lambda obs, info: FORWARD,
        "detector": back_off_policy(lambda obs, info: obs[FLAG] == 1.0, args.back_off),
        "avoid": back_off_policy(lambda obs, info: info["t_contact"] is not None, args.back_off),
    }
    if args.sb3_steps > 0:
        try:
            from stable_baselines3 import PPO
        except ImportError:
            print("stable-baselines3 is not installed (pip install -e '.[rl]'): PPO skipped")
        else:
            t0 = time.perf_counter()
            model = PPO("MlpPolicy", env, seed=0, verbose=0)
            model.learn(total_timesteps=args.sb3_steps)
            print(f"PPO: {args.sb3_steps} steps in {time.perf_counter() - t0:.0f} s")
            policies["ppo"] = lambda obs, info: model.predict(obs, deterministic=True)[0]
    print(f"{'policy':<9} {'h mm':>5} {'return':>8}  ends ({args.seeds} seeds)  wall s")
    for name, policy in policies.items():
        for h_mm in args.heights_mm:
            t0 = time.perf_counter()
            results = [run_episode(env, policy, s, h_mm * 1e-3) for s in range(args.seeds)]
            mean = np.mean([r for r, _ in results])
            ends = ", ".join(f"{k} {v}" for k, v in sorted(Counter(e for _, e in results).items()))
            print(f"{name:<9} {h_mm:5.0f} {mean:8.1f}  {ends:<28} {time.perf_counter() - t0:5.1f}")
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
