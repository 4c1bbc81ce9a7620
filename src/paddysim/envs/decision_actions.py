"""Decision-level action space for PPO on paddysim/RidgeCrossing-v0
(``experiments/train_ppo.py --actions decision``).

The agent no longer steers: every ``every`` env steps (0.05 s each) it chooses between

* 0, *keep going*: full forward on both wheels for ``every`` env steps, and
* 1, *back off*: full reverse for ``back_off_s`` s, then stop until the episode ends (the
  env's safe stop ``aborted`` 1 s later, or its time limit) -- the scripted back-off
  policies' macro (:func:`paddysim.envs.policies.back_off_policy`), executed inside the wrapper.

The rewards of the env steps a decision covers are summed, so an episode's return is the
env's return of the same command sequence.  The task becomes learning a stopping rule
from the IMU history: when (if ever) to give up.  ``decision_policy`` replays the same
rule on the raw env for :func:`~paddysim.envs.policies.run_episode` (the same held-out
episodes as every other policy).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from paddysim.envs.policies import BACK_OFF_S, FORWARD, REVERSE, STOP, Policy, back_off_policy

KEEP, BACK_OFF = 0, 1


class BackOffMacro(gym.Wrapper):
    """Discrete(2): keep driving forward for ``every`` steps, or back off and stop (terminal).

    ``info["env_steps"]`` holds the env steps the decision took (1..); the observation is
    the env's after the last of them.
    """

    def __init__(self, env: gym.Env, every: int = 5, back_off_s: float = BACK_OFF_S) -> None:
        super().__init__(env)
        if every < 1:
            raise ValueError(f"every must be >= 1 env step, got {every}")
        self.action_space = gym.spaces.Discrete(2)
        self.every = every
        dt = float(env.unwrapped.dt)
        self.reverse_steps = round(back_off_s / dt)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Run one decision's env steps; rewards summed (see the class docstring)."""
        total, n = 0.0, 0
        if int(action) == KEEP:
            commands = [FORWARD] * self.every
        else:  # back off: reverse, then stop until the env ends the episode
            commands = [REVERSE] * self.reverse_steps
        i = 0
        while True:
            u = commands[i] if i < len(commands) else STOP
            obs, reward, terminated, truncated, info = self.env.step(u)
            total += float(reward)
            n += 1
            i += 1
            if terminated or truncated:
                break
            if int(action) == KEEP and i >= self.every:
                break
        info = dict(info)
        info["env_steps"] = n
        return obs, total, terminated, truncated, info


def set_forward_bias(model: Any, p_back_off: float) -> None:
    """Start the PPO policy near full forward: P(back off) = ``p_back_off`` per decision.

    SB3 initialises the action head with gain 0.01, so the logits start near 0 (a coin
    flip per decision, which backs off within a second of nearly every episode and never
    shows the agent a crossing).  Setting the head's bias makes the initial policy keep
    going with probability 1 - p per decision.
    """
    import torch  # the rl extra (stable-baselines3 brings it)

    head = model.policy.action_net
    with torch.no_grad():
        head.bias.zero_()
        head.bias[BACK_OFF] = float(np.log(p_back_off / (1.0 - p_back_off)))


def decision_policy(model: Any, venv: Any, every: int, back_off_s: float = BACK_OFF_S) -> Policy:
    """The trained stopping rule on the raw env (deterministic PPO decisions): the scripted
    back-off policy, triggered when PPO chooses *back off* at a decision step (every
    ``every`` env steps)."""
    state = {"k": 0}  # env steps of this episode so far, while still driving forward

    def trigger(obs: np.ndarray, info: dict[str, Any]) -> bool:
        if info["t"] == 0.0:
            state["k"] = 0  # a new episode
        decide = state["k"] % every == 0
        state["k"] += 1
        if not decide:
            return False
        action, _ = model.predict(venv.normalize_obs(obs[None, :]), deterministic=True)
        return int(action[0]) == BACK_OFF

    return back_off_policy(trigger, back_off_s)
