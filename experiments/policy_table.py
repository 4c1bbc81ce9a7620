"""Every back-off policy of paddysim/RidgeCrossing-v0 on fresh held-out seeds, with and without
the wheel channels (issue 18 item 4): full forward, always-avoid, the oracle, a clock
back-off (the null baseline), the paper-rule detector back-off, the risk-triggered back-off
(IMU-only and with ``proprioception=True``) and trained PPO stopping rules.

Every policy here drives full forward until a trigger fires, then reverses at full speed
for ``back_off_s`` and stops (``paddysim.envs.policies.back_off_policy``; PPO's
decision-level policies, ``paddysim.envs.decision_actions.decision_policy``, are of the
same kind).  So one full-forward episode per seed and observation configuration tells
every trigger's step, and only the
back-off that follows is simulated again per distinct (trigger step, back-off time); the
returns are those of running each policy from the reset (a test checks it against
``run_episode``).

* ``--stage tune``: the clock's back-off time and the risk thresholds (IMU-only and
  with wheels), each with the reverse duration, chosen on training seeds
  (``--train-seed``, env_training) by mean return; writes ``tuning.json``.
* ``--stage validate --ppo NAME=DIR``: every checkpoint of a ``train_ppo.py`` run and its
  final model on validation seeds (``--validate-seed``, 61000-61049 of env_training);
  writes ``DIR/validation.json`` with the best.
* ``--stage eval``: the chosen policies once on the held-out seeds (``--eval-seed``,
  env_held_out_wheels 50300-50399); ``--groups`` picks the rows (scripted, wheels, ppo);
  writes ``eval_<group>.json``.
* ``--stage table``: merges the eval files into ``policy_table.md`` and
  ``policy_table.png``.

    python experiments/policy_table.py --stage tune
    python experiments/policy_table.py --stage validate --ppo ppo=experiments/results/ppo18_x
    python experiments/policy_table.py --stage eval --groups scripted wheels \\
        --ppo ppo=experiments/results/ppo18_x
    python experiments/policy_table.py --stage table
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import paddysim
from detector.fileio import atomic_path
from paddysim.envs.policies import (
    BANDS_MM,
    Episodes,
    Trigger,
    avoid_trigger,
    clock_trigger,
    current_trigger,
    detector_trigger,
    risk_trigger,
    run_policies,
    summarize,
)
from paddysim.seeds import seed_range

HELD_OUT = seed_range("env_held_out_wheels")
#: Blocks a table may be scored on (each once): the first round's and the re-tune's.
HELD_OUT_BLOCKS = (HELD_OUT, seed_range("env_held_out_wheels_retune"))
TRAIN_SEED = seed_range("env_training").first
VALIDATE_SEED = 61_000  # env_training's block for comparing configurations
IMU = {"detector_features": True}
WHEELS = {"detector_features": True, "proprioception": True}
THRESHOLDS = (0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.7)
BACK_OFFS = (1.5, 2.0)
CLOCK_TIMES = (3.0, 5.0, 7.0, 9.0, 12.0)  # s of control: the null baseline's grid
CLOCK_BACK_OFF_S = 2.0  # s of reverse after the clock's trigger (not tuned)
NO_FEATURES: dict[str, Any] = {}  # the clock reads no sensor: the cheapest env
PROPRIO_ONLY = {"proprioception": True}  # the current back-off's tuning env
#: The current back-off's grid: mean motor current of both wheels over the last W samples
#: above C amperes (a robot pushing hard against a high ridge draws more current).
CURRENT_WINDOWS = (10, 20)  # samples (0.5 s, 1 s)
CURRENT_LEVELS = (0.45, 0.5, 0.55, 0.6, 0.65, 0.7)  # A


# -- triggers -------------------------------------------------------------------------


def ppo_run(path: Path) -> tuple[dict[str, Any], Callable[[Path], Trigger]]:
    """The env options of a ``train_ppo.py --actions decision`` run in ``path`` and a
    factory of the trigger of one of its saved models (a directory with ppo.zip and
    vecnormalize.pkl): PPO's deterministic *back off* at a decision step."""
    saved = json.loads((path / "results.json").read_text())["args"]
    if saved["actions"] != "decision":
        raise SystemExit(f"error: {path} is not a decision-level run (--actions decision)")
    kw = {
        "history": int(saved["history"]),
        "detector_features": saved["detector_features"] == "True",
        "proprioception": saved.get("proprioception", "False") == "True",
    }
    every = int(saved["every"])

    def trigger_of(model_dir: Path) -> Trigger:
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

        from paddysim.envs.decision_actions import BACK_OFF, BackOffMacro

        base = DummyVecEnv(
            [lambda: BackOffMacro(gym.make(paddysim.RIDGE_CROSSING_ID, **kw), every=every)]
        )
        venv = VecNormalize.load(str(model_dir / "vecnormalize.pkl"), base)
        venv.training = False
        model = PPO.load(model_dir / "ppo.zip", device="cpu")

        def trigger(k: int, obs: np.ndarray, info: dict[str, Any]) -> bool:
            if k % every:
                return False
            action, _ = model.predict(venv.normalize_obs(obs[None, :]), deterministic=True)
            return int(action[0]) == BACK_OFF

        return trigger

    return kw, trigger_of


# -- stages ---------------------------------------------------------------------------


def tune(args: argparse.Namespace) -> dict[str, Any]:
    """Clock time and risk thresholds (with the reverse time) by mean training return."""
    seeds = list(range(args.train_seed, args.train_seed + args.train_episodes))
    result: dict[str, Any] = {"seeds": f"{seeds[0]}-{seeds[-1]}"}
    for label, kw, grid, back_offs in (
        (
            "clock",
            NO_FEATURES,
            {f"{t:g}": clock_trigger(t) for t in args.clock_times},
            [CLOCK_BACK_OFF_S],
        ),
        (
            "risk_imu",
            IMU,
            {f"{th:g}": risk_trigger(th) for th in args.thresholds},
            args.back_offs,
        ),
        (
            "risk_wheels",
            WHEELS,
            {f"{th:g}": risk_trigger(th) for th in args.thresholds},
            args.back_offs,
        ),
        (
            "current",
            PROPRIO_ONLY,
            {
                f"{w}/{c:g}": current_trigger(w, c, PROPRIO_ONLY)
                for w in CURRENT_WINDOWS
                for c in CURRENT_LEVELS
            },
            args.back_offs,
        ),
    ):
        if label not in args.tune:
            continue
        eps = Episodes(**kw)
        policies = {f"{v}|{bo:g}": (trig, bo) for v, trig in grid.items() for bo in back_offs}
        runs, _ = run_policies(eps, seeds, policies, f"tune {label}")
        means = {name: float(np.mean([e["return"] for e in r])) for name, r in runs.items()}
        best = max(means, key=lambda n: means[n])
        value, bo = best.split("|")
        result[label] = {"grid": means, "value": value, "back_off_s": float(bo)}
        print(f"{label}: best {value} with {bo} s reverse, training mean {means[best]:.1f}")
        for name, m in means.items():
            print(f"  {name}: {m:.1f}")
    return result


def validate(args: argparse.Namespace, name: str, path: Path) -> dict[str, Any]:
    """Every checkpoint and the final model of a PPO run on the validation seeds."""
    seeds = list(range(args.validate_seed, args.validate_seed + args.validate_episodes))
    kw, trigger_of = ppo_run(path)
    dirs = sorted(d for d in path.glob("checkpoint_*") if (d / "ppo.zip").exists())
    dirs.append(path)
    from paddysim.envs.policies import BACK_OFF_S

    policies = {(d.name if d != path else "final"): (trigger_of(d), BACK_OFF_S) for d in dirs}
    runs, fwd = run_policies(Episodes(**kw), seeds, policies, f"validate {name}")
    scores = {k: summarize([(e["return"], e["end"]) for e in v]) for k, v in runs.items()}
    forward = summarize([(e["return"], e["end"]) for e in fwd])
    best = max(scores, key=lambda k: scores[k]["mean"])
    for k, s in scores.items():
        print(f"{name} {k}: {s['mean']:.1f} +- {s['sem']:.1f}  {s['ends']}")
    print(f"{name}: forward {forward['mean']:.1f}; best {best}")
    return {
        "seeds": f"{seeds[0]}-{seeds[-1]}",
        "best": best,
        "forward": forward,
        "scores": scores,
    }


def evaluate(args: argparse.Namespace, group: str) -> dict[str, Any]:
    """The chosen policies of one group on the held-out seeds."""
    seeds = list(range(args.eval_seed, args.eval_seed + args.eval_episodes))
    tuning = json.loads((args.out / "tuning.json").read_text())
    rows: dict[str, list[dict[str, Any]]] = {}
    fwd: list[dict[str, Any]] = []
    if group == "scripted":
        c, r = tuning["clock"], tuning["risk_imu"]
        from paddysim.envs.policies import BACK_OFF_S

        policies = {
            "avoid": (avoid_trigger, BACK_OFF_S),
            f"clock (t > {c['value']} s, reverse {c['back_off_s']:g} s)": (
                clock_trigger(float(c["value"])),
                c["back_off_s"],
            ),
            "detector (paper rule flag)": (detector_trigger, BACK_OFF_S),
            f"risk, IMU only (p > {r['value']}, reverse {r['back_off_s']:g} s)": (
                risk_trigger(float(r["value"])),
                r["back_off_s"],
            ),
        }
        rows, fwd = run_policies(Episodes(**IMU), seeds, policies, "held-out scripted")
        rows = {"forward": [dict(e) for e in fwd], **rows}
    elif group == "wheels":
        policies = {}
        if "risk_wheels" in tuning:
            w = tuning["risk_wheels"]
            label = f"risk, with wheels (p > {w['value']}, reverse {w['back_off_s']:g} s)"
            policies[label] = (risk_trigger(float(w["value"])), w["back_off_s"])
        if "current" in tuning:
            c = tuning["current"]
            win, level = c["value"].split("/")
            label = (
                f"motor current, wheels (mean over {int(win) * 0.05:g} s > {level} A, "
                f"reverse {c['back_off_s']:g} s)"
            )
            policies[label] = (current_trigger(int(win), float(level), WHEELS), c["back_off_s"])
        rows, fwd = run_policies(Episodes(**WHEELS), seeds, policies, "held-out wheels")
    elif group == "ppo":
        from paddysim.envs.policies import BACK_OFF_S

        for name, path in args.ppo:
            kw, trigger_of = ppo_run(path)
            chosen = json.loads((path / "validation.json").read_text())["best"]
            model_dir = path if chosen == "final" else path / chosen
            label = f"{name} ({chosen})"
            r, fwd = run_policies(
                Episodes(**kw), seeds, {label: (trigger_of(model_dir), BACK_OFF_S)}, label
            )
            rows.update(r)
    else:
        raise SystemExit(f"error: unknown group {group!r} (scripted, wheels, ppo)")
    return {"seeds": f"{seeds[0]}-{seeds[-1]}", "rows": rows, "forward": fwd}


def table(args: argparse.Namespace) -> str:
    """Merge the eval files: returns, paired differences with forward, bands; figure."""
    rows: dict[str, list[dict[str, Any]]] = {}
    fwd: list[dict[str, Any]] = []
    for path in sorted(args.out.glob("eval_*.json")):
        data = json.loads(path.read_text())
        rows.update(data["rows"])
        fwd = fwd or data["forward"]
    if "forward" not in rows or "avoid" not in rows:
        raise SystemExit("error: the scripted group (forward, avoid) has not been evaluated")
    seeds = [e["seed"] for e in rows["forward"]]
    for name, eps in rows.items():
        if [e["seed"] for e in eps] != seeds:
            raise SystemExit(f"error: {name} was scored on other seeds")
    rows["oracle"] = [
        max(f, a, key=lambda e: e["return"])
        for f, a in zip(rows["forward"], rows["avoid"], strict=True)
    ]
    first = ("forward", "avoid", "oracle")
    rows = {k: rows[k] for k in first} | {k: v for k, v in rows.items() if k not in first}
    heights = np.array([1e3 * e["ridge_height"] for e in fwd])
    f_ret = np.array([e["return"] for e in rows["forward"]])
    n = len(seeds)
    lines = [
        f"| policy | mean return ({n} held-out episodes, seeds {seeds[0]}-{seeds[-1]}) "
        "| +- s.e. | minus full forward (paired s.e.) | episode ends |",
        "|---|---|---|---|---|",
    ]
    summary: dict[str, dict[str, Any]] = {}
    for name, eps in rows.items():
        s = summarize([(e["return"], e["end"]) for e in eps])
        d = np.array(s["returns"]) - f_ret
        s["minus_forward"] = float(d.mean())
        s["minus_forward_sem"] = float(d.std(ddof=1) / np.sqrt(n))
        summary[name] = s
        ends = ", ".join(f"{k} {v}" for k, v in s["ends"].items())
        diff = "0" if name == "forward" else f"{d.mean():+.1f} +- {s['minus_forward_sem']:.1f}"
        lines.append(f"| {name} | {s['mean']:.1f} | {s['sem']:.1f} | {diff} | {ends} |")
    from paddysim.envs.policies import band_table

    bands = band_table({k: v["returns"] for k, v in summary.items()}, heights)
    md = "\n".join(lines) + "\n\nMean return per height band:\n\n" + bands + "\n"
    with atomic_path(args.out / "policy_table.md") as tmp:
        tmp.write_text(md)
    with atomic_path(args.out / "policy_table.json") as tmp:
        tmp.write_text(json.dumps({"seeds": seeds, "summary": summary}, indent=1))
    _figure(args.out / "policy_table.png", summary, heights)
    return md


def _figure(path: Path, summary: dict[str, dict[str, Any]], heights: np.ndarray) -> None:
    """Mean return +- s.e. per policy (left) and per height band (right)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summary)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.8), gridspec_kw={"width_ratios": [1, 1.2]})
    y = np.arange(len(names))
    ax.barh(
        y,
        [summary[k]["mean"] for k in names],
        xerr=[summary[k]["sem"] for k in names],
        color=["C3" if "wheel" in k else "C0" for k in names],
    )
    ax.set_yticks(y, [k.split(" (")[0] for k in names], fontsize=8)
    ax.invert_yaxis()
    ax.axvline(summary["forward"]["mean"], color="k", ls="--", lw=1)
    ax.set_xlabel("mean return (held-out), +- s.e.")
    ax.set_title("red: uses the wheel channels")
    top = BANDS_MM[-1][1]
    masks = [(heights >= lo) & (heights < hi + (hi == top)) for lo, hi in BANDS_MM]
    x = np.arange(len(BANDS_MM))
    width = 0.8 / len(names)
    for i, k in enumerate(names):
        r = np.array(summary[k]["returns"])
        bx.bar(x + i * width, [r[m].mean() for m in masks], width, label=k.split(" (")[0])
    bx.set_xticks(
        x + 0.4 - width / 2,
        [f"{lo:g}-{hi:g} mm ({m.sum()})" for (lo, hi), m in zip(BANDS_MM, masks, strict=True)],
    )
    bx.set_ylabel("mean return")
    bx.legend(fontsize=7, ncol=2)
    fig.suptitle("paddysim/RidgeCrossing-v0: back-off policies, drawn run-ups, held-out seeds")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _ppo_arg(text: str) -> tuple[str, Path]:
    name, sep, path = text.partition("=")
    if not sep or not name or not Path(path).is_dir():
        raise argparse.ArgumentTypeError(f"expected NAME=DIR with an existing DIR, got {text!r}")
    return name, Path(path)


def main(argv: list[str] | None = None) -> int:
    """Run one stage (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stage", choices=("tune", "validate", "eval", "table"), required=True)
    ap.add_argument("--out", type=Path, default=Path("experiments/results/policy18"))
    ap.add_argument("--tune", nargs="+", default=["clock", "risk_imu", "risk_wheels", "current"])
    ap.add_argument("--groups", nargs="+", default=["scripted", "wheels"])
    ap.add_argument("--ppo", type=_ppo_arg, action="append", default=[], help="NAME=DIR")
    ap.add_argument("--thresholds", type=float, nargs="+", default=list(THRESHOLDS))
    ap.add_argument("--back-offs", type=float, nargs="+", default=list(BACK_OFFS))
    ap.add_argument("--clock-times", type=float, nargs="+", default=list(CLOCK_TIMES))
    ap.add_argument("--train-seed", type=int, default=TRAIN_SEED)
    ap.add_argument("--train-episodes", type=int, default=30)
    ap.add_argument("--validate-seed", type=int, default=VALIDATE_SEED)
    ap.add_argument("--validate-episodes", type=int, default=50)
    ap.add_argument("--eval-seed", type=int, default=HELD_OUT.first)
    ap.add_argument("--eval-episodes", type=int, default=HELD_OUT.last - HELD_OUT.first + 1)
    args = ap.parse_args(argv)
    last = args.eval_seed + args.eval_episodes - 1
    if not any(args.eval_seed in b and last in b for b in HELD_OUT_BLOCKS):
        where = " or ".join(f"{b.first}-{b.last}" for b in HELD_OUT_BLOCKS)
        print(f"error: held-out seeds must lie in {where}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if args.stage == "tune":
        path = args.out / "tuning.json"
        new = tune(args)
        old = json.loads(path.read_text()) if path.exists() else {}  # read after: runs in parallel
        for label, res in new.items():  # a widened grid adds to the points already run
            if isinstance(res, dict) and isinstance(old.get(label), dict):
                grid = {**old[label]["grid"], **res["grid"]}
                best = max(grid, key=lambda n: grid[n])
                value, bo = best.split("|")
                new[label] = {"grid": grid, "value": value, "back_off_s": float(bo)}
                print(f"{label}: over the whole grid best {value} with {bo} s reverse")
        with atomic_path(path) as tmp:
            tmp.write_text(json.dumps({**old, **new}, indent=1))
    elif args.stage == "validate":
        if not args.ppo:
            print("error: --stage validate needs --ppo NAME=DIR", file=sys.stderr)
            return 2
        for name, path in args.ppo:
            res = validate(args, name, path)
            with atomic_path(path / "validation.json") as tmp:
                tmp.write_text(json.dumps(res, indent=1))
    elif args.stage == "eval":
        for group in args.groups:
            res = evaluate(args, group)
            tag = "_".join([group, *(name for name, _ in args.ppo)]) if group == "ppo" else group
            with atomic_path(args.out / f"eval_{tag}.json") as tmp:
                tmp.write_text(json.dumps(res, indent=1))
    else:
        print(table(args))
    print(f"{args.stage}: {time.perf_counter() - t0:.0f} s wall", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
