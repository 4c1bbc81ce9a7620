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
helpers here (``back_off_policy``, ``run_episode``, ``scripted_policies``, ``summarize``,
``episode_heights_mm``, ``band_table``) are shared by
``train_ppo.py``, ``risk_policy.py`` and ``reaction_budget.py``.  PPO: ``train_ppo.py``.

    python experiments/env_random_policy.py [--heights-mm 0 30 50 70] [--seeds 2]
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

import paddysim
from paddysim.envs.ridge_crossing import OBS_DETECTOR

Policy = Callable[[np.ndarray, dict[str, Any]], np.ndarray]
FORWARD = np.ones(2)
REVERSE = -np.ones(2)
STOP = np.zeros(2)
FLAG = OBS_DETECTOR.start + 4  # collision flag in the observation (history=1)
BACK_OFF_S = 2.0  # s of full reverse after a trigger: clears a 55-60 mm ridge (docs/env.md)


def back_off_policy(
    trigger: Callable[[np.ndarray, dict[str, Any]], bool], back_off_s: float = BACK_OFF_S
) -> Policy:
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
        return REVERSE if info["t"] < t0 + back_off_s - 1e-9 else STOP

    return policy


def scripted_policies(back_off_s: float = BACK_OFF_S) -> dict[str, Policy]:
    """full forward, always-avoid (privileged contact) and detector-flag back-off."""
    return {
        "forward": lambda obs, info: FORWARD,
        "avoid": back_off_policy(lambda obs, info: info["t_contact"] is not None, back_off_s),
        "detector": back_off_policy(lambda obs, info: bool(obs[FLAG] == 1.0), back_off_s),
    }


def run_episode(
    env: gym.Env, policy: Policy, seed: int, height_m: float | None = None
) -> tuple[float, str]:
    """Return and end reason of one episode (height from the env's range when None)."""
    options = None if height_m is None else {"ridge_height_m": height_m}
    obs, info = env.reset(seed=seed, options=options)
    total = 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        total += float(reward)
        if terminated or truncated:
            return total, info["end_reason"]


def summarize(results: list[tuple[float, str]]) -> dict[str, Any]:
    """Mean return, its standard error, the end reasons and the returns of some episodes
    (``run_episode`` results)."""
    r = np.array([x for x, _ in results])
    ends = Counter(e for _, e in results)
    return {
        "mean": float(r.mean()),
        "sem": float(r.std(ddof=1) / np.sqrt(r.size)) if r.size > 1 else 0.0,
        "ends": dict(sorted(ends.items())),
        "returns": r.tolist(),
    }


#: Height bands of the per-band tables, mm: crossable, mixed (the paper's 50 mm), strands.
BANDS_MM = ((0.0, 45.0), (45.0, 55.0), (55.0, 70.0))


def episode_heights_mm(seeds: Sequence[int]) -> np.ndarray:
    """The ridge height (mm) each reset seed draws from the env's default range (a reset
    seed fixes the episode's height whatever the env's other options)."""
    env = gym.make(paddysim.RIDGE_CROSSING_ID, settle_s=0.0)
    heights = np.array([1e3 * env.reset(seed=s)[1]["ridge_height"] for s in seeds])
    env.close()
    return heights


def band_table(returns: dict[str, Sequence[float]], heights_mm: np.ndarray) -> str:
    """Markdown table of the mean return (+- s.e.) per ``BANDS_MM`` band and policy; the
    last band includes its upper edge."""
    head = " | ".join(f"{lo:g}-{hi:g} mm" for lo, hi in BANDS_MM)
    lines = [f"| policy | {head} |", "|---" * (len(BANDS_MM) + 1) + "|"]
    top = BANDS_MM[-1][1]
    masks = [(heights_mm >= lo) & (heights_mm < hi + (hi == top)) for lo, hi in BANDS_MM]
    lines.append("| episodes | " + " | ".join(str(int(m.sum())) for m in masks) + " |")
    for name, r in returns.items():
        ret = np.asarray(r, dtype=float)
        cells = [
            f"{ret[m].mean():.1f} +- {ret[m].std(ddof=1) / np.sqrt(m.sum()):.1f}"
            if m.sum() > 1
            else (f"{ret[m].mean():.1f}" if m.any() else "-")
            for m in masks
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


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
