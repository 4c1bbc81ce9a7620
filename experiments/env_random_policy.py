"""Example: scripted and random policies on paddysim/RidgeCrossing-v0, returns per height.

Policies (actions are the two wheel commands in [-1, 1]):

* ``random``: uniform random commands (the env's ``action_space.sample()``, seeded);
* ``forward``: full forward always (push through);
* ``detector``: full forward until the online detector's collision flag (observation
  index 14) turns 1, then back off at full reverse for ``--back-off`` s and stop;
* ``avoid``: like ``detector`` but backs off at the first ground-truth ridge contact from
  ``info`` (privileged, whatever the height: the return of always avoiding, a
  reference rather than a real policy).

Prints, per policy and ridge height, the mean return and how the episodes ended.  The
policies and runners are :mod:`paddysim.envs.policies` (shared with ``train_ppo.py``,
``risk_policy.py``, ``reaction_budget.py`` and ``policy_table.py``).  PPO: ``train_ppo.py``.

    python experiments/env_random_policy.py [--heights-mm 0 30 50 70] [--seeds 2]
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import gymnasium as gym
import numpy as np

import paddysim
from paddysim.envs.policies import BACK_OFF_S, Policy, run_episode, scripted_policies


def main(argv: list[str] | None = None) -> int:
    """Run every policy at every height over the seeds and print a table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--heights-mm", type=float, nargs="+", default=[0.0, 30.0, 50.0, 70.0])
    ap.add_argument("--seeds", type=int, default=2, help="episodes per policy and height")
    ap.add_argument("--back-off", type=float, default=BACK_OFF_S, help="s of reverse")
    args = ap.parse_args(argv)
    env = gym.make(paddysim.RIDGE_CROSSING_ID, detector_features=True)
    env.action_space.seed(0)
    policies: dict[str, Policy] = {"random": lambda obs, info: env.action_space.sample()}
    policies.update(scripted_policies(args.back_off))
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
