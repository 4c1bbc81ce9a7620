"""A Stable-Baselines3 ``VecEnv`` over a Gymnasium vector env (the ``rl`` extra).

SB3 trains on its own ``VecEnv`` interface; :class:`Sb3VecEnv` puts one in front of any
Gymnasium ``VectorEnv`` that resets an ended env within the same step
(``autoreset_mode=SAME_STEP``): :class:`paddysim.envs.vector.GroupedVectorEnv` (several
envs per worker process) or Gymnasium's ``AsyncVectorEnv`` / ``SyncVectorEnv``.  The last
observation of an ended episode goes to ``info["terminal_observation"]`` and a time-limit
end sets ``info["TimeLimit.truncated"]``, as SB3's own vector envs do; the other info
keys are the env's (of the final step when the episode ended).

    from gymnasium.vector import AutoresetMode
    from paddysim.envs.sb3 import Sb3VecEnv
    from paddysim.envs.vector import GroupedVectorEnv, make_env_fns

    venv = Sb3VecEnv(GroupedVectorEnv(make_env_fns(4, info_keys=("end_reason",)),
                                      num_workers=2, autoreset_mode=AutoresetMode.SAME_STEP))
    PPO("MlpPolicy", venv).learn(100_000)

Importing this module needs stable-baselines3.  Measured: ``experiments/bench_ppo.py``,
docs/env.md "Speed".
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvStepReturn


def split_infos(infos: dict[str, Any], n: int) -> list[dict[str, Any]]:
    """Gymnasium's batched info dict (values with ``_key`` masks, nested dicts batched the
    same way) as one dict per env."""
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    for key, value in infos.items():
        if key.startswith("_"):
            continue
        mask = infos.get(f"_{key}", np.ones(n, dtype=bool))
        if isinstance(value, dict):
            inner = split_infos(value, n)
            for i in range(n):
                if mask[i]:
                    out[i][key] = inner[i]
            continue
        for i in range(n):
            if mask[i]:
                v = value[i]
                out[i][key] = v.item() if isinstance(v, np.generic) else v
    return out


class Sb3VecEnv(VecEnv):
    """SB3 ``VecEnv`` over a same-step-autoreset Gymnasium vector env.

    Args:
        envs: the vector env (``metadata["autoreset_mode"]`` must be SAME_STEP).
    """

    def __init__(self, envs: VectorEnv) -> None:
        mode = envs.metadata.get("autoreset_mode")
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                f"Sb3VecEnv needs a vector env with autoreset_mode=SAME_STEP, got {mode}"
            )
        self.envs = envs
        self._actions: np.ndarray | None = None
        super().__init__(envs.num_envs, envs.single_observation_space, envs.single_action_space)

    def reset(self) -> np.ndarray:
        """Reset every env (with the seeds and options given to ``seed`` / ``set_options``)."""
        seeds = [s if s is None else int(s) for s in self._seeds]
        seed: Any = None if all(s is None for s in seeds) else seeds
        obs, infos = self.envs.reset(seed=seed, options=self._options[0] or None)
        self.reset_infos = split_infos(infos, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions of the next :meth:`step_wait`."""
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        """Step every env; an ended env's observation is its next episode's first."""
        if self._actions is None:
            raise RuntimeError("step_async() before step_wait()")
        obs, rewards, term, trunc, infos = self.envs.step(self._actions)
        self._actions = None
        per_env = split_infos(infos, self.num_envs)
        dones = term | trunc
        out: list[dict[str, Any]] = []
        for i, info in enumerate(per_env):
            if dones[i]:
                final = dict(info.get("final_info", {}))
                final["terminal_observation"] = info["final_obs"]
                final["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
                self.reset_infos[i] = {
                    k: v for k, v in info.items() if k not in ("final_info", "final_obs")
                }
                out.append(final)
            else:
                out.append(info)
        return obs, rewards.astype(np.float32), dones, out

    def close(self) -> None:
        """Close the vector env (and its workers)."""
        self.envs.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """Not available across worker processes (SB3 asks only for ``render_mode``)."""
        if attr_name == "render_mode":
            return [None] * len(self._get_indices(indices))
        raise AttributeError(f"Sb3VecEnv does not reach into its workers for {attr_name!r}")

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Not available across worker processes."""
        raise AttributeError(f"Sb3VecEnv cannot set {attr_name!r} in its workers")

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        """Not available across worker processes."""
        raise AttributeError(f"Sb3VecEnv cannot call {method_name!r} in its workers")

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """False for every env (wrappers live in the workers' env factories)."""
        return [False] * len(self._get_indices(indices))

    def _get_indices(self, indices: Any) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return list(indices)
