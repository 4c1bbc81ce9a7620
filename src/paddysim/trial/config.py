"""The one way the studies, the sweep and the commands build a trial's configuration."""

from __future__ import annotations

from paddysim.physics.params import RUN_UP_RANGE_M, Orientation, Randomization
from paddysim.physics.trial_config import TrialConfig


def trial_config(
    height_m: float,
    *,
    perturbed: bool = False,
    run_up_range_m: tuple[float, float] | None = RUN_UP_RANGE_M,
    duration_s: float | None = None,
    orientation: Orientation = "across",
) -> TrialConfig:
    """A trial of ridge height ``height_m`` (m) with its randomisation and schedule.

    ``perturbed``: perturbed physics (``Randomization(perturb=True)``); ``run_up_range_m``:
    the run-up's draw range, m (the tuning and risk studies draw in ``RUN_UP_RANGE_M``;
    None: the paper's fixed run-up); ``duration_s``: None for the full schedule stretched
    by the run-up, else the schedule cut to fit (:meth:`TrialConfig.for_duration`);
    ``orientation``: the ridge's orientation.
    """
    randomization = Randomization(perturb=perturbed, run_up_range=run_up_range_m)
    return TrialConfig.for_duration(
        duration_s, height_m=height_m, orientation=orientation, randomization=randomization
    )
