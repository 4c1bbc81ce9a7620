"""The named policies of ``paddysim policy evaluate`` and the benchmark, and their episodes.

Every policy meets the same episodes: episode i is ``reset(seed=seed + i)`` of the
registered env with its default task (heights 0-70 mm, run-ups 0.10-0.80 m), so a seed
fixes the ridge height, the simulator's seed and the run-up whatever the policy.

* ``random``: uniform wheel commands in [-1, 1] every step (low-level env), drawn from
  ``numpy.random.default_rng([seed + i, RANDOM_STREAM])``;
* ``forward``: full forward on both wheels (low-level env);
* ``avoid``: full forward until the first true ridge contact (privileged: ground truth),
  then the back-off (2 s of full reverse, then stop): the safe choice on every ridge;
* ``backoff``: the hand-written rule on ``paddysim/RidgeDecision-v0``: back off once
  p_stranded exceeds the threshold the reward's costs set
  (:mod:`paddysim.envs.backoff_rule`);
* ``ppo``: the shipped learnt policy on ``paddysim/RidgeDecision-v0``, numpy only
  (:func:`paddysim.envs.mlp_policy.shipped_policy`).

A decision-level episode's return is the low-level env's return of the same commands
(:class:`~paddysim.envs.decision_actions.BackOffMacro` sums them), so the returns compare.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from paddysim import RIDGE_CROSSING_ID, RIDGE_DECISION_ID
from paddysim.envs.backoff_rule import RiskThresholdRule, back_off_values
from paddysim.envs.params import RidgeCrossingParams
from paddysim.envs.policies import BACK_OFF_S, FORWARD, back_off_policy, run_episode_info
from paddysim.physics.params import RidgeParams

#: The names ``paddysim policy evaluate`` takes.
POLICY_NAMES = ("random", "forward", "avoid", "backoff", "ppo")
#: Second entry of the random policy's seed sequence (its stream apart from the env's).
RANDOM_STREAM = 7


@dataclass(frozen=True)
class Episode:
    """One episode's reset seed, return, end (``info["end_reason"]``), ridge height (m)
    and run-up (m)."""

    seed: int
    ret: float
    end_reason: str
    ridge_height_m: float
    run_up_m: float


#: A decision-level actor: decision observation -> 0 (keep going) or 1 (back off).
Actor = Callable[[np.ndarray], int]


def default_back_off_threshold() -> float:
    """p* of the default task and ridge (:func:`~paddysim.envs.backoff_rule.back_off_values`)."""
    return back_off_values(RidgeCrossingParams(), RidgeParams(), BACK_OFF_S).threshold


def actor(name: str, policy_file: str | None = None) -> Actor:
    """The decision-level actor of ``backoff`` or ``ppo`` (``policy_file``: a ``.npz`` of
    :class:`~paddysim.envs.mlp_policy.MlpPolicy` instead of the shipped one)."""
    from paddysim.envs.mlp_policy import MlpPolicy, shipped_policy

    if name == "backoff":
        return RiskThresholdRule(default_back_off_threshold()).act
    if name == "ppo":
        policy = MlpPolicy.load(policy_file) if policy_file else shipped_policy()
        return policy.act
    raise ValueError(f"{name!r} is not a decision-level policy (backoff, ppo)")


def _low_level(name: str) -> Callable[[int], Callable[[np.ndarray, dict[str, Any]], np.ndarray]]:
    """Per-episode factory (reset seed -> policy) of a low-level policy."""
    if name == "forward":
        return lambda seed: lambda obs, info: FORWARD
    if name == "avoid":
        return lambda seed: back_off_policy(lambda obs, info: info["t_contact"] is not None)
    if name == "random":

        def random_policy(seed: int) -> Callable[[np.ndarray, dict[str, Any]], np.ndarray]:
            rng = np.random.default_rng([seed, RANDOM_STREAM])
            return lambda obs, info: rng.uniform(-1.0, 1.0, size=2)

        return random_policy
    raise ValueError(f"unknown policy {name!r} (choose from {', '.join(POLICY_NAMES)})")


def run_episodes(
    name: str,
    episodes: int,
    seed: int,
    *,
    policy_file: str | None = None,
    decision_actor: Actor | None = None,
    decision_kwargs: dict[str, Any] | None = None,
    progress: bool = True,
) -> list[Episode]:
    """``episodes`` episodes of the policy ``name`` (:data:`POLICY_NAMES`, or any label
    with ``decision_actor``), episode i reset with ``seed + i``; ``decision_kwargs``: the
    decision-level env's keywords (``wheels=False``: the IMU-only task)."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    decision = decision_actor is not None or name in ("backoff", "ppo")
    act = decision_actor or (actor(name, policy_file) if decision else None)
    make = _low_level(name) if not decision else None
    if decision:
        env = gym.make(RIDGE_DECISION_ID, **(decision_kwargs or {}))
    else:
        env = gym.make(RIDGE_CROSSING_ID)
    out = []
    try:
        for i in tqdm(range(episodes), desc=name, disable=not progress, mininterval=5.0):
            s = seed + i
            if make is not None:
                policy = make(s)
            else:  # a decision-level actor reads the observation only
                policy = lambda obs, info: act(obs)  # noqa: E731
            total, info = run_episode_info(env, policy, s)
            out.append(
                Episode(
                    seed=s,
                    ret=total,
                    end_reason=str(info["end_reason"]) or "truncated",
                    ridge_height_m=float(info["ridge_height"]),
                    run_up_m=float(info["run_up"]),
                )
            )
    finally:
        env.close()
    return out
