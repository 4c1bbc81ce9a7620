"""A vector env that steps several envs per worker process (``GroupedVectorEnv``).

Gymnasium's ``AsyncVectorEnv`` runs one process per env and waits for the slowest env
at every step (lockstep).  On this task a step pushing into the ridge costs 2-3 times
one in free water and a reset with its settle about 40 steps, so with one env per worker
most vector steps wait for one busy worker; and every env costs a pipe round trip and an
unpickled info per step in the main process.  ``GroupedVectorEnv`` splits ``num_envs``
envs into ``num_workers`` groups (one per core), each worker steps its group one env
after the other and sends back one message: the cost per worker averages over its envs
(the lockstep wait shrinks as the group grows) and the main process handles one message
per worker, not per env.  Semantics are those of ``SyncVectorEnv`` with next-step
autoreset (Gymnasium's default): the same seeds give the same observations, rewards,
ends and infos.

    from paddysim.envs.vector import GroupedVectorEnv, make_env_fns

    envs = GroupedVectorEnv(make_env_fns(8, info_keys=("end_reason",)), num_workers=2)

It is a Gymnasium ``VectorEnv``, not a Stable-Baselines3 ``VecEnv`` (SB3's own
``SubprocVecEnv`` is one process per env, lockstep like ``AsyncVectorEnv``); with
``autoreset_mode=SAME_STEP`` :class:`paddysim.envs.sb3.Sb3VecEnv` wraps it (or any
same-step Gymnasium vector env) for SB3.  Measurements: ``experiments/bench_env.py``,
``experiments/bench_ppo.py``, docs/env.md "Speed".
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

EnvFn = Callable[[], gym.Env]

#: Commands of the worker protocol.
_RESET, _STEP, _CLOSE = "reset", "step", "close"


def make_env_fns(num_envs: int, env_id: str | None = None, **kwargs: Any) -> list[EnvFn]:
    """``num_envs`` picklable factories of ``gym.make(env_id, **kwargs)`` (default: the
    RidgeCrossing env), for :class:`GroupedVectorEnv` or Gymnasium's vector envs."""
    from functools import partial

    from paddysim import RIDGE_CROSSING_ID

    return [partial(gym.make, env_id or RIDGE_CROSSING_ID, **kwargs) for _ in range(num_envs)]


def _worker(  # pragma: no cover - subprocess
    conn: Any, env_fns: Sequence[EnvFn], same_step: bool = False
) -> None:
    """Run a group of envs: reset / step all of them per message, next-step autoreset
    (``same_step``: an env that ends is reset in the same step, Gymnasium's SAME_STEP).
    Each env's info goes back as a tuple of dicts, merged in order by the main process."""
    envs = [fn() for fn in env_fns]
    n = len(envs)
    autoreset = np.zeros(n, dtype=bool)
    try:
        while True:
            cmd, arg = conn.recv()
            if cmd == _RESET:
                seeds, options = arg
                out = [
                    env.reset(seed=s, options=options) for env, s in zip(envs, seeds, strict=True)
                ]
                autoreset[:] = False
                conn.send((np.stack([o for o, _ in out]), [(i,) for _, i in out]))
            elif cmd == _STEP:
                obs, infos = [], []
                rewards = np.zeros(n)
                term = np.zeros(n, dtype=bool)
                trunc = np.zeros(n, dtype=bool)
                for i, (env, action) in enumerate(zip(envs, arg, strict=True)):
                    if autoreset[i]:
                        o, info = env.reset()
                    else:
                        o, rewards[i], term[i], trunc[i], info = env.step(action)
                    if same_step and (term[i] or trunc[i]):
                        final = {"final_obs": o, "final_info": info}
                        o, info = env.reset()
                        infos.append((final, info))
                    else:
                        infos.append((info,))
                    obs.append(o)
                if not same_step:
                    autoreset[:] = term | trunc
                conn.send((np.stack(obs), rewards, term, trunc, infos))
            elif cmd == _CLOSE:
                break
            else:
                raise ValueError(f"unknown command {cmd!r}")
    finally:
        for env in envs:
            env.close()
        conn.close()


class GroupedVectorEnv(VectorEnv):
    """``num_envs`` envs on ``num_workers`` processes, each stepping its group in turn.

    Args:
        env_fns: picklable factories, one per env (for example :func:`make_env_fns`).
        num_workers: worker processes (default: the CPU count, at most ``num_envs``);
            env i runs on worker ``i * num_workers // num_envs``.
        context: multiprocessing start method (default: "forkserver" where available,
            else "spawn"; MuJoCo state must not be forked into the workers).
        autoreset_mode: ``AutoresetMode.NEXT_STEP`` (default, Gymnasium's default) or
            ``SAME_STEP`` (an env that ends is reset within the same step; its last
            observation and info go to ``infos["final_obs"]`` and ``infos["final_info"]``,
            as ``SyncVectorEnv(..., autoreset_mode=SAME_STEP)``; what
            :class:`paddysim.envs.sb3.Sb3VecEnv` needs).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012

    def __init__(
        self,
        env_fns: Sequence[EnvFn],
        *,
        num_workers: int | None = None,
        context: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
    ) -> None:
        mode = AutoresetMode(autoreset_mode)
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode must be NEXT_STEP or SAME_STEP, got {mode}")
        self.autoreset_mode = mode
        if not env_fns:
            raise ValueError("GroupedVectorEnv needs at least one env factory")
        self.num_envs = len(env_fns)
        workers = num_workers if num_workers is not None else (os.cpu_count() or 1)
        if not 1 <= workers:
            raise ValueError(f"num_workers must be >= 1, got {num_workers}")
        workers = min(workers, self.num_envs)
        self.num_workers = workers
        groups = [
            [i for i in range(self.num_envs) if i * workers // self.num_envs == w]
            for w in range(workers)
        ]
        self._groups = groups
        probe = env_fns[0]()
        self.single_observation_space = probe.observation_space
        self.single_action_space = probe.action_space
        self.metadata = {**probe.metadata, "autoreset_mode": mode}
        self.render_mode = None
        probe.close()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        methods = mp.get_all_start_methods()
        ctx = mp.get_context(context or ("forkserver" if "forkserver" in methods else "spawn"))
        self._conns = []
        self._procs = []
        for group in groups:
            parent, child = ctx.Pipe()
            proc = ctx.Process(
                target=_worker,
                args=(child, [env_fns[i] for i in group], mode == AutoresetMode.SAME_STEP),
                daemon=True,
            )
            proc.start()
            child.close()
            self._conns.append(parent)
            self._procs.append(proc)
        self._closed = False

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every env; ``seed`` as ``SyncVectorEnv`` (int: seed + i for env i)."""
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"need {self.num_envs} seeds, got {len(seeds)}")
        for conn, group in zip(self._conns, self._groups, strict=True):
            conn.send((_RESET, ([seeds[i] for i in group], options)))
        obs, infos = [], {}
        for conn, group in zip(self._conns, self._groups, strict=True):
            o, group_infos = conn.recv()
            obs.append(o)
            for i, parts in zip(group, group_infos, strict=True):
                for info in parts:
                    infos = self._add_info(infos, info, i)
        return np.concatenate(obs), infos

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every env (an env whose episode ended last step resets instead)."""
        actions = np.asarray(actions)
        for conn, group in zip(self._conns, self._groups, strict=True):
            conn.send((_STEP, actions[group[0] : group[-1] + 1]))
        parts = [conn.recv() for conn in self._conns]
        infos: dict[str, Any] = {}
        for (*_, group_infos), group in zip(parts, self._groups, strict=True):
            for i, env_parts in zip(group, group_infos, strict=True):
                for info in env_parts:
                    infos = self._add_info(infos, info, i)
        obs = np.concatenate([p[0] for p in parts])
        rewards = np.concatenate([p[1] for p in parts])
        term = np.concatenate([p[2] for p in parts])
        trunc = np.concatenate([p[3] for p in parts])
        return obs, rewards, term, trunc, infos

    def close_extras(self, **kwargs: Any) -> None:
        """Stop the workers (their envs are closed there)."""
        if self._closed:
            return
        self._closed = True
        for conn in self._conns:
            try:
                conn.send((_CLOSE, None))
            except (BrokenPipeError, EOFError):
                pass
        for proc in self._procs:
            proc.join(timeout=10)
        for conn in self._conns:
            conn.close()


def make_grouped_vector_env(
    num_envs: int,
    *,
    num_workers: int | None = None,
    autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
    **env_kwargs: Any,
) -> GroupedVectorEnv:
    """The registered vector entry point of ``paddysim/RidgeCrossing-v0``:
    ``gym.make_vec("paddysim/RidgeCrossing-v0", num_envs, vectorization_mode=
    "vector_entry_point", num_workers=2, **env_kwargs)`` gives a
    :class:`GroupedVectorEnv` of ``num_envs`` envs made with ``env_kwargs`` (each env is
    the registered one, ``TimeLimit`` included)."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
        raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
    return GroupedVectorEnv(
        make_env_fns(num_envs, **env_kwargs),
        num_workers=num_workers,
        autoreset_mode=autoreset_mode,
    )
