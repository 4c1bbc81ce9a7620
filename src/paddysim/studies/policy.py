"""The back-off policies of paddysim/RidgeCrossing-v0 on held-out seeds (the policy table),
the risk-triggered back-off against full forward, and the reaction budget.

Every policy here drives full forward until a trigger fires, then reverses at full speed
for ``back_off_s`` and stops (:func:`paddysim.envs.policies.back_off_policy`; PPO's
decision-level policies, :func:`paddysim.envs.decision_actions.decision_policy`, are of
the same kind).  The policy table's stages: :func:`tune` (the clock's back-off time and the
risk thresholds on training seeds), :func:`validate` (a PPO run's checkpoints on
validation seeds), :func:`evaluate` (the chosen policies once on the held-out seeds) and
:func:`table` (the merged table and figure).  :func:`risk_policy_study` tunes and scores
the risk-triggered back-off alone; :func:`reaction_counts` counts how episodes end when
the robot reverses a fixed delay after the first true contact.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import paddysim
from detector.fileio import atomic_path
from paddysim.envs.policies import (
    BACK_OFF_S,
    BANDS_MM,
    Episodes,
    Policy,
    Trigger,
    avoid_trigger,
    back_off_policy,
    band_table,
    clock_trigger,
    current_trigger,
    detector_trigger,
    episode_heights_mm,
    risk_back_off,
    risk_trigger,
    run_episode,
    run_policies,
    scripted_policies,
    summarize,
)
from paddysim.markdown import md_table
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


@dataclass(frozen=True)
class PolicyStudy:
    """The options of one run of the policy table (``experiments/policy_table.py``).

    Attributes:
        out: directory of tuning.json, eval_<group>.json and the table.
        tune: the triggers to tune (clock, risk_imu, risk_wheels, current).
        ppo: (name, run directory) of each ``train_ppo.py --actions decision`` run.
        thresholds: the risk triggers' p_stranded grid.
        back_offs: the reverse durations' grid, s.
        clock_times: the clock trigger's grid, s of control.
        train_seed, train_episodes: the tuning's reset seeds.
        validate_seed, validate_episodes: the PPO checkpoints' validation seeds.
        eval_seed, eval_episodes: the held-out seeds.
    """

    out: Path
    tune: Sequence[str] = ("clock", "risk_imu", "risk_wheels", "current")
    ppo: Sequence[tuple[str, Path]] = ()
    thresholds: Sequence[float] = THRESHOLDS
    back_offs: Sequence[float] = BACK_OFFS
    clock_times: Sequence[float] = CLOCK_TIMES
    train_seed: int = TRAIN_SEED
    train_episodes: int = 30
    validate_seed: int = VALIDATE_SEED
    validate_episodes: int = 50
    eval_seed: int = HELD_OUT.first
    eval_episodes: int = HELD_OUT.last - HELD_OUT.first + 1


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


def tune(study: PolicyStudy) -> dict[str, Any]:
    """Clock time and risk thresholds (with the reverse time) by mean training return."""
    seeds = list(range(study.train_seed, study.train_seed + study.train_episodes))
    result: dict[str, Any] = {"seeds": f"{seeds[0]}-{seeds[-1]}"}
    for label, kw, grid, back_offs in (
        (
            "clock",
            NO_FEATURES,
            {f"{t:g}": clock_trigger(t) for t in study.clock_times},
            [CLOCK_BACK_OFF_S],
        ),
        (
            "risk_imu",
            IMU,
            {f"{th:g}": risk_trigger(th) for th in study.thresholds},
            study.back_offs,
        ),
        (
            "risk_wheels",
            WHEELS,
            {f"{th:g}": risk_trigger(th) for th in study.thresholds},
            study.back_offs,
        ),
        (
            "current",
            PROPRIO_ONLY,
            {
                f"{w}/{c:g}": current_trigger(w, c, PROPRIO_ONLY)
                for w in CURRENT_WINDOWS
                for c in CURRENT_LEVELS
            },
            study.back_offs,
        ),
    ):
        if label not in study.tune:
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


def validate(study: PolicyStudy, name: str, path: Path) -> dict[str, Any]:
    """Every checkpoint and the final model of a PPO run on the validation seeds."""
    seeds = list(range(study.validate_seed, study.validate_seed + study.validate_episodes))
    kw, trigger_of = ppo_run(path)
    dirs = sorted(d for d in path.glob("checkpoint_*") if (d / "ppo.zip").exists())
    dirs.append(path)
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


def evaluate(study: PolicyStudy, group: str) -> dict[str, Any]:
    """The chosen policies of one group on the held-out seeds."""
    seeds = list(range(study.eval_seed, study.eval_seed + study.eval_episodes))
    tuning = json.loads((study.out / "tuning.json").read_text())
    rows: dict[str, list[dict[str, Any]]] = {}
    fwd: list[dict[str, Any]] = []
    if group == "scripted":
        c, r = tuning["clock"], tuning["risk_imu"]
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
        for name, path in study.ppo:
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


def table(study: PolicyStudy) -> str:
    """Merge the eval files: returns, paired differences with forward, bands; figure."""
    rows: dict[str, list[dict[str, Any]]] = {}
    fwd: list[dict[str, Any]] = []
    for path in sorted(study.out.glob("eval_*.json")):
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
    header = (
        "policy",
        f"mean return ({n} held-out episodes, seeds {seeds[0]}-{seeds[-1]})",
        "+- s.e.",
        "minus full forward (paired s.e.)",
        "episode ends",
    )
    cells = []
    summary: dict[str, dict[str, Any]] = {}
    for name, eps in rows.items():
        s = summarize([(e["return"], e["end"]) for e in eps])
        d = np.array(s["returns"]) - f_ret
        s["minus_forward"] = float(d.mean())
        s["minus_forward_sem"] = float(d.std(ddof=1) / np.sqrt(n))
        summary[name] = s
        ends = ", ".join(f"{k} {v}" for k, v in s["ends"].items())
        diff = "0" if name == "forward" else f"{d.mean():+.1f} +- {s['minus_forward_sem']:.1f}"
        cells.append([name, f"{s['mean']:.1f}", f"{s['sem']:.1f}", diff, ends])
    bands = band_table({k: v["returns"] for k, v in summary.items()}, heights)
    md = md_table(header, cells) + "\n\nMean return per height band:\n\n" + bands + "\n"
    with atomic_path(study.out / "policy_table.md") as tmp:
        tmp.write_text(md)
    with atomic_path(study.out / "policy_table.json") as tmp:
        tmp.write_text(json.dumps({"seeds": seeds, "summary": summary}, indent=1))
    _figure(study.out / "policy_table.png", summary, heights)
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


def merge_tuning(new: dict[str, Any], old: dict[str, Any]) -> dict[str, Any]:
    """The tuning file's content after a tune run: a widened grid adds to the points
    already run (``old``: the file before, read after the run, as runs go in parallel)."""
    for label, res in new.items():
        if isinstance(res, dict) and isinstance(old.get(label), dict):
            grid = {**old[label]["grid"], **res["grid"]}
            best = max(grid, key=lambda n: grid[n])
            value, bo = best.split("|")
            new[label] = {"grid": grid, "value": value, "back_off_s": float(bo)}
            print(f"{label}: over the whole grid best {value} with {bo} s reverse")
    return {**old, **new}


# -- the risk-triggered back-off alone -------------------------------------------------

RISK_TRAIN_SEED, RISK_EVAL_SEED = 60000, 50000
RISK_THRESHOLDS = (0.3, 0.5, 0.7)


def _returns(env: gym.Env, policy: Policy, seeds: range, desc: str) -> list[tuple[float, str]]:
    return [run_episode(env, policy, s) for s in tqdm(seeds, desc=desc, mininterval=10.0)]


def risk_policy_study(
    env: gym.Env,
    thresholds: Sequence[float],
    back_offs: Sequence[float],
    train_episodes: int,
    eval_episodes: int,
) -> dict[str, Any]:
    """The risk-triggered back-off's threshold and reverse time (s) chosen by mean return
    on training seeds, then scored once on held-out seeds beside full forward,
    always-avoid and the oracle: the tuning grid, the choice, every row's summary and
    every episode (the ``risk_policy.json`` document)."""
    train = range(RISK_TRAIN_SEED, RISK_TRAIN_SEED + train_episodes)
    tuning: dict[tuple[float, float], float] = {}
    for bo in back_offs:
        for th in thresholds:
            res = _returns(env, risk_back_off(th, bo), train, f"p>{th:g}, {bo:g} s")
            tuning[(th, bo)] = float(np.mean([r for r, _ in res]))
            print(
                f"training seeds: p > {th:g}, reverse {bo:g} s: mean return {tuning[(th, bo)]:.1f}"
            )
    best, best_bo = max(tuning, key=lambda k: tuning[k])
    held = range(RISK_EVAL_SEED, RISK_EVAL_SEED + eval_episodes)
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
    heights = episode_heights_mm(held)
    return {
        "train_seeds": f"{RISK_TRAIN_SEED}-{RISK_TRAIN_SEED + train_episodes - 1}",
        "eval_seeds": f"{RISK_EVAL_SEED}-{RISK_EVAL_SEED + eval_episodes - 1}",
        "tuning": [
            {"threshold": th, "back_off_s": bo, "mean_return": v} for (th, bo), v in tuning.items()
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
    }


def risk_policy_md(doc: dict[str, Any], n: int) -> str:
    """The held-out table of :func:`risk_policy_study` (``n`` episodes) and its bands."""
    cells = []
    for r in doc["rows"]:
        ends = ", ".join(f"{k} {v}" for k, v in r["ends"].items())
        cells.append([r["policy"], f"{r['mean']:.1f}", f"{r['sem']:.1f}", ends])
    header = ("policy", f"mean return ({n} held-out episodes)", "+- s.e.", "ends")
    first = next(iter(doc["episodes"].values()))
    heights = np.array([e["height_mm"] for e in first])
    bands = band_table({r["policy"]: r["returns"] for r in doc["rows"]}, heights)
    return "\n".join([md_table(header, cells), "", bands])


# -- the reaction budget ---------------------------------------------------------------

REACTION_DELAYS_S = (0.0, 0.25, 0.5, 1.0, 1.5, 2.0)
REACTION_HEIGHTS_MM = (50.0, 55.0, 60.0, 65.0, 70.0)
REACTION_SEED0 = 50500


def delayed_back_off(delay_s: float, back_off_s: float) -> Policy:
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


def reaction_counts(
    env: gym.Env,
    heights_mm: Sequence[float],
    delays_s: Sequence[float],
    back_off_s: float,
    n_seeds: int,
) -> dict[str, dict[str, dict[str, int]]]:
    """How the episodes end (escaped, stranded, crossed) per height (mm) and reaction
    delay after the first true contact (s), ``n_seeds`` episodes each from
    ``REACTION_SEED0``."""
    seeds = range(REACTION_SEED0, REACTION_SEED0 + n_seeds)
    grid = [(h, d) for h in heights_mm for d in delays_s]
    counts: dict[str, dict[str, dict[str, int]]] = {}
    for h, d in tqdm(grid, desc="height x delay", mininterval=10.0):
        policy = delayed_back_off(d, back_off_s)
        ends = Counter(outcome_word(run_episode(env, policy, s, h * 1e-3)[1]) for s in seeds)
        counts.setdefault(f"{h:g}", {})[f"{d:g}"] = dict(ends)
    return counts


def reaction_md(
    counts: dict[str, dict[str, dict[str, int]]],
    heights_mm: Sequence[float],
    delays_s: Sequence[float],
    n: int,
) -> str:
    """The escape counts of :func:`reaction_counts` per height (rows) and delay."""
    cells = []
    for h in heights_mm:
        row = counts[f"{h:g}"]
        line = [f"{h:g}"]
        for d in delays_s:
            c = row[f"{d:g}"]
            extra = f" ({c['crossed']} crossed)" if c.get("crossed") else ""
            line.append(f"{c.get('escaped', 0)}/{n}{extra}")
        cells.append(line)
    return md_table(["h mm", *(f"D = {d:g} s" for d in delays_s)], cells)


def reaction_plot(
    path: Path,
    counts: dict[str, dict[str, dict[str, int]]],
    heights: Sequence[float],
    delays: Sequence[float],
    n: int,
) -> None:
    """Escape rate against the reaction delay, one line per height (PNG)."""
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
