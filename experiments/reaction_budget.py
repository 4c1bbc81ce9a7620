"""Reaction budget: how late after contact can the robot still back off?

In ``paddysim/RidgeCrossing-v0`` the robot drives full forward; at the first true ridge
contact + D it reverses at full speed for ``--back-off`` s and then stops.  For D = 0,
0.25, 0.5, 1.0, 1.5, 2.0 s and ridge heights 50-70 mm it counts how the episodes end:
*escaped* = the safe stop clear of the ridge (``aborted``), *stranded*, or *crossed*
(reached the goal before the reaction was due, or despite it).  The escape rate fixes
the latency a detector must reach.  Reset seeds 50500.. (in the env's held-out range,
disjoint from the 50000-50099 policy evaluations; nothing is tuned here).

Writes ``--out``/reaction_budget.{md,json,png}: the table (escape rate per height and D)
and a figure of escape rate against D.

    python experiments/reaction_budget.py [--seeds 10] [--heights-mm 50 55 60 65 70]

The procedure is :func:`paddysim.studies.policy.reaction_counts`.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym

import paddysim
from paddysim.envs.policies import BACK_OFF_S
from paddysim.studies.policy import (
    REACTION_DELAYS_S,
    REACTION_HEIGHTS_MM,
    REACTION_SEED0,
    reaction_counts,
    reaction_md,
    reaction_plot,
)


def main(argv: list[str] | None = None) -> int:
    """Run the grid and write the table and figure."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10, help="episodes per height and delay")
    ap.add_argument("--heights-mm", type=float, nargs="+", default=list(REACTION_HEIGHTS_MM))
    ap.add_argument("--delays-s", type=float, nargs="+", default=list(REACTION_DELAYS_S))
    ap.add_argument("--back-off", type=float, default=BACK_OFF_S, help="s of full reverse")
    ap.add_argument("--out", type=Path, default=Path("experiments/results/reaction_budget"))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    env = gym.make(paddysim.RIDGE_CROSSING_ID)
    counts = reaction_counts(env, args.heights_mm, args.delays_s, args.back_off, args.seeds)
    env.close()
    n = args.seeds
    md = reaction_md(counts, args.heights_mm, args.delays_s, n)
    print(f"escaped (safe stop clear of the ridge) of {n} episodes; back-off {args.back_off:g} s")
    print(md)
    (args.out / "reaction_budget.md").write_text(md + "\n")
    (args.out / "reaction_budget.json").write_text(
        json.dumps(
            {
                "seeds": [REACTION_SEED0, REACTION_SEED0 + n - 1],
                "back_off_s": args.back_off,
                "counts": counts,
            },
            indent=1,
        )
    )
    reaction_plot(args.out / "reaction_budget.png", counts, args.heights_mm, args.delays_s, n)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
