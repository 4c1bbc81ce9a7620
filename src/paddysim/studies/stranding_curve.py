"""The stranding curve: stranded fraction vs ridge height on a fine grid, with many seeds
(``experiments/stranding_curve.py`` is its command line).  Seeds are the sweep's
(:func:`paddysim.sweep.plan.trial_seed`); the X' visibility ratio is
:func:`paddysim.evaluation.visibility.collision_visibility`."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from paddysim.evaluation.visibility import collision_visibility


@dataclass(frozen=True, kw_only=True)
class CurveRow:
    """One height of the stranding curve."""

    height_mm: float
    trials: int
    stranded: int
    cleared: int
    mean_t_contact_s: float
    mean_speed_mps: float
    mean_visibility_x: float

    @property
    def fraction(self) -> float:
        """Stranded fraction, 0..1."""
        return self.stranded / self.trials


def _one(
    job: tuple[float, int, float, str | None],
) -> tuple[float, bool, bool, float, float, float]:
    """One trial (height mm, seed, duration s, variant models directory or None): height,
    stranded, cleared, contact time (s, NaN: none), mean speed (m/s), X' visibility."""
    from paddysim.physics import scene as scene_module
    from paddysim.physics.trial_config import TrialConfig
    from paddysim.trial.run import run_trial

    height_mm, seed, duration, models = job
    if models:  # a variant scene.xml/robot.xml (calibration experiments only)
        scene_module.SCENE_XML = Path(models) / "scene.xml"
    r = run_trial(TrialConfig(height_m=height_mm / 1e3, duration_s=duration), seed)
    s = r.summary
    vis = collision_visibility(r.imu, s.t_contact_s)
    return (
        height_mm,
        s.stranded,
        s.cleared,
        float("nan") if s.t_contact_s is None else s.t_contact_s,
        s.mean_speed_before_contact_mps,
        float("nan") if vis is None else vis.ratios[0],
    )


def stranding_curve(
    heights_mm: list[float],
    trials: int,
    *,
    seed: int = 0,
    duration_s: float = 18.0,
    workers: int = 2,
    models: str | None = None,
) -> list[CurveRow]:
    """Run ``trials`` default-parameter trials per height (mm) and tabulate the outcomes."""
    from paddysim.sweep.plan import trial_seed

    jobs = [
        (h, trial_seed(seed, h, i), duration_s, models)
        for h in heights_mm
        for i in range(1, trials + 1)
    ]
    with ProcessPoolExecutor(workers) as ex:
        res = list(ex.map(_one, jobs))
    rows = []
    for h in heights_mm:
        rs = [r for r in res if r[0] == h]
        rows.append(
            CurveRow(
                height_mm=h,
                trials=len(rs),
                stranded=sum(r[1] for r in rs),
                cleared=sum(r[2] for r in rs),
                mean_t_contact_s=nanmean([r[3] for r in rs]),
                mean_speed_mps=nanmean([r[4] for r in rs]),
                mean_visibility_x=nanmean([r[5] for r in rs]),
            )
        )
    return rows


def nanmean(values: list[float]) -> float:
    """The mean of the finite values (NaN when there is none)."""
    arr = np.asarray(values, dtype=float)
    return float(np.mean(arr[np.isfinite(arr)])) if np.isfinite(arr).any() else float("nan")
