"""The policy table (paddysim.envs.policies, experiments/policy_table.py): a back-off
replayed from the cached forward run's trigger step gives the return of running the
policy from the reset."""

from __future__ import annotations

import gymnasium as gym
import pytest

from paddysim.envs import RIDGE_CROSSING_ID
from paddysim.envs.policies import (
    Episodes,
    avoid_trigger,
    back_off_policy,
    clock_trigger,
    run_episode,
    run_policies,
)

pytestmark = pytest.mark.sim  # every test here steps MuJoCo or uses a fixture that does


def test_replayed_back_off_equals_the_policy_run() -> None:
    kw = {"settle_s": 0.5, "ridge_height_range_m": (0.05, 0.07), "run_up_range_m": (0.1, 0.2)}
    episodes = Episodes(**kw)
    policies = {"avoid": (avoid_trigger, 1.5), "clock": (clock_trigger(1.0), 2.0)}
    runs, fwd = run_policies(episodes, [7, 8], policies, "test")
    env = gym.make(RIDGE_CROSSING_ID, **kw)
    for i, seed in enumerate((7, 8)):
        avoid = back_off_policy(lambda o, info: info["t_contact"] is not None, 1.5)
        clock = back_off_policy(lambda o, info: info["t"] >= 1.0 - 1e-9, 2.0)
        assert (runs["avoid"][i]["return"], runs["avoid"][i]["end"]) == run_episode(
            env, avoid, seed
        )
        assert (runs["clock"][i]["return"], runs["clock"][i]["end"]) == run_episode(
            env, clock, seed
        )
        assert runs["clock"][i]["k"] == 20  # 1.0 s of 0.05 s steps
        assert runs["avoid"][i]["k"] is not None
        assert fwd[i]["seed"] == seed and 0.05 <= fwd[i]["ridge_height"] <= 0.07
