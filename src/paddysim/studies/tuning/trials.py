"""The detector tuning's trials: its training, validation and test sets of the seed
registry and the cached trials (:mod:`paddysim.trial.cache`, one identity with the risk
scripts')."""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

from tqdm import tqdm

from paddysim.physics.trial_config import TrialConfig
from paddysim.seeds import seed_range
from paddysim.trial.cache import TrialCache, open_cache
from paddysim.trial.config import trial_config as build_config
from paddysim.trial.provenance import cache_fingerprints
from paddysim.trial.record import TrialRecord, trial_label

SEED_RANGES = {
    name: (seed_range(name).first, seed_range(name).last)
    for name in ("training", "validation", "test")
}


#: Seeds of this tuning round start this far into each range, so it uses seeds no earlier
#: round simulated or looked at: 0 before the drawn run-ups, 2000 for the drawn-run-up
#: round, 3500 for the physics round of the box floats and 20 mm cells (the risk round's
#: 4000 offset holds the seeds 14000-14129 and 24000-24071 above it).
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
        """Short name for tables and scores (:func:`paddysim.trial.record.trial_label`)."""
        return trial_label(self.height_mm, self.seed, self.perturbed)


#: What the tuning reads of a cached trial (:class:`paddysim.trial.record.TrialRecord`;
#: the schedule is the one the trial really ran, stretched by its run-up).
TUNE_RECORD_KEYS = ("imu", "t_contact_s", "stranded", "drive_s", "motor_on_s", "run_up_m")


def trial_config(spec: TrialSpec) -> TrialConfig:
    """The TrialConfig of ``spec`` (:func:`paddysim.trial.config.trial_config`): the full
    schedule with the run-up drawn from ``RUN_UP_RANGE_M`` (a detector is tuned and scored
    on drawn run-ups), perturbed physics via ``Randomization(perturb=True)``."""
    return build_config(spec.height_mm * 1e-3, perturbed=spec.perturbed)


def _simulate_one(job: tuple[TrialSpec, TrialCache]) -> TrialRecord:
    """One trial, from the trial cache or simulated and stored (:mod:`paddysim.trial.cache`);
    its ground truth is not kept (the tuning reads the IMU trace and the outcome)."""
    spec, cache = job
    stored = cache.trial(trial_config(spec), spec.seed, TUNE_RECORD_KEYS)
    record = TrialRecord.from_cache(
        stored, height_mm=spec.height_mm, seed=spec.seed, perturbed=spec.perturbed
    )
    return replace(record, gt=None)


def simulate(specs: Sequence[TrialSpec], workers: int, cache: Path, desc: str) -> list[TrialRecord]:
    """Simulate (or load) the trials (in ``specs``' order), with a progress bar."""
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


def lever_test_specs() -> list[TrialSpec]:
    """The levers' fresh test block (seed blocks ``levers_test_nominal`` and
    ``_perturbed`` of the physics round; the levers' first round used ``paper_levers_test_*``):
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


#: The wheel-aware detector's fresh test block per physics: 20 no-obstacle trials and 16
#: per contact height, run-ups drawn (seed blocks ``wheel_detector_test_*``).
WHEEL_TEST_COUNTS = {0.0: 20, **{float(h): 16 for h in TEST_CONTACT_HEIGHTS_MM}}


def wheel_test_specs() -> list[TrialSpec]:
    """The wheel-aware detector's test trials (blocks ``wheel_detector_test_nominal`` and
    ``_perturbed``, scored once): :data:`WHEEL_TEST_COUNTS` from each block's first seed."""
    blocks = {
        False: seed_range("wheel_detector_test_nominal"),
        True: seed_range("wheel_detector_test_perturbed"),
    }
    specs: list[TrialSpec] = []
    for perturbed, block in blocks.items():
        part = trial_set(block.first, WHEEL_TEST_COUNTS, perturbed=perturbed)
        assert all(s.seed in block for s in part)
        specs += part
    assert all(s.seed in seed_range("test") for s in specs)
    return specs
