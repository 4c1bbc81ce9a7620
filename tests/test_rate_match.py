"""Any rate the sensor can deliver (issue 28): a recording faster than the detector's
tuned 20 Hz (the HWT905's 200 Hz, an IMU's 1 kHz) is low-passed and resampled to 20 Hz
with a note, and gives the detections of the same motion recorded at 20 Hz."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from scipy.signal import resample_poly

from _synthetic import collision_trace
from detector import pipeline
from detector.io.rate import match_rate
from detector.profiles import load_profile
from paddysim.cli import main
from test_readers import write_csv

#: A seed whose 20 Hz synthetic collision the synthetic profile's paper rule finds.
SEED = 4
#: A motor vibration above the 20 Hz trace's Nyquist frequency, Hz, and amplitude, m/s^2:
#: sampled without a low-pass it would fold to 7 Hz.
VIBRATION_HZ, VIBRATION = 47.0, 0.3


def _fast(trace, up: int):
    """``trace`` (20 Hz) band-limited up to ``20 * up`` Hz, plus the motor vibration."""
    t = np.arange(trace.n * up) * trace.dt / up
    accel = resample_poly(trace.accel, up, 1, axis=0)
    accel += VIBRATION * np.sin(2 * np.pi * VIBRATION_HZ * t)[:, None]
    gyro = resample_poly(trace.gyro, up, 1, axis=0)
    motor = np.repeat(trace.motor, up)
    return replace(trace, t=t, accel=accel, gyro=gyro, motor=motor, angles=None, wheels=None)


@pytest.fixture(scope="module")
def slow():
    return collision_trace(np.random.default_rng(SEED), t_c=8.0, beta_step=5.0).trace


def test_a_20_hz_trace_is_left_alone(slow) -> None:
    same, note = match_rate(slow, 20.0)
    assert same is slow and note is None


@pytest.mark.parametrize("up", [10, 50])  # 200 Hz (HWT905's top rate), 1000 Hz
def test_a_fast_trace_detects_like_its_20_hz_twin(slow, up) -> None:
    profile = load_profile("synthetic")
    base = pipeline.detect(slow, profile=profile).detections
    assert base, "the 20 Hz reference must detect the collision"
    matched, note = match_rate(_fast(slow, up), 20.0)
    assert note is not None and f"resampled from {20 * up:g} Hz" in note
    assert matched.n == slow.n and np.allclose(matched.t, slow.t)
    # the vibration is filtered out, not folded onto 7 Hz
    folded = matched.accel - slow.accel
    assert np.std(folded[40:-40]) < 0.2 * VIBRATION
    got = pipeline.detect(matched, profile=profile).detections
    assert [round(d.t_collision_s, 2) for d in got] == [round(d.t_collision_s, 2) for d in base]


def test_detect_reads_a_200_hz_csv(slow, tmp_path, capsys) -> None:
    write_csv(tmp_path / "20.csv", slow, accel_unit="m/s^2")
    write_csv(tmp_path / "200.csv", _fast(slow, 10), accel_unit="m/s^2")
    runs = {}
    for name in ("20", "200"):
        argv = ["detect", str(tmp_path / f"{name}.csv"), "--profile", "synthetic", "--json"]
        assert main(argv) == 0
        runs[name] = json.loads(capsys.readouterr().out)
    assert runs["200"]["detections"] and [
        round(d["t_collision_s"], 2) for d in runs["200"]["detections"]
    ] == [round(d["t_collision_s"], 2) for d in runs["20"]["detections"]]
    assert any("resampled from 200 Hz" in w for w in runs["200"]["warnings"])
