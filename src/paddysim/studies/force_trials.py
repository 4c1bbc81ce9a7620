"""The force observer's and the wheel disturbance observer's trials: training,
validation and test sets of the seed registry, nominal and perturbed physics, drawn
run-ups, written as MCAP trial files so that they are read back exactly as
``paddysim score`` reads a recording.

Seeds: training and validation ``ROUND_OFFSET`` into their ranges (14900.. / 19900..
and 24900.. / 29900..: above the risk round's 14750-14879 and 24750-24821), the test
block ``force_test_nominal`` / ``force_test_perturbed`` (34850-34899 / 39850-39899) of
:mod:`paddysim.seeds`, scored once.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from paddysim.seeds import seed_range
from paddysim.trial.config import trial_config
from paddysim.trial.record import trial_label

#: Seeds of this round start this far into the training and validation ranges: past the
#: risk round's (offset 4750: 14750-14879, 24750-24821) and the tuning round's (3500).
ROUND_OFFSET = 4_900
PERTURBED_OFFSET = 5_000  # perturbed trials: nominal seed + 5000 (same range)
#: Trials per height, nominal and perturbed each: 0 mm (no obstacle: the false alarms)
#: and the issue's 30-60 mm.
TRAIN_COUNTS = {0.0: 4, 30.0: 3, 40.0: 3, 45.0: 3, 50.0: 3, 55.0: 3, 60.0: 3}
VAL_COUNTS = TRAIN_COUNTS
TEST_COUNTS = {0.0: 10, 30.0: 8, 40.0: 8, 50.0: 8, 55.0: 8, 60.0: 8}
SPLITS = ("train", "val", "test")


@dataclass(frozen=True, kw_only=True)
class ForceTrial:
    """One trial of the round: its ridge height (mm), seed and physics."""

    split: str
    height_mm: float
    seed: int
    perturbed: bool

    @property
    def label(self) -> str:
        """The trial's file stem (:func:`paddysim.trial.record.trial_label`)."""
        return trial_label(self.height_mm, self.seed, self.perturbed)


def _first_seed(split: str) -> int:
    if split == "test":
        return seed_range("force_test_nominal").first
    name = {"train": "training", "val": "validation"}[split]
    return seed_range(name).first + ROUND_OFFSET


def trials(split: str) -> list[ForceTrial]:
    """The trials of ``split`` ("train", "val" or "test"), nominal then perturbed."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; choose one of {', '.join(SPLITS)}")
    counts = {"train": TRAIN_COUNTS, "val": VAL_COUNTS, "test": TEST_COUNTS}[split]
    out: list[ForceTrial] = []
    for perturbed in (False, True):
        seed = _first_seed(split) + (PERTURBED_OFFSET if perturbed else 0)
        for h, n in counts.items():
            for _ in range(n):
                out.append(ForceTrial(split=split, height_mm=h, seed=seed, perturbed=perturbed))
                seed += 1
    if split == "test":
        blocks = (seed_range("force_test_nominal"), seed_range("force_test_perturbed"))
        assert all(t.seed in blocks[t.perturbed] for t in out)
    return out


def simulate_split(split: str, out_dir: Path) -> list[Path]:
    """Write every trial of ``split`` as ``out_dir/<split>/<label>.mcap`` (trials already
    written are kept); the files, in the split's order."""
    from paddysim.trial.run import simulate_to_file

    d = out_dir / split
    d.mkdir(parents=True, exist_ok=True)
    paths = []
    for t in trials(split):
        path = d / f"{t.label}.mcap"
        if not path.exists():
            config = trial_config(t.height_mm * 1e-3, perturbed=t.perturbed)
            summary = simulate_to_file(config, t.seed, path)
            if summary.status != "ok":
                print(f"{t.label}: {summary.error}")
                continue
        paths.append(path)
    return paths
