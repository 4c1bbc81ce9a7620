"""The run-up drawn per trial (issue 19 item 1): recorded, reproducible, its own stream."""

from __future__ import annotations

import itertools
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from paddysim.cli import main
from paddysim.physics.params import (
    DRIVE_SPEED_MPS,
    MOTOR_OFF_S,
    PAPER_RUN_UP_M,
    RUN_UP_RANGE_M,
    TRIAL_DURATION_S,
    Randomization,
)
from paddysim.physics.runup import (
    RUN_UP_BANDS_M,
    draw_run_up,
    drive_extension_s,
    resolve_run_up,
    run_up_band,
    with_run_up,
)
from paddysim.physics.trial_config import TrialConfig
from paddysim.sweep.manifest import read_manifest
from paddysim.sweep.plan import SweepSpec, spec_from_options
from paddysim.sweep.run import run_sweep
from paddysim.trial.mcap_file import read_trial_metadata
from paddysim.trial.run import run_trial

pytestmark = pytest.mark.sim  # every test here steps MuJoCo or uses a fixture that does

#: A short trial (fixed schedule, motor 2-5 s): enough to reach a ridge 0.10-0.15 m ahead.
SHORT = TrialConfig.for_duration(5.0, height_m=0.05)


def test_draws_are_seeded_uniform_and_in_range() -> None:
    draws = [draw_run_up(RUN_UP_RANGE_M, seed) for seed in range(400)]
    assert draws == [draw_run_up(RUN_UP_RANGE_M, seed) for seed in range(400)]
    lo, hi = RUN_UP_RANGE_M
    assert all(lo <= d <= hi for d in draws)
    # uniform: each third of the range holds about a third of the draws (binomial 400, 1/3:
    # std 9.4; 99.9 % within +-31)
    counts = np.histogram(draws, bins=3, range=RUN_UP_RANGE_M)[0]
    assert np.all(np.abs(counts - 400 / 3) < 31), counts
    assert draw_run_up((0.45, 0.45), 7) == 0.45  # a degenerate range fixes it
    with pytest.raises(ValueError, match="run-up range"):
        draw_run_up((0.5, 0.2), 1)
    with pytest.raises(ValueError, match="run-up range"):
        Randomization(run_up_range=(-0.1, 0.2))


def test_the_schedule_stretches_with_the_run_up() -> None:
    assert drive_extension_s(PAPER_RUN_UP_M) == 0.0
    long = with_run_up(TrialConfig(height_m=0.05), PAPER_RUN_UP_M + 0.09)
    assert long.scene.ridge.run_up == pytest.approx(0.39)
    assert long.motor_off_s == pytest.approx(MOTOR_OFF_S + 0.09 / DRIVE_SPEED_MPS)
    assert long.duration_s == pytest.approx(TRIAL_DURATION_S + 0.09 / DRIVE_SPEED_MPS)
    assert long.randomization.run_up_range is None  # resolved: nothing left to draw
    fixed = with_run_up(SHORT, 0.6)  # a fixed schedule (--duration) is not stretched
    assert (fixed.motor_off_s, fixed.duration_s) == (SHORT.motor_off_s, SHORT.duration_s)
    paper = TrialConfig(height_m=0.05)
    assert resolve_run_up(paper, 3) is paper  # no range: the config as given


def test_a_drawn_run_up_is_recorded_and_reproducible() -> None:
    config = replace(SHORT, randomization=Randomization(run_up_range=(0.10, 0.15)))
    a, b = run_trial(config, 11), run_trial(config, 11)
    for x, y in ((a.imu.accel, b.imu.accel), (a.imu.gyro, b.imu.gyro)):
        np.testing.assert_array_equal(x, y)
    expected = draw_run_up((0.10, 0.15), 11)
    assert a.summary.run_up_mm == pytest.approx(expected * 1e3)
    assert a.parameters["run_up_m"] == expected
    assert a.parameters["scene"]["ridge"]["run_up"] == expected
    near = a.parameters["ridge_layout"]["x_near_m"]
    other = run_trial(replace(config, randomization=Randomization(run_up_range=(0.3, 0.3))), 11)
    assert other.parameters["ridge_layout"]["x_near_m"] - near == pytest.approx(0.3 - expected)
    assert a.summary.t_contact_s is not None  # the robot reached the near ridge


def test_the_run_up_stream_leaves_the_other_draws_alone() -> None:
    """Fixing the drawn value gives the same trial as drawing it: the run-up's stream is
    its own, so the scene and IMU draws of a seed do not depend on it."""
    seed = 5
    drawn = run_trial(replace(SHORT, randomization=Randomization(run_up_range=(0.1, 0.3))), seed)
    value = draw_run_up((0.1, 0.3), seed)
    fixed = run_trial(with_run_up(SHORT, value), seed)
    np.testing.assert_array_equal(drawn.imu.accel, fixed.imu.accel)
    assert drawn.parameters["ridge_scale"] == fixed.parameters["ridge_scale"]


def test_simulate_and_sweep_record_the_run_up(tmp_path: Path, capsys) -> None:
    out = tmp_path / "t.mcap"
    argv = ["simulate", "--height", "50", "--seed", "2", "--duration", "1", "--run-up", "450"]
    assert main([*argv, "--out", str(out), "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["run_up_mm"] == pytest.approx(450.0)
    meta = read_trial_metadata(out)
    assert meta["parameters"]["run_up_m"] == pytest.approx(0.45)
    assert main([*argv[:-1], "100,50", "--out", str(tmp_path / "u.mcap")]) == 2
    assert "run-up" in capsys.readouterr().err
    spec = spec_from_options(
        preset=None,
        heights_mm=[0.0],
        trials=2,
        seed=4,
        orientation="across",
        duration_s=1.0,
        run_up_mm=[100.0, 800.0],
    )
    assert spec.run_up_m == (0.1, 0.8)
    result = run_sweep(spec, tmp_path / "sweep", workers=1, progress=False)
    rows = read_manifest(tmp_path / "sweep" / "manifest.csv")
    assert [r.summary.run_up_mm for r in rows] == [r.summary.run_up_mm for r in result.rows]
    plans = spec.plans()
    assert [r.summary.run_up_mm for r in rows] == pytest.approx(
        [draw_run_up((0.1, 0.8), p.seed) * 1e3 for p in plans]
    )
    record = json.loads((tmp_path / "sweep" / "sweep.json").read_text())
    assert record["run_up_m"] == [0.1, 0.8]


def test_presets_keep_the_papers_layout_and_heights_draw() -> None:
    options = dict(trials=None, seed=0, orientation="across", duration_s=None)
    assert spec_from_options(preset="paper", heights_mm=None, **options).run_up_m is None
    drawn = spec_from_options(preset=None, heights_mm=[0.0, 50.0], **options)
    assert drawn.run_up_m == RUN_UP_RANGE_M
    assert SweepSpec(trials_per_height={0.0: 1}).run_up_m is None


def test_run_up_bands_tile_the_range() -> None:
    bands = list(RUN_UP_BANDS_M.values())
    assert bands[0][0] == RUN_UP_RANGE_M[0] and bands[-1][1] == pytest.approx(RUN_UP_RANGE_M[1])
    assert all(a[1] == b[0] for a, b in itertools.pairwise(bands))
    assert [run_up_band(r) for r in (0.10, 0.4, 0.8)] == ["short", "medium", "long"]
    with pytest.raises(ValueError, match="outside every band"):
        run_up_band(0.05)
