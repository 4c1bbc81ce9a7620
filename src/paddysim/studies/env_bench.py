"""What the env benchmarks measure with (``experiments/bench_env.py``): the CPU time of
every env step, the forward drive of a vector env, and the lockstep bound of two workers.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np


class CpuClock(gym.Wrapper):
    """Records the CPU time (s) of every step, a triggered reset counted in its step."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.step_cpu: list[float] = []

    def reset(self, **kwargs):
        c = time.process_time()
        out = self.env.reset(**kwargs)
        if self.step_cpu:
            self.step_cpu[-1] += time.process_time() - c
        return out

    def step(self, action):
        c = time.process_time()
        out = self.env.step(action)
        self.step_cpu.append(time.process_time() - c)
        return out

    def cpu_times(self) -> list[float]:
        """CPU s of each step so far."""
        return list(self.step_cpu)


def time_forward(envs, steps: int, seed: int, num_envs: int) -> tuple[float, float]:
    """Reset ``envs`` with ``seed`` and drive them full forward for ``steps`` env steps in
    all: wall env steps/s and the main process's CPU s per vector step."""
    forward = np.ones((num_envs, 2))
    envs.reset(seed=seed)
    n = steps // num_envs
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n):
        envs.step(forward)
    return n * num_envs / (time.perf_counter() - t0), (time.process_time() - c0) / n


def lockstep_bound(cpu: np.ndarray) -> float:
    """Speed-up of 2 lockstep workers fed the two halves of a one-env run."""
    half = cpu.size // 2
    a, b = cpu[:half], cpu[half : 2 * half]
    return float((a.sum() + b.sum()) / np.maximum(a, b).sum())
