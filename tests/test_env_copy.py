"""The env as Gymnasium users expect (issue 28): a step after the episode ended raises
(it would pay the end rewards again), and copying or pickling an env is refused loudly
(a copy's physics would silently differ from the original's)."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from paddysim.envs import RidgeCrossingEnv
from paddysim.physics.params import PAPER_RUN_UP_M

pytestmark = pytest.mark.sim  # every test here steps MuJoCo or uses a fixture that does

FORWARD = np.ones(2)


def _short_env() -> RidgeCrossingEnv:
    return RidgeCrossingEnv(
        ridge_height_m=0.05, run_up_m=PAPER_RUN_UP_M, settle_s=0.0, time_limit_s=0.5
    )


def test_a_step_after_the_end_raises_until_reset() -> None:
    env = _short_env()
    env.reset(seed=3)
    ended, steps = False, 0
    while not ended:
        _, _, terminated, truncated, _ = env.step(FORWARD)
        ended, steps = terminated or truncated, steps + 1
    assert steps == 10
    with pytest.raises(RuntimeError, match="the episode has ended"):
        env.step(FORWARD)
    env.reset(seed=3)
    _, _, terminated, truncated, _ = env.step(FORWARD)  # a new episode steps again
    assert not (terminated or truncated)


@pytest.mark.parametrize("how", ["deepcopy", "copy", "pickle"])
def test_copying_an_env_is_refused_loudly(how) -> None:
    env = _short_env()
    env.reset(seed=1)
    env.step(FORWARD)
    do = {"deepcopy": copy.deepcopy, "copy": copy.copy, "pickle": pickle.dumps}[how]
    with pytest.raises(TypeError, match="cannot be copied or pickled"):
        do(env)
    _, _, terminated, truncated, _ = env.step(FORWARD)  # the original is untouched
    assert not (terminated or truncated)
