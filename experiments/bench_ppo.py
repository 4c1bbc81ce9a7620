"""Stable-Baselines3 PPO training throughput on paddysim/RidgeCrossing-v0 (issue 17 item 3).

Env steps per second of wall time of ``PPO.learn`` (rollouts and updates together, as a
user gets them), per vector-env setting, features off, lean info
(``info_keys=("end_reason",)``), the env's continuous wheel commands, default heights and
run-ups, reset seeds from 60000 (env_training):

* ``1 env``: SB3's ``DummyVecEnv`` of one env (in the main process);
* ``4 in-process``: ``DummyVecEnv`` of 4 envs (what ``train_ppo.py`` uses);
* ``N async``: Gymnasium's ``AsyncVectorEnv`` (one process per env, SAME_STEP autoreset)
  through :class:`paddysim.envs.sb3.Sb3VecEnv`;
* ``N grouped``: :class:`paddysim.envs.vector.GroupedVectorEnv` (N envs on 2 worker
  processes) through the same adapter;
* ``N subproc``: SB3's own ``SubprocVecEnv`` (one process per env).

Each setting learns ``--steps`` env steps after a warm-up rollout (worker start and first
resets are not timed); PPO: ``MlpPolicy`` 64 x 64, rollouts of 1024 env steps in all
(n_steps = 1024 / N), minibatch 256, 10 epochs, torch on one thread.  The settings run
``--repeats`` times in turn (alternating, so a change of machine load hits all of
them).  Printed: env steps/s per run, its median, the ratio to one env, and the main
process's CPU time per env step.  Speed numbers belong here, not in the tests.

    python experiments/bench_ppo.py [--steps 6144] [--repeats 2] [--settings ...]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from typing import Any

SETTINGS = ("1 env", "4 in-process", "2 async", "4 async", "4 grouped", "8 grouped", "4 subproc")
ROLLOUT = 1024  # env steps per PPO rollout, over all envs
SEED = 60_000  # env_training
ENV_ID = "paddysim:paddysim/RidgeCrossing-v0"


def make_venv(setting: str) -> Any:
    """The SB3 VecEnv of one setting."""
    import gymnasium as gym
    from gymnasium.vector import AutoresetMode
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    from paddysim.envs.sb3 import Sb3VecEnv
    from paddysim.envs.vector import GroupedVectorEnv, make_env_fns

    n_text, kind = setting.split(" ", 1)
    n = int(n_text)
    # the module prefix imports paddysim (and so registers the env) in every worker process
    fns = make_env_fns(n, ENV_ID, info_keys=("end_reason",))
    if kind in ("env", "in-process"):
        return DummyVecEnv(fns)
    if kind == "subproc":
        return SubprocVecEnv(fns, start_method="forkserver")
    if kind == "async":
        return Sb3VecEnv(
            gym.vector.AsyncVectorEnv(
                fns, context="forkserver", autoreset_mode=AutoresetMode.SAME_STEP
            )
        )
    if kind == "grouped":
        return Sb3VecEnv(
            GroupedVectorEnv(fns, num_workers=2, autoreset_mode=AutoresetMode.SAME_STEP)
        )
    raise SystemExit(f"error: unknown setting {setting!r} (choose from {', '.join(SETTINGS)})")


def run(setting: str, steps: int) -> tuple[float, float]:
    """(env steps/s of wall time, main-process CPU ms per env step) of one timed learn."""
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    venv = make_venv(setting)
    try:
        venv.seed(SEED)
        n = venv.num_envs
        model = PPO(
            "MlpPolicy",
            venv,
            n_steps=ROLLOUT // n,
            batch_size=256,
            seed=0,
            device="cpu",
            verbose=0,
        )
        model.learn(ROLLOUT)  # warm-up: workers started, first resets done
        t0, c0 = time.perf_counter(), time.process_time()
        model.learn(steps, reset_num_timesteps=False)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        done = model.num_timesteps - ROLLOUT
    finally:
        venv.close()
    return done / wall, 1e3 * cpu / done


def main(argv: list[str] | None = None) -> int:
    """Run every setting ``--repeats`` times in turn and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=6 * ROLLOUT, help="timed env steps per run")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--settings", nargs="+", default=list(SETTINGS))
    args = ap.parse_args(argv)
    if args.steps < ROLLOUT or args.repeats < 1:
        ap.error(f"--steps must be >= {ROLLOUT} and --repeats >= 1")
    for s in args.settings:
        if s not in SETTINGS:
            ap.error(f"unknown setting {s!r}; choose from {', '.join(SETTINGS)}")
    print(f"load average before: {os.getloadavg()[0]:.1f}; {args.steps} timed env steps per run")
    speeds: dict[str, list[float]] = {s: [] for s in args.settings}
    cpus: dict[str, list[float]] = {s: [] for s in args.settings}
    for r in range(args.repeats):
        for s in args.settings:
            v, c = run(s, args.steps)
            speeds[s].append(v)
            cpus[s].append(c)
            print(f"run {r + 1}: {s:<13} {v:7.0f} env steps/s, main CPU {c:.2f} ms/step")
    base = statistics.median(speeds["1 env"]) if "1 env" in speeds else None
    print(f"load average after: {os.getloadavg()[0]:.1f}")
    print("| setting | env steps/s (runs) | median | x one env | main CPU ms/step |")
    print("|---|---|---|---|---|")
    for s in args.settings:
        med = statistics.median(speeds[s])
        ratio = f"{med / base:.2f}" if base else "-"
        runs = ", ".join(f"{v:.0f}" for v in speeds[s])
        cpu = statistics.median(cpus[s])
        print(f"| {s} | {runs} | {med:.0f} | {ratio} | {cpu:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
