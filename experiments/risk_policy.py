"""Risk-triggered back-off (issue 9 item 3) against full forward, always-avoid and the oracle.

The scripted policy drives full forward; when the env's newest stranding-risk estimate
(``info["p_stranded"]``, detector features on) exceeds a threshold it reverses at full
speed for ``back_off_s`` (default 2 s) and stops.  The threshold and the reverse duration
are chosen on training seeds (60000.., heights from the env's default range) from
``--thresholds`` x ``--back-offs`` by mean return, then the chosen
policy is scored once on held-out seeds (50000..) beside full forward, always-avoid
(privileged: back off at the first true contact) and the oracle (per episode the better
of those two).  Writes ``--out``/risk_policy.{md,json}.

    python experiments/risk_policy.py [--train-episodes 30] [--eval-episodes 50]
        [--thresholds 0.45 0.5 ...] [--back-offs 2.0 ...]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import paddysim
from detector.fileio import atomic_path
from paddysim.envs.policies import (
    BACK_OFF_S,
    Policy,
    band_table,
    episode_heights_mm,
    risk_back_off,
    run_episode,
    scripted_policies,
    summarize,
)

TRAIN_SEED, EVAL_SEED = 60000, 50000
THRESHOLDS = (0.3, 0.5, 0.7)


def _returns(env: gym.Env, policy: Policy, seeds: range, desc: str) -> list[tuple[float, str]]:
    return [run_episode(env, policy, s) for s in tqdm(seeds, desc=desc, mininterval=10.0)]


def main(argv: list[str] | None = None) -> int:
    """Tune the threshold on training seeds, score on held-out seeds, write the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--thresholds", type=float, nargs="+", default=list(THRESHOLDS))
    ap.add_argument(
        "--back-offs", type=float, nargs="+", default=[BACK_OFF_S], help="s of reverse (grid)"
    )
    ap.add_argument("--train-episodes", type=int, default=30)
    ap.add_argument("--eval-episodes", type=int, default=50)
    ap.add_argument("--out", type=Path, default=Path("experiments/results/risk_policy"))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    env = gym.make(paddysim.RIDGE_CROSSING_ID, detector_features=True)
    train = range(TRAIN_SEED, TRAIN_SEED + args.train_episodes)
    tuning: dict[tuple[float, float], float] = {}
    for bo in args.back_offs:
        for th in args.thresholds:
            res = _returns(env, risk_back_off(th, bo), train, f"p>{th:g}, {bo:g} s")
            tuning[(th, bo)] = float(np.mean([r for r, _ in res]))
            print(
                f"training seeds: p > {th:g}, reverse {bo:g} s: mean return {tuning[(th, bo)]:.1f}"
            )
    best, best_bo = max(tuning, key=lambda k: tuning[k])
    held = range(EVAL_SEED, EVAL_SEED + args.eval_episodes)
    scripted = scripted_policies()
    raw = {
        f"risk (p > {best:g}, reverse {best_bo:g} s)": _returns(
            env, risk_back_off(best, best_bo), held, "risk"
        ),
        "forward": _returns(env, scripted["forward"], held, "forward"),
        "avoid": _returns(env, scripted["avoid"], held, "avoid"),
    }
    raw["oracle"] = [
        max(f, a, key=lambda x: x[0]) for f, a in zip(raw["forward"], raw["avoid"], strict=True)
    ]
    rows = [{"policy": k, **summarize(v)} for k, v in raw.items()]
    n = args.eval_episodes
    lines = [
        f"| policy | mean return ({n} held-out episodes) | +- s.e. | ends |",
        "|---|---|---|---|",
    ]
    for r in rows:
        ends = ", ".join(f"{k} {v}" for k, v in r["ends"].items())
        lines.append(f"| {r['policy']} | {r['mean']:.1f} | {r['sem']:.1f} | {ends} |")
    heights = episode_heights_mm(held)
    lines += ["", band_table({r["policy"]: r["returns"] for r in rows}, heights)]
    md = "\n".join(lines)
    print(md)
    with atomic_path(args.out / "risk_policy.md") as tmp:
        tmp.write_text(md + "\n")
    with atomic_path(args.out / "risk_policy.json") as tmp:
        tmp.write_text(
            json.dumps(
                {
                    "train_seeds": f"{TRAIN_SEED}-{TRAIN_SEED + args.train_episodes - 1}",
                    "eval_seeds": f"{EVAL_SEED}-{EVAL_SEED + args.eval_episodes - 1}",
                    "tuning": [
                        {"threshold": th, "back_off_s": bo, "mean_return": v}
                        for (th, bo), v in tuning.items()
                    ],
                    "threshold": best,
                    "back_off_s": best_bo,
                    "rows": rows,
                    "episodes": {
                        k: [
                            {"seed": sd, "height_mm": float(hh), "return": r, "end": e}
                            for sd, hh, (r, e) in zip(held, heights, v, strict=True)
                        ]
                        for k, v in raw.items()
                    },
                },
                indent=1,
            )
        )
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
