"""Reaction budget (issue 9 item 4): how late after contact can the robot still back off?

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
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import paddysim
from paddysim.envs.policies import BACK_OFF_S, back_off_policy, run_episode

DELAYS_S = (0.0, 0.25, 0.5, 1.0, 1.5, 2.0)
HEIGHTS_MM = (50.0, 55.0, 60.0, 65.0, 70.0)
SEED0 = 50500


def delayed_back_off(delay_s: float, back_off_s: float):
    """Back off ``delay_s`` s after the first true contact (privileged: info['t_contact'])."""

    def trigger(obs: np.ndarray, info: dict) -> bool:
        tc = info["t_contact"]
        return tc is not None and info["t"] >= tc + delay_s - 1e-9

    return back_off_policy(trigger, back_off_s)


def outcome_word(end_reason: str) -> str:
    """escaped / stranded / crossed / other, from the env's end reason."""
    return {"aborted": "escaped", "stranded": "stranded", "goal": "crossed"}.get(
        end_reason, end_reason
    )


def main(argv: list[str] | None = None) -> int:
    """Run the grid and write the table and figure."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10, help="episodes per height and delay")
    ap.add_argument("--heights-mm", type=float, nargs="+", default=list(HEIGHTS_MM))
    ap.add_argument("--delays-s", type=float, nargs="+", default=list(DELAYS_S))
    ap.add_argument("--back-off", type=float, default=BACK_OFF_S, help="s of full reverse")
    ap.add_argument("--out", type=Path, default=Path("experiments/results/reaction_budget"))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    env = gym.make(paddysim.RIDGE_CROSSING_ID)
    seeds = range(SEED0, SEED0 + args.seeds)
    grid = [(h, d) for h in args.heights_mm for d in args.delays_s]
    counts: dict[str, dict[str, dict[str, int]]] = {}
    for h, d in tqdm(grid, desc="height x delay", mininterval=10.0):
        policy = delayed_back_off(d, args.back_off)
        ends = Counter(outcome_word(run_episode(env, policy, s, h * 1e-3)[1]) for s in seeds)
        counts.setdefault(f"{h:g}", {})[f"{d:g}"] = dict(ends)
    env.close()
    n = args.seeds
    head = "| h mm | " + " | ".join(f"D = {d:g} s" for d in args.delays_s) + " |"
    lines = [head, "|---" * (len(args.delays_s) + 1) + "|"]
    for h in args.heights_mm:
        row = counts[f"{h:g}"]
        cells = []
        for d in args.delays_s:
            c = row[f"{d:g}"]
            extra = f" ({c['crossed']} crossed)" if c.get("crossed") else ""
            cells.append(f"{c.get('escaped', 0)}/{n}{extra}")
        lines.append(f"| {h:g} | " + " | ".join(cells) + " |")
    md = "\n".join(lines)
    print(f"escaped (safe stop clear of the ridge) of {n} episodes; back-off {args.back_off:g} s")
    print(md)
    (args.out / "reaction_budget.md").write_text(md + "\n")
    (args.out / "reaction_budget.json").write_text(
        json.dumps(
            {"seeds": [SEED0, SEED0 + n - 1], "back_off_s": args.back_off, "counts": counts},
            indent=1,
        )
    )
    _plot(args.out / "reaction_budget.png", counts, args.heights_mm, args.delays_s, n)
    return 0


def _plot(path: Path, counts, heights, delays, n: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for h in heights:
        rate = [counts[f"{h:g}"][f"{d:g}"].get("escaped", 0) / n for d in delays]
        ax.plot(delays, rate, "o-", label=f"{h:g} mm")
    ax.set_xlabel("reaction delay D after contact, s")
    ax.set_ylabel(f"escape rate ({n} episodes)")
    ax.set_ylim(-0.05, 1.05)
    ax.set_title("Reverse at contact + D: how often the robot gets clear")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
