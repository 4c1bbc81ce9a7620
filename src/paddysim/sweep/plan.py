"""The plan of a sweep: which trials (heights x repetitions), their ids, seeds and files.

Seeds: each trial's seed comes from ``numpy.random.SeedSequence(seed, spawn_key=(height
in 0.1 mm, trial index))``, so it depends only on the sweep seed and the trial's
identity, never on worker count or completion order.  Heights are in metres inside, mm in
trial ids, the manifest and at the CLI.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from paddysim.errors import UsageError
from paddysim.paper import PAPER_PRESET
from paddysim.physics.params import (
    MAX_RIDGE_HEIGHT_M,
    ORIENTATIONS,
    RUN_UP_RANGE_M,
    TRIAL_DURATION_S,
    check_run_up_range,
)

#: Trial files' directory inside the sweep directory.
TRIALS_DIR = "trials"
MM_PER_M = 1000.0
#: Named presets (the CLI's ``--preset``).
PRESETS: dict[str, dict[float, int]] = {"paper": PAPER_PRESET}
#: Allowed ridge heights, mm (``paddysim.physics.params.MAX_RIDGE_HEIGHT_M``).
MIN_HEIGHT_MM, MAX_HEIGHT_MM = 0.0, MAX_RIDGE_HEIGHT_M * 1000.0
#: Heights are resolved to 0.1 mm in trial ids and seeds.
HEIGHT_STEPS_PER_MM = 10
#: Longest trial the stretched schedule may make, s (``paddysim.commands._bounds``'s
#: MAX_DURATION_S: the guard against typing ms for s).
MAX_STRETCHED_DURATION_S = 600.0
#: Longest run-up, mm: at the nominal drive speed its stretched schedule
#: (:func:`paddysim.physics.runup.with_run_up`) ends within MAX_STRETCHED_DURATION_S
#: (50 m: 576 s).
MAX_RUN_UP_MM = 50_000.0
#: Trials per height when heights are given without a count (paper: 5 per height).
DEFAULT_TRIALS_PER_HEIGHT = 5
#: Simulated duration of a trial, s (``paddysim.physics.params.TRIAL_DURATION_S``).
DEFAULT_DURATION_S = TRIAL_DURATION_S


@dataclass(frozen=True, kw_only=True)
class TrialPlan:
    """One trial of a sweep.

    Attributes:
        trial_id: e.g. ``h050_t03`` (height in mm, 1-based trial index).
        height_m: ridge height, m.
        trial_index: 1-based repetition index at this height.
        seed: the trial's seed (see :func:`trial_seed`).
        orientation: ``"across"`` or ``"along"``.
        duration_s: simulated duration, s, or None for the full schedule (stretched by the
            run-up, ``TrialConfig.stretch_schedule``).
        file: the trial's MCAP, relative to the sweep directory (POSIX separators).
        perturb: simulate with perturbed physics (``Randomization.perturb``).
        run_up_range_m: (low, high) m, the range the trial's run-up is drawn from (equal
            ends fix it), or None for the paper's layout (``Randomization.run_up_range``).
    """

    trial_id: str
    height_m: float
    trial_index: int
    seed: int
    orientation: str
    duration_s: float | None
    file: str
    perturb: bool = False
    run_up_range_m: tuple[float, float] | None = None

    @property
    def height_mm(self) -> float:
        """Ridge height, mm."""
        return self.height_m * MM_PER_M


@dataclass(frozen=True, kw_only=True)
class SweepSpec:
    """What a sweep runs (everything that determines its results).

    Attributes:
        trials_per_height: ridge height in mm -> number of trials, in run order.
        seed: the sweep's seed (non-negative).
        orientation: ridge orientation, ``"across"`` or ``"along"``.
        duration_s: simulated duration of each trial, s, or None for the full schedule
            (24 s at the paper's run-up, stretched by a longer or shorter run-up).
        preset: the preset's name, or None when the heights were given.
        perturb: every trial draws perturbed physics (:mod:`paddysim.physics.perturbation`).
        run_up_m: (low, high) m: each trial draws its run-up in this range (equal ends fix
            it); None: the paper's layout (0.30 m, :data:`paddysim.physics.params.PAPER_RUN_UP_M`).
    """

    trials_per_height: dict[float, int]
    seed: int = 0
    orientation: str = "across"
    duration_s: float | None = None
    preset: str | None = None
    perturb: bool = False
    run_up_m: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if not self.trials_per_height:
            raise UsageError("no ridge heights given")
        for height_mm, count in self.trials_per_height.items():
            check_height_mm(height_mm)
            if count < 1:
                raise UsageError(f"trial count must be >= 1, got {count} for {height_mm:g} mm")
        if self.seed < 0:
            raise UsageError(f"seed must be >= 0, got {self.seed}")
        if self.orientation not in ORIENTATIONS:
            raise UsageError(
                f"orientation must be one of {', '.join(ORIENTATIONS)}, got {self.orientation!r}"
            )
        if self.duration_s is not None and not (
            math.isfinite(self.duration_s) and self.duration_s > 0.0
        ):
            raise UsageError(f"duration must be > 0 s, got {self.duration_s}")
        if self.run_up_m is not None:
            try:
                check_run_up_range(self.run_up_m)
            except ValueError as exc:
                raise UsageError(str(exc)) from None

    def plans(self) -> list[TrialPlan]:
        """The sweep's trials, in run order (heights as given, then trial index)."""
        out = []
        for height_mm, count in self.trials_per_height.items():
            for index in range(1, count + 1):
                tid = trial_id(height_mm, index)
                out.append(
                    TrialPlan(
                        trial_id=tid,
                        height_m=height_mm / MM_PER_M,
                        trial_index=index,
                        seed=trial_seed(self.seed, height_mm, index),
                        orientation=self.orientation,
                        duration_s=self.duration_s,
                        file=f"{TRIALS_DIR}/{tid}.mcap",
                        perturb=self.perturb,
                        run_up_range_m=self.run_up_m,
                    )
                )
        return out


def check_height_mm(height_mm: float) -> float:
    """Return ``height_mm`` (mm) if it is a valid ridge height, else raise UsageError."""
    if not (math.isfinite(height_mm) and MIN_HEIGHT_MM <= height_mm <= MAX_HEIGHT_MM):
        raise UsageError(
            f"ridge height {height_mm:g} mm is outside {MIN_HEIGHT_MM:g}..{MAX_HEIGHT_MM:g} mm"
        )
    steps = height_mm * HEIGHT_STEPS_PER_MM
    if 0.0 < height_mm < 1.0 / HEIGHT_STEPS_PER_MM:  # a ridge MuJoCo cannot build
        raise UsageError(
            f"ridge height {height_mm:g} mm is below the 0.1 mm step (0 means no ridge)"
        )
    if abs(steps - round(steps)) > 1e-6:
        raise UsageError(f"ridge height {height_mm:g} mm has more than one decimal (0.1 mm steps)")
    return height_mm


def _height_steps(height_mm: float) -> int:
    return round(height_mm * HEIGHT_STEPS_PER_MM)


def trial_id(height_mm: float, index: int) -> str:
    """Trial id, e.g. ``h050_t03`` (``h052p5_t01`` for 52.5 mm); index is 1-based."""
    whole, tenths = divmod(_height_steps(height_mm), HEIGHT_STEPS_PER_MM)
    height = f"{whole:03d}" + (f"p{tenths}" if tenths else "")
    return f"h{height}_t{index:02d}"


def trial_seed(seed: int, height_mm: float, index: int) -> int:
    """The seed of trial ``index`` (1-based) at ``height_mm`` in a sweep seeded ``seed``.

    A 32-bit integer from ``SeedSequence(seed, spawn_key=(height in 0.1 mm, index))``:
    stable across Python processes and versions (no ``hash()``).
    """
    sequence = np.random.SeedSequence(seed, spawn_key=(_height_steps(height_mm), index))
    return int(sequence.generate_state(1, dtype=np.uint32)[0])


def spec_from_options(
    *,
    preset: str | None,
    heights_mm: Sequence[float] | None,
    trials: int | None,
    seed: int,
    orientation: str,
    duration_s: float | None,
    perturb: bool = False,
    run_up_mm: Sequence[float] | None = None,
) -> SweepSpec:
    """Build a SweepSpec from CLI-style options (heights and run-up in mm).

    ``preset`` defaults to ``"paper"`` when no heights are given; ``trials`` overrides
    every count of the preset, and defaults to 5 per height for given heights.
    ``run_up_mm``: one value fixes the run-up, two give the range each trial draws it
    from; None: a preset keeps the paper's layout (0.30 m), given heights draw it from
    :data:`paddysim.physics.params.RUN_UP_RANGE_M`.  ``duration_s`` None: the full schedule (24 s
    in the paper's layout, stretched by a drawn run-up).
    """
    if trials is not None and trials < 1:
        raise UsageError(f"trials per height must be >= 1, got {trials}")
    if heights_mm is not None:
        if preset is not None:
            raise UsageError("give either a preset or heights, not both")
        if len(set(heights_mm)) != len(heights_mm):
            raise UsageError("the heights list a height twice")
        count = DEFAULT_TRIALS_PER_HEIGHT if trials is None else trials
        per_height = {float(check_height_mm(h)): count for h in heights_mm}
        run_up_m = RUN_UP_RANGE_M if run_up_mm is None else run_up_range_m(run_up_mm)
    else:
        preset = "paper" if preset is None else preset
        if preset not in PRESETS:
            raise UsageError(f"unknown preset {preset!r} (known: {', '.join(PRESETS)})")
        per_height = {h: (n if trials is None else trials) for h, n in PRESETS[preset].items()}
        run_up_m = None if run_up_mm is None else run_up_range_m(run_up_mm)
    return SweepSpec(
        trials_per_height=per_height,
        seed=seed,
        orientation=orientation,
        duration_s=duration_s,
        preset=preset,
        perturb=perturb,
        run_up_m=run_up_m,
    )


def run_up_range_m(run_up_mm: Sequence[float]) -> tuple[float, float]:
    """A run-up option in mm (one value: fixed; two: low, high) as a (low, high) range
    in m; UsageError for another count, a range outside 0 <= low <= high or a run-up
    over :data:`MAX_RUN_UP_MM`."""
    if len(run_up_mm) not in (1, 2):
        raise UsageError(f"run-up: give one value or low,high in mm, got {len(run_up_mm)} values")
    if max(run_up_mm) > MAX_RUN_UP_MM:
        raise UsageError(
            f"run-up must be at most {MAX_RUN_UP_MM:g} mm (its stretched schedule would pass "
            f"the {MAX_STRETCHED_DURATION_S:g} s cap), got {max(run_up_mm):g}"
        )
    lo, hi = run_up_mm[0] / MM_PER_M, run_up_mm[-1] / MM_PER_M
    try:
        return check_run_up_range((lo, hi))
    except ValueError:
        raise UsageError(
            f"run-up must satisfy 0 <= low <= high mm, got {','.join(f'{v:g}' for v in run_up_mm)}"
        ) from None
