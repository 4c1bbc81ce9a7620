"""The seed registry: every range of seeds the project uses, its kind and what it is for.

Evaluation discipline: tune on training seeds, choose on validation seeds, report on test
seeds looked at once; CI and the default test run use seeds of their own.  Three kinds of
seed are used, and a number means different things in each:

* ``trial``: a trial's own seed, given to :func:`paddysim.trial.run.run_trial` (its scene,
  IMU, perturbation and run-up streams are spawned from it);
* ``sweep``: a sweep's seed; its trials' seeds are derived from it by
  :func:`paddysim.sweep.plan.trial_seed` (so a sweep seed and a trial seed of the same number
  give unrelated trials);
* ``env``: a Gymnasium ``reset(seed=...)`` seed (the env draws the height, the
  simulator's seed and the run-up from it).

Each tuning round takes seeds no earlier round simulated: the round's offset into the
trial ranges is recorded by the script that uses it (``ROUND_OFFSET`` in
experiments/tune_detector.py and experiments/train_risk.py) and in docs/detector.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

SeedKind = Literal["trial", "sweep", "env"]


@dataclass(frozen=True, kw_only=True)
class SeedRange:
    """An inclusive range of seeds of one kind and one purpose."""

    name: str
    first: int
    last: int
    kind: SeedKind
    purpose: str

    def __contains__(self, seed: object) -> bool:
        return isinstance(seed, int) and self.first <= seed <= self.last


#: Every range, in order of first seed (ranges of one kind never overlap).
REGISTRY: tuple[SeedRange, ...] = (
    SeedRange(
        name="training",
        first=10_000,
        last=19_999,
        kind="trial",
        purpose="identification and every fitted or tuned value (detector profile, risk model)",
    ),
    SeedRange(
        name="validation",
        first=20_000,
        last=29_999,
        kind="trial",
        purpose="choices between tuned candidates",
    ),
    SeedRange(
        name="test",
        first=30_000,
        last=39_999,
        kind="trial",
        purpose="held-out tables of docs/, each looked at once",
    ),
    SeedRange(
        name="replicate",
        first=30_100,
        last=30_199,
        kind="sweep",
        purpose="the replicate report of docs/replicate (sweep seed 30100)",
    ),
    SeedRange(
        name="budget_held_out",
        first=30_200,
        last=30_299,
        kind="sweep",
        purpose="held-out sweeps the limits of experiments/budget.toml come from",
    ),
    SeedRange(
        name="ci_budget",
        first=40_000,
        last=40_099,
        kind="sweep",
        purpose="the CI budget sweep of tests/test_ci_budget.py",
    ),
    SeedRange(
        name="default_run",
        first=41_000,
        last=41_999,
        kind="trial",
        purpose="fresh MuJoCo trials of the default test run",
    ),
    SeedRange(
        name="env_held_out",
        first=50_000,
        last=50_499,
        kind="env",
        purpose="policy evaluations (risk policy, PPO), never trained on",
    ),
    SeedRange(
        name="reaction_budget",
        first=50_500,
        last=50_599,
        kind="env",
        purpose="experiments/reaction_budget.py (nothing tuned)",
    ),
    SeedRange(
        name="env_held_out_policy",
        first=51_000,
        last=51_999,
        kind="env",
        purpose="the learned-policy benchmark on RidgeDecision-v0 (experiments/"
        "policy_benchmark.py; docs/env.md), scored once",
    ),
    SeedRange(
        name="env_training",
        first=60_000,
        last=69_999,
        kind="env",
        purpose="policy training and choices (61000-61049: comparing configurations)",
    ),
    SeedRange(
        name="calibration",
        first=72_000,
        last=72_999,
        kind="sweep",
        purpose="physics calibration probes: choosing model parameters against the paper's "
        "outcomes (experiments/knife_edge.py; docs/calibration.md, the physics round of "
        "docs/notes/calibration.md)",
    ),
    SeedRange(
        name="calibration_check",
        first=73_000,
        last=73_999,
        kind="sweep",
        purpose="the calibration's fresh check, looked at once after the parameters are chosen",
    ),
)


#: Blocks inside a range of :data:`REGISTRY` (same kind, nested in one range) that a round
#: uses on its own, so a later round can tell which seeds of the range were looked at.
BLOCKS: tuple[SeedRange, ...] = (
    SeedRange(
        name="policy_training",
        first=63_000,
        last=63_999,
        kind="env",
        purpose="learned-policy training runs (run s: first reset seeds 63000 + 100 s ..; "
        "paddysim.studies.learned_policy)",
    ),
    SeedRange(
        name="policy_validation",
        first=64_000,
        last=64_199,
        kind="env",
        purpose="learned-policy choices: the pilot's spread, the shipped run, the "
        "decision-level rules' settings (experiments/policy_benchmark.py)",
    ),
    SeedRange(
        name="risk_wheels_test_nominal",
        first=34_500,
        last=34_599,
        kind="trial",
        purpose="the wheel round's test block (range test), nominal physics, 40-60 mm: "
        "the wheel and IMU-only risk models, stranded now, the speed-aided EKF",
    ),
    SeedRange(
        name="risk_wheels_test_perturbed",
        first=39_500,
        last=39_599,
        kind="trial",
        purpose="the same block, perturbed physics (nominal seed + 5000)",
    ),
    SeedRange(
        name="paper_levers_test_nominal",
        first=31_500,
        last=31_559,
        kind="trial",
        purpose="the paper rule's guard and per-event thresholds, scored once "
        "(range test), nominal physics, 20 at 0 mm and 8 per height 30-60 mm",
    ),
    SeedRange(
        name="paper_levers_test_perturbed",
        first=36_500,
        last=36_559,
        kind="trial",
        purpose="the same block, perturbed physics (nominal seed + 5000)",
    ),
    SeedRange(
        name="tuning_test_nominal",
        first=34_250,
        last=34_369,
        kind="trial",
        purpose="the physics round (box floats, 20 mm cells): tune_detector's held-out "
        "tables (range test, ROUND_OFFSET 3500 + TEST_BLOCK_OFFSET 750), nominal physics, "
        "scored once: 20 at 0 mm and 8 per height 30-60 mm (34250-34309), 40 and 16 with "
        "--no-perturb",
    ),
    SeedRange(
        name="tuning_test_perturbed",
        first=39_250,
        last=39_309,
        kind="trial",
        purpose="the same block, perturbed physics (nominal seed + 5000; 20 at 0 mm, 8 per height)",
    ),
    SeedRange(
        name="levers_test_nominal",
        first=34_400,
        last=34_459,
        kind="trial",
        purpose="the physics round: the paper rule's guard and per-event thresholds, "
        "scored once (range test), nominal physics, 20 at 0 mm and 8 per height 30-60 mm",
    ),
    SeedRange(
        name="levers_test_perturbed",
        first=39_400,
        last=39_459,
        kind="trial",
        purpose="the same block, perturbed physics",
    ),
    SeedRange(
        name="risk_test_nominal",
        first=34_750,
        last=34_849,
        kind="trial",
        purpose="the physics round's risk test block (range test), nominal physics, "
        "40-60 mm: the wheel and IMU-only risk models, stranded now, scored once",
    ),
    SeedRange(
        name="risk_test_perturbed",
        first=39_750,
        last=39_849,
        kind="trial",
        purpose="the same block, perturbed physics (nominal seed + 5000)",
    ),
    SeedRange(
        name="wheel_detector_test_nominal",
        first=34_900,
        last=34_999,
        kind="trial",
        purpose="the wheel-aware online detector's held-out tables (range test), nominal "
        "physics, scored once: 20 at 0 mm and 16 per height 30-60 mm, run-ups drawn",
    ),
    SeedRange(
        name="wheel_detector_test_perturbed",
        first=37_500,
        last=37_599,
        kind="trial",
        purpose="the same block, perturbed physics (39900-39999 is the shipped profile's "
        "regression check of tests/test_profiles.py)",
    ),
    SeedRange(
        name="force_test_nominal",
        first=34_850,
        last=34_899,
        kind="trial",
        purpose="the force observer and the wheel disturbance observer, scored once "
        "(range test), nominal physics, 10 at 0 mm and 8 per height 30-60 mm "
        "(paddysim.studies.force_trials; training 14900.., validation 24900..)",
    ),
    SeedRange(
        name="force_test_perturbed",
        first=39_850,
        last=39_899,
        kind="trial",
        purpose="the same block, perturbed physics (nominal seed + 5000)",
    ),
    SeedRange(
        name="env_held_out_wheels",
        first=50_300,
        last=50_399,
        kind="env",
        purpose="the policy table with and without the wheel channels (docs/env.md), scored once",
    ),
    SeedRange(
        name="env_held_out_wheels_retune",
        first=50_400,
        last=50_499,
        kind="env",
        purpose="the policy table after re-tuning the risk thresholds on 100 training "
        "episodes (docs/env.md), scored once",
    ),
    SeedRange(
        name="fit_profile_demo_fit",
        first=18_950,
        last=18_952,
        kind="trial",
        purpose="experiments/fit_profile_demo.py: the perturbed robot's free driving that "
        "fit-profile fits to",
    ),
    SeedRange(
        name="fit_profile_demo_test",
        first=38_950,
        last=39_249,
        kind="trial",
        purpose="experiments/fit_profile_demo.py: the same robot at 0 / 50 / 60 mm "
        "(38950 + 100 x height index + trial), default against fitted profile",
    ),
)


def seed_range(name: str) -> SeedRange:
    """The registry's range called ``name``; KeyError naming the known ranges."""
    for r in REGISTRY + BLOCKS:
        if r.name == name:
            return r
    raise KeyError(f"no seed range {name!r} (known: {', '.join(r.name for r in REGISTRY)})")


def registry_markdown() -> str:
    """The registry as a Markdown table (docs/detector.md)."""
    lines = ["| range | seeds | kind | purpose |", "|---|---|---|---|"]
    for r in REGISTRY:
        lines.append(f"| {r.name} | {r.first}-{r.last} | {r.kind} | {r.purpose} |")
    return "\n".join(lines)


def blocks_markdown() -> str:
    """The blocks inside the ranges as a Markdown table (docs/risk.md)."""
    lines = ["| block | seeds | inside range | purpose |", "|---|---|---|---|"]
    for b in BLOCKS:
        parent = next(r.name for r in REGISTRY if r.kind == b.kind and b.first in r)
        lines.append(f"| {b.name} | {b.first}-{b.last} | {parent} | {b.purpose} |")
    return "\n".join(lines)
