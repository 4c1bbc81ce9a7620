"""The learned-policy benchmark on paddysim/RidgeDecision-v0: train, validate, evaluate, report.

    python experiments/policy_benchmark.py train --runs 0 1 2      # the rl extra (SB3, torch)
    python experiments/policy_benchmark.py validate --ship         # choose the shipped run
    python experiments/policy_benchmark.py evaluate                # held-out episodes, once
    python experiments/policy_benchmark.py report                  # tables and the figure
    python experiments/policy_benchmark.py all --tiny --out DIR    # the whole chain in a minute

``train``: PPO per run (``paddysim.studies.learned_policy``), each run's numpy weights and
training episodes in ``OUT/run_<s>/``.  ``validate``: every run on the
``policy_validation`` seeds; the pilot's spread says how many runs a +-4 interval needs;
``--ship`` copies the best run's weights to the package (``paddysim policy evaluate ppo``).
``evaluate``: random, forward, avoid, backoff and every run on the ``env_held_out_policy``
seeds (from 51250: 51000-51001 served a smoke check, 51100-51249 scored the 200 k-step
runs once, docs/notes/env.md), the same episodes for all.
``report``: ``OUT/tables.md`` and ``OUT/learning_curves.png`` (rliable's IQM and
stratified-bootstrap intervals, :mod:`paddysim.studies.policy_benchmark`).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict
from pathlib import Path

import paddysim  # noqa: F401  (first: pins the CPU kernels, registers the envs)
from detector.fileio import atomic_path
from paddysim.envs.mlp_policy import WEIGHTS_DIR, MlpPolicy
from paddysim.envs.policy_runs import Episode, run_episodes
from paddysim.seeds import seed_range
from paddysim.studies import policy_benchmark as pb

OUT = Path(__file__).resolve().parent / "results" / "policy_benchmark"
TEST_SEED = seed_range("env_held_out_policy").first + 250
VALIDATION_SEED = seed_range("policy_validation").first
SHIPPED = WEIGHTS_DIR / "ridge_decision_ppo.npz"
BASELINES = ("random", "forward", "avoid", "backoff")


def _write_json(path: Path, doc: object) -> None:
    with atomic_path(path) as tmp:
        Path(tmp).write_text(json.dumps(doc, indent=1) + "\n")


#: Learnt groups: name -> run directory prefix (``--imu`` trains the IMU-only group).
GROUPS = {"ppo": "run_", "ppo_imu": "imu_run_"}


def _runs(out: Path, group: str = "ppo", required: bool = True) -> list[Path]:
    prefix = GROUPS[group]
    runs = sorted(p for p in out.glob(f"{prefix}*") if (p / "policy.npz").exists())
    if not runs and required:
        sys.exit(f"policy_benchmark: no trained runs in {out} (run the train stage)")
    return runs


def _episodes(doc: list[dict]) -> list[Episode]:
    return [Episode(**e) for e in doc]


def train(args: argparse.Namespace) -> None:
    from paddysim.studies.learned_policy import TrainConfig, export_policy
    from paddysim.studies.learned_policy import train as train_run

    group = "ppo_imu" if args.imu else "ppo"
    for s in args.runs:
        cfg = TrainConfig(
            seed=s,
            max_env_steps=args.max_steps,
            budget_min=args.budget_min,
            env_kwargs={"wheels": False} if args.imu else {},
        )
        result = train_run(cfg)
        imu = " --imu" if args.imu else ""
        command = (
            f"python experiments/policy_benchmark.py train --runs {s}{imu} "
            f"--max-steps {args.max_steps}"
        )
        policy = export_policy(result, cfg, command=command)
        d = args.out / f"{GROUPS[group]}{s}"
        d.mkdir(parents=True, exist_ok=True)
        policy.save(d / "policy.npz")
        _write_json(
            d / "training.json",
            {
                "config": asdict(cfg),
                "episodes": result.episodes,
                "env_steps": result.env_steps,
                "wall_s": result.wall_s,
                "cpu_s": result.cpu_s,
                "decisions": result.decisions,
            },
        )
        print(
            f"run {s}: {result.env_steps} env steps, {len(result.episodes)} episodes, "
            f"{result.wall_s / 60:.1f} min wall, {result.cpu_s / 60:.1f} min CPU"
        )


def _learnt(run: Path, n: int, seed: int, progress: bool) -> list[Episode]:
    policy = MlpPolicy.load(run / "policy.npz")
    kwargs = policy.meta.get("config", {}).get("env_kwargs", {})  # e.g. wheels=False
    return run_episodes(
        run.name, n, seed, decision_actor=policy.act, decision_kwargs=kwargs, progress=progress
    )


def validate(args: argparse.Namespace) -> None:
    doc = {}
    for run in _runs(args.out):
        eps = _learnt(run, args.episodes, args.validation_seed, not args.no_progress)
        doc[run.name] = sum(e.ret for e in eps) / len(eps)
        print(f"{run.name}: validation mean return {doc[run.name]:.1f} ({args.episodes} episodes)")
    best = max(doc, key=doc.__getitem__)
    need = pb.runs_needed(list(doc.values()), half_width=4.0)
    _write_json(
        args.out / "validation.json",
        {
            "seed": VALIDATION_SEED,
            "episodes": args.episodes,
            "means": doc,
            "best": best,
            "runs_needed": need,
        },
    )
    print(f"best run {best}; runs for a +-4 interval of the mean return: {need}")
    if args.ship:
        shutil.copyfile(args.out / best / "policy.npz", SHIPPED)
        print(f"shipped {best} as {SHIPPED.name}")


def evaluate(args: argparse.Namespace) -> None:
    progress = not args.no_progress
    path = args.out / "evaluation.json"
    doc = {"seed": args.seed, "episodes": args.episodes, "policies": {}}
    if path.exists():  # an earlier part (--only): keep it when it scored the same episodes
        old = json.loads(path.read_text())
        if (old["seed"], old["episodes"]) == (args.seed, args.episodes):
            doc = old
    if args.only in (None, "baselines"):
        for name in BASELINES:
            eps = run_episodes(name, args.episodes, args.seed, progress=progress)
            doc["policies"][name] = [[asdict(e) for e in eps]]
    if args.only in (None, "learnt"):
        groups = [args.group] if args.group else list(GROUPS)
        jobs = [(g, r) for g in groups for r in _runs(args.out, g, required=g == "ppo")]
        for group in {g for g, _ in jobs}:
            doc["policies"][group] = []
        with ProcessPoolExecutor(max_workers=args.workers) as pool:  # one run per worker
            n = len(jobs)
            runs = [r for _, r in jobs]
            done = pool.map(_learnt, runs, [args.episodes] * n, [args.seed] * n, [False] * n)
            for (group, _), eps in zip(jobs, done, strict=True):
                doc["policies"].setdefault(group, []).append([asdict(e) for e in eps])
    _write_json(path, doc)
    print(f"evaluated {len(doc['policies'])} policies on {args.episodes} episodes from {args.seed}")


def report(args: argparse.Namespace) -> None:
    import numpy as np

    ev = json.loads((args.out / "evaluation.json").read_text())
    rng = np.random.default_rng(args.bootstrap_seed)
    scores = {
        n: pb.scores_of(n, [_episodes(r) for r in runs]) for n, runs in ev["policies"].items()
    }
    scores["oracle"] = pb.oracle(scores["forward"], scores["avoid"])
    order = ["random", "forward", "avoid", "backoff", *[g for g in GROUPS if g in scores], "oracle"]
    results = {"policies": {}, "comparisons": {}}
    for name in order:
        s = scores[name]
        ends: dict[str, int] = {}
        for run in s.ends:
            for e in run:
                ends[e] = ends.get(e, 0) + 1
        results["policies"][name] = {
            "aggregate": pb.aggregate(s, rng),
            "bands": pb.band_means(s),
            "ends": ends,
        }
    for group in (g for g in GROUPS if g in scores):
        results["comparisons"][group] = pb.compare(
            scores[group], scores["forward"], scores["oracle"], scores["backoff"], rng
        )
    curves = {}
    for run in [r for g in GROUPS for r in _runs(args.out, g, required=False)]:
        t = json.loads((run / "training.json").read_text())
        curves[run.name] = [tuple(e) for e in t["episodes"]]
        results.setdefault("training", {})[run.name] = {
            k: t[k] for k in ("env_steps", "wall_s", "cpu_s", "decisions")
        }
    lines = {n: results["policies"][n]["aggregate"]["mean"] for n in ("forward", "oracle")}
    pb.plot_curves(args.out / "learning_curves.png", curves, lines)
    _write_json(args.out / "report.json", results)
    text = "\n\n".join(
        [pb.summary_table(results), pb.comparison_table(results), pb.band_table(results)]
    )
    with atomic_path(args.out / "tables.md") as tmp:
        Path(tmp).write_text(text + "\n")
    print(text)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("stage", choices=("train", "validate", "evaluate", "report", "all"))
    p.add_argument("--out", type=Path, default=OUT)
    p.add_argument("--runs", type=int, nargs="+", default=[0, 1, 2], help="training seeds")
    p.add_argument("--max-steps", type=int, default=800_000, help="env steps per run")
    p.add_argument("--budget-min", type=float, default=60.0, help="wall minutes per run")
    p.add_argument("--episodes", type=int, default=150, help="evaluation episodes")
    p.add_argument("--seed", type=int, default=TEST_SEED, help="first held-out reset seed")
    p.add_argument("--validation-seed", type=int, default=VALIDATION_SEED)
    p.add_argument("--bootstrap-seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=1, help="evaluate: processes for the runs")
    p.add_argument("--ship", action="store_true", help="validate: ship the best run")
    p.add_argument("--imu", action="store_true", help="train: the IMU-only task (no wheels)")
    p.add_argument(
        "--only", choices=("baselines", "learnt"), help="evaluate: one part (merged into the file)"
    )
    p.add_argument(
        "--group", choices=tuple(GROUPS), help="evaluate --only learnt: one group's runs"
    )
    p.add_argument("--tiny", action="store_true", help="a one-minute run of the chain")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    if args.tiny:  # the chain end to end on a tiny budget (tests; not a result)
        args.runs, args.max_steps, args.episodes = [0], 1500, 2
        args.seed, args.validation_seed = 0, 10  # the tests' reset seeds, not the blocks
    args.out.mkdir(parents=True, exist_ok=True)
    stages = ("train", "validate", "evaluate", "report") if args.stage == "all" else (args.stage,)
    for stage in stages:
        {"train": train, "validate": validate, "evaluate": evaluate, "report": report}[stage](args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
