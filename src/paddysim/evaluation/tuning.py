"""The detector tuning's trials (``experiments/tune_detector.py``): its training,
validation and test sets of the seed registry, the cached trials (:mod:`paddysim.trial.cache`,
one identity with the risk scripts'), and the paper filter's noise chosen by the paper's
Fig. 7(a) criterion (the smoothest a_x estimate that still follows X')."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from detector.model import ModelParams
from detector.paper_filter import FOLLOW_CRITERION, FollowCriterion, follow_ratio
from detector.paper_rule import run_filter
from detector.trace import ImuTrace
from paddysim.physics.params import RUN_UP_RANGE_M, Randomization
from paddysim.physics.trial_config import TrialConfig
from paddysim.seeds import seed_range
from paddysim.trial.cache import TrialCache, open_cache
from paddysim.trial.provenance import cache_fingerprints

SEED_RANGES = {
    name: (seed_range(name).first, seed_range(name).last)
    for name in ("training", "validation", "test")
}


#: Seeds of this tuning round start this far into each range, so it uses seeds no earlier
#: round simulated or looked at: 0 before the drawn run-ups, 2000 for the drawn-run-up
#: round (issue 19), 3500 for the physics round (issue 31; the risk round's 4000 offset
#: holds the seeds 14000-14099 and 24000-24099 above it).
ROUND_OFFSET = 3500


HEIGHTS_MM = (0, 30, 40, 50, 55, 60)  # training and validation heights


TEST_CONTACT_HEIGHTS_MM = (30, 40, 50, 55, 60)


@dataclass(frozen=True, kw_only=True)
class TrialSpec:
    """One simulated trial: ridge height (mm), seed and whether the physics is perturbed."""

    height_mm: float
    seed: int
    perturbed: bool = False

    @property
    def label(self) -> str:
        """Short name for tables and scores."""
        return f"h{self.height_mm:g}_s{self.seed}{'_p' if self.perturbed else ''}"


@dataclass(frozen=True, kw_only=True)
class Trial:
    """A simulated trial's IMU trace and ground truth (times in s from trial start)."""

    spec: TrialSpec
    imu: ImuTrace
    t_contact_s: float | None
    stranded: bool
    motor_on_s: float  # s of motor-on time (motor off - motor on)
    motor_start_s: float  # s, when the motor went on
    run_up_m: float  # m, front of the robot to the ridge's near face


#: What the tuning reads of a cached trial (:func:`paddysim.trial.cache.trial_record`; the
#: schedule is the one the trial really ran, stretched by its run-up).
TUNE_RECORD_KEYS = ("imu", "t_contact_s", "stranded", "motor_on_s", "motor_start_s", "run_up_m")


def trial_config(spec: TrialSpec) -> TrialConfig:
    """The TrialConfig of ``spec``: the full schedule with the run-up drawn from
    ``RUN_UP_RANGE_M`` (issue 19: a detector is tuned and scored on drawn run-ups), perturbed
    physics via ``Randomization(perturb=True)``."""
    randomization = Randomization(run_up_range=RUN_UP_RANGE_M, perturb=spec.perturbed)
    return TrialConfig(height_m=spec.height_mm * 1e-3, randomization=randomization)


def _simulate_one(job: tuple[TrialSpec, TrialCache]) -> Trial:
    """One trial, from the trial cache or simulated and stored (:mod:`paddysim.trial.cache`)."""
    spec, cache = job
    return _trial_from_record(spec, cache.trial(trial_config(spec), spec.seed, TUNE_RECORD_KEYS))


def _trial_from_record(spec: TrialSpec, record: dict) -> Trial:
    return Trial(
        spec=spec,
        imu=record["imu"],
        t_contact_s=record["t_contact_s"],
        stranded=record["stranded"],
        motor_on_s=record["motor_on_s"],
        motor_start_s=record["motor_start_s"],
        run_up_m=record["run_up_m"],
    )


def simulate(specs: Sequence[TrialSpec], workers: int, cache: Path, desc: str) -> list[Trial]:
    """Simulate (or load) the trials, with a progress bar."""
    trials = open_cache(cache, cache_fingerprints())
    jobs = [(s, trials) for s in specs]
    if workers <= 1:
        return [_simulate_one(j) for j in tqdm(jobs, desc=desc, unit="trial")]
    with ProcessPoolExecutor(workers) as ex:
        return list(tqdm(ex.map(_simulate_one, jobs), total=len(jobs), desc=desc, unit="trial"))


def trial_set(first_seed: int, counts: dict[float, int], *, perturbed: bool) -> list[TrialSpec]:
    """``counts[h]`` trials per height h (mm), consecutive seeds from ``first_seed``."""
    specs, seed = [], first_seed
    for h, n in counts.items():
        for _ in range(n):
            specs.append(TrialSpec(height_mm=h, seed=seed, perturbed=perturbed))
            seed += 1
    return specs


#: The test block of this round past ROUND_OFFSET: seed blocks ``tuning_test_nominal`` /
#: ``_perturbed`` (34250 / 39250), between the risk round's blocks.  Earlier rounds' test
#: blocks: 32000 / 37000 (scored before the rule's search got its second pass), then
#: 33000 / 38000 (offset 2000 + 1000).
TEST_BLOCK_OFFSET = 750


def _split(name: str, counts: dict[float, int], perturb: bool) -> list[TrialSpec]:
    """A set's nominal and (when available) perturbed trials, seeds inside its range."""
    lo, hi = SEED_RANGES[name]
    offset = ROUND_OFFSET + {"training": 1000, "test": TEST_BLOCK_OFFSET}.get(name, 0)
    specs = trial_set(lo + offset, counts, perturbed=False)
    if perturb:
        specs += trial_set(lo + offset + 5000, counts, perturbed=True)
    assert all(lo <= s.seed <= hi for s in specs)
    return specs


IDENT_SPECS = [
    TrialSpec(height_mm=0, seed=s) for s in range(10_000 + ROUND_OFFSET, 10_004 + ROUND_OFFSET)
]


def plan_sets(perturb: bool) -> dict[str, list[TrialSpec]]:
    """The training, validation and test trial sets (docs/detector.md, tuning protocol)."""
    n_train, n_val = (10, 6) if perturb else (20, 12)
    test_counts = {0.0: 20, **{float(h): 8 for h in TEST_CONTACT_HEIGHTS_MM}}
    if not perturb:
        test_counts = {0.0: 40, **{float(h): 16 for h in TEST_CONTACT_HEIGHTS_MM}}
    return {
        "training": _split("training", {float(h): n_train for h in HEIGHTS_MM}, perturb),
        "validation": _split("validation", {float(h): n_val for h in HEIGHTS_MM}, perturb),
        "test": _split("test", test_counts, perturb),
    }


#: Noise grid of the paper's filter (continuous intensities): q_a in m^2/s^5 (a_x's
#: random walk: how fast the estimate may follow X'), q_theta in rad^2/s^3 (the pitch's
#: forcing: small = a stiff pitch that leaves X' to a_x).  Ordered smoothest first.
PAPER_NOISE_GRID = {"q_a": (0.03, 0.1, 0.3, 1.0, 3.0, 10.0), "q_theta": (1e-2, 1e-4, 1e-6)}


def follow_ratios(trials: Sequence[Trial], model: ModelParams) -> np.ndarray:
    """RMS(a_x_hat - X') / RMS(X') (1) of the two-accelerometer filter ``model`` on each
    trial (:func:`detector.paper_filter.follow_ratio`); NaN where the filter diverges."""
    out = []
    for tr in trials:
        try:
            est = run_filter(tr.imu, model, use_gyro=False)
            out.append(follow_ratio(est.a_x, tr.imu.accel[:, 0]))
        except ValueError:
            out.append(math.nan)
    return np.array(out)


def choose_paper_noise(
    zero: Sequence[Trial],
    base: ModelParams | None = None,
    criterion: FollowCriterion = FOLLOW_CRITERION,
) -> tuple[ModelParams, dict]:
    """The paper filter's noise by the paper's Fig. 7(a) criterion, on no-obstacle trials.

    Over :data:`PAPER_NOISE_GRID` (smoothest first: q_a ascending, then q_theta
    descending), the first candidate whose worst trial has RMS(a_x_hat - X') / RMS(X') <=
    ``criterion.max_ratio``: the smoothest ``a_x`` estimate that still follows X'.  ``base``
    holds the drive and pitch dynamics (default: the paper's placeholders, ModelParams()).

    Raises:
        ValueError: a trial has contact, or no candidate meets the criterion.
    """
    if any(tr.t_contact_s is not None or tr.spec.height_mm != 0 for tr in zero):
        raise ValueError("the paper filter's noise is chosen on no-obstacle trials only")
    base = base if base is not None else ModelParams()
    grid = []
    for q_a, q_theta in itertools.product(PAPER_NOISE_GRID["q_a"], PAPER_NOISE_GRID["q_theta"]):
        model = replace(base, q_a=q_a, q_theta=q_theta)
        ratios = follow_ratios(zero, model)
        worst = float(np.max(ratios)) if np.all(np.isfinite(ratios)) else math.inf
        grid.append({"q_a": q_a, "q_theta": q_theta, "worst": worst, "ratios": ratios})
        if worst <= criterion.max_ratio:
            record = {
                "criterion": f"max over trials of RMS(a_x_hat - X') / RMS(X') <= "
                f"{criterion.max_ratio:g} (paper Fig. 7(a): the a_x estimate follows X')",
                "max_ratio": criterion.max_ratio,
                "trials": [tr.spec.label for tr in zero],
                "ratio_worst": worst,
                "ratio_median": float(np.median(ratios)),
                "q_a": q_a,
                "q_theta": q_theta,
                "grid": {k: list(v) for k, v in PAPER_NOISE_GRID.items()},
                "tried": [[g["q_a"], g["q_theta"], g["worst"]] for g in grid],
            }
            return model, record
    raise ValueError(
        f"no noise of {PAPER_NOISE_GRID} lets a_x follow X' within {criterion.max_ratio:g} "
        f"(best worst ratio {min(g['worst'] for g in grid):.3f})"
    )


def lever_test_specs() -> list[TrialSpec]:
    """The levers' fresh test block (seed blocks ``levers_test_nominal`` and
    ``_perturbed`` of the physics round; the issue 20 round used ``paper_levers_test_*``):
    the test set's height counts from each block's first seed."""
    counts = {0.0: 20, **{float(h): 8 for h in TEST_CONTACT_HEIGHTS_MM}}
    blocks = {
        False: seed_range("levers_test_nominal"),
        True: seed_range("levers_test_perturbed"),
    }
    specs = []
    for perturbed, block in blocks.items():
        specs += trial_set(block.first, counts, perturbed=perturbed)
        assert all(s.seed in block for s in specs if s.perturbed == perturbed)
    assert all(s.seed in seed_range("test") for s in specs)
    return specs
