"""``paddysim policy evaluate``: a named policy's mean return on the ridge-crossing task.

    paddysim policy evaluate forward --episodes 20 --seed 51000
    paddysim policy evaluate ppo --episodes 100 --seed 51000 --json

Episode i is ``reset(seed=S + i)`` of the registered env with its default task, the same
episodes for every policy (:mod:`paddysim.envs.policy_runs`).  Prints the mean return and
its 95 % Student-t interval and the episode ends; ``--json`` prints
``{"returns": [...], "end_reasons": [...], "mean": ..., "ci95": [lo, hi], ...}``.  Exit
codes: 0 done, 2 bad input.  ``ppo`` runs the shipped weights with numpy (no torch).
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

from paddysim.commands._bounds import bounded_int
from paddysim.errors import UsageError

#: The names of :data:`paddysim.envs.policy_runs.POLICY_NAMES` (kept here so that
#: ``--help`` imports nothing heavy; tests check they agree).
NAMES = ("random", "forward", "avoid", "backoff", "ppo")
#: Largest --episodes (about 1 s of CPU per episode).
MAX_EPISODES = 100_000


def add_parser(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Register ``paddysim policy``."""
    p = subparsers.add_parser(
        "policy",
        help="evaluate a named policy on the ridge-crossing env (mean return, interval)",
        description="Run policies on paddysim/RidgeCrossing-v0 (random, forward, avoid) and "
        "paddysim/RidgeDecision-v0 (backoff, ppo) on the same seeded episodes.",
    )
    sub = p.add_subparsers(dest="policy_command", required=True, help="what to do")
    e = sub.add_parser(
        "evaluate",
        help="mean return of a policy over N episodes",
        description="Episode i resets with seed S + i (the env's default heights 0-70 mm "
        "and run-ups 0.10-0.80 m).",
    )
    e.add_argument("name", choices=NAMES, help="the policy")
    e.add_argument(
        "--episodes",
        type=bounded_int(1, MAX_EPISODES),
        default=20,
        help=f"episodes, 1-{MAX_EPISODES} (default 20)",
    )
    e.add_argument("--seed", type=bounded_int(0, 2**31 - 1), default=0, help="first reset seed")
    e.add_argument("--json", action="store_true", help="print the returns as JSON")
    e.add_argument(
        "--policy-file",
        type=Path,
        metavar="FILE.npz",
        help="ppo: these exported weights instead of the shipped ones",
    )
    e.add_argument("--no-progress", action="store_true", help="no progress bar")
    e.set_defaults(func=run)


def mean_interval(values: list[float]) -> tuple[float, float | None, float | None]:
    """Mean and 95 % Student-t interval of ``values`` (None bounds for one value)."""
    from detector.stats import t_interval

    return t_interval(values)


def run(args: argparse.Namespace) -> int:
    """Evaluate the policy and print the result."""
    if args.policy_file is not None:
        if args.name != "ppo":
            raise UsageError("--policy-file is for the ppo policy only")
        if not args.policy_file.is_file():
            raise UsageError(f"--policy-file {args.policy_file}: no such file")
    from paddysim.envs.policy_runs import run_episodes

    try:
        episodes = run_episodes(
            args.name,
            args.episodes,
            args.seed,
            policy_file=str(args.policy_file) if args.policy_file else None,
            progress=not args.no_progress and not args.json,
        )
    except (ValueError, FileNotFoundError) as exc:  # a bad weights file, none shipped
        raise UsageError(" ".join(str(exc).split())) from None
    returns = [e.ret for e in episodes]
    mean, lo, hi = mean_interval(returns)
    ends = Counter(e.end_reason for e in episodes)
    if args.json:
        doc = {
            "policy": args.name,
            "seed": args.seed,
            "episodes": args.episodes,
            "returns": returns,
            "end_reasons": [e.end_reason for e in episodes],
            "ridge_heights_mm": [round(e.ridge_height_m * 1000.0, 3) for e in episodes],
            "run_ups_m": [round(e.run_up_m, 4) for e in episodes],
            "mean": mean,
            "ci95": [lo, hi],
            "interval": "student-t",
        }
        print(json.dumps(doc))
        return 0
    interval = f"[{lo:.1f}, {hi:.1f}]" if lo is not None else "(one episode: no interval)"
    end_text = ", ".join(f"{k} {v}" for k, v in sorted(ends.items()))
    print(
        f"{args.name}: mean return {mean:.1f} {interval} (95 % t-interval) over "
        f"{args.episodes} episodes, seeds {args.seed}-{args.seed + args.episodes - 1}; "
        f"ends: {end_text}"
    )
    return 0
