"""The decision-level action wrapper PPO trains on (paddysim.envs.decision_actions)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from paddysim.envs import RIDGE_CROSSING_ID
from paddysim.envs.decision_actions import BACK_OFF, KEEP, BackOffMacro
from paddysim.envs.policies import FORWARD, REVERSE, STOP

pytestmark = pytest.mark.sim  # every test here steps MuJoCo or uses a fixture that does


def _env() -> gym.Env:
    return gym.make(RIDGE_CROSSING_ID, ridge_height_m=0.0, settle_s=0.5)


def test_keep_runs_every_steps_forward_with_the_rewards_summed():
    every = 4
    wrapped = BackOffMacro(_env(), every=every)
    raw = _env()
    wrapped.reset(seed=61000)
    raw.reset(seed=61000)
    for _ in range(3):
        obs, total, term, trunc, info = wrapped.step(KEEP)
        assert info["env_steps"] == every
        steps = [raw.step(FORWARD) for _ in range(every)]
        assert total == pytest.approx(sum(s[1] for s in steps), rel=0, abs=1e-12)
        assert np.array_equal(obs, steps[-1][0])  # the observation after the last step
        assert not (term or trunc)


def test_back_off_reverses_then_stops_until_the_episode_ends():
    wrapped = BackOffMacro(_env(), every=5, back_off_s=0.5)
    raw = _env()
    wrapped.reset(seed=61001)
    raw.reset(seed=61001)
    _, total, term, trunc, info = wrapped.step(BACK_OFF)
    assert term or trunc  # a back-off is the episode's last decision
    n = info["env_steps"]
    reverse_steps = round(0.5 / float(raw.unwrapped.dt))
    assert n > reverse_steps
    expected = 0.0
    for k in range(n):
        expected += raw.step(REVERSE if k < reverse_steps else STOP)[1]
    assert total == pytest.approx(expected, rel=0, abs=1e-9)


def test_every_must_be_positive():
    with pytest.raises(ValueError, match="every must be >= 1"):
        BackOffMacro(_env(), every=0)
