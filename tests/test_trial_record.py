"""The one trial record (paddysim.trial.record) and the one TrialConfig builder
(paddysim.trial.config): both cache formats read alike (fast: no simulation)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from detector.trace import ImuTrace
from paddysim.physics.params import RUN_UP_RANGE_M, Randomization
from paddysim.physics.trial_config import TrialConfig
from paddysim.trial.cache import READ_KEYS, TrialCache, has_keys
from paddysim.trial.config import trial_config
from paddysim.trial.record import CACHE_FORMAT, RECORD_KEYS, TrialRecord


def _imu() -> ImuTrace:
    t = np.arange(0.0, 1.0, 0.05)
    rng = np.random.default_rng(7)
    return ImuTrace(
        t=t,
        accel=rng.standard_normal((t.size, 3)),
        gyro=rng.standard_normal((t.size, 3)),
        motor=(t >= 0.2).astype(float),
    )


def _first_format(imu: ImuTrace) -> dict:
    """A record as the cache wrote them before the format key: the motor-on *duration*
    under ``motor_on_s``, the instant under ``motor_start_s``."""
    return {
        "imu": imu,
        "t_contact_s": 6.5,
        "stranded": True,
        "cleared": False,
        "motor_on_s": 18.25,
        "motor_start_s": 2.0,
        "run_up_m": 0.31,
        "perturbation": None,
        "ridge_scale": 1.02,
        "gt": {"t": np.arange(3.0)},
    }


def test_first_format_record_reads_as_the_current_one() -> None:
    imu = _imu()
    old = TrialRecord.from_cache(_first_format(imu), height_mm=50, seed=3, perturbed=False)
    assert (old.motor_on_s, old.drive_s, old.motor_off_s) == (2.0, 18.25, None)
    assert old.label == "h50_s3" and old.stranded and old.t_contact_s == 6.5
    new = TrialRecord.from_cache(old.to_cache(), height_mm=50, seed=3, perturbed=False)
    assert new == old
    assert tuple(old.to_cache()) == RECORD_KEYS and old.to_cache()["format"] == CACHE_FORMAT


def test_needs_accept_either_format_by_the_current_names() -> None:
    first = _first_format(_imu())
    assert has_keys(first, ("drive_s", "motor_on_s", "imu"))
    assert not has_keys(first, ("motor_off_s",))  # the first format never stored it
    assert not has_keys({**first, "format": CACHE_FORMAT}, ("drive_s",))
    current = TrialRecord.from_cache(first, height_mm=0, seed=1, perturbed=True).to_cache()
    assert has_keys(current, READ_KEYS) and has_keys(first, READ_KEYS)


def test_cache_serves_a_first_format_record(tmp_path: Path) -> None:
    config = TrialConfig(height_m=0.05)
    cache = TrialCache(tmp_path, ("f" * 16,))
    cache.store(config, 3, _first_format(_imu()))
    stored = cache.trial(config, 3, ("drive_s", "motor_on_s"))  # found: not simulated
    assert TrialRecord.from_cache(stored, height_mm=50, seed=3, perturbed=False).drive_s == 18.25


@pytest.mark.parametrize("perturbed", [False, True])
def test_trial_config_is_the_tuning_and_simulate_configuration(perturbed: bool) -> None:
    """The builder gives the configurations the cache's keys were made of."""
    drawn = Randomization(run_up_range=RUN_UP_RANGE_M, perturb=perturbed)
    assert trial_config(0.05, perturbed=perturbed) == TrialConfig(
        height_m=0.05, randomization=drawn
    )
    cut = trial_config(0.03, perturbed=perturbed, run_up_range_m=None, duration_s=6.0)
    assert cut == TrialConfig.for_duration(
        6.0, height_m=0.03, randomization=Randomization(perturb=perturbed)
    )
    assert cut.motor_off_s == 6.0 and not cut.stretch_schedule
