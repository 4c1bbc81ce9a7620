"""Tests of the paper's decision rule (detector.decision.paper_rule), offline and online.

Scenario (src/detector/estimation/synthetic.py): motor on 2-14 s of an 18 s trace at 20 Hz, lobe
pitching at 1.33 Hz, a soft collision (true beta steps to 5 1/s) at t_c. The
thresholds were tuned on seeds 100-109; these tests use held-out seeds 0-9.
"""

from __future__ import annotations

import functools
from dataclasses import fields, replace

import numpy as np
import pytest

from _synthetic import collision_trace
from detector.decision import DecisionParams, Detector, OnlineDetecting, motor_edges, run_online
from detector.decision.paper_rule import PaperDetector
from detector.trace import ImuTrace

SEEDS = range(10)
CONTACTS = (6.5, 8.0, 9.5)  # s
BETA_STEP = 5.0  # 1/s
TOL_S = 0.25  # s, the timing tolerance


@functools.cache
def _trace(seed: int, t_c: float | None) -> ImuTrace:
    """The trace of ``seed`` with contact at ``t_c``, made once per session (several tests
    read the same traces); its arrays are read-only, so no test can change another's."""
    trace = collision_trace(np.random.default_rng(seed), t_c=t_c, beta_step=BETA_STEP).trace
    for field in fields(trace):
        value = getattr(trace, field.name)
        if isinstance(value, np.ndarray):
            value.flags.writeable = False
    return trace


@functools.cache
def _online_paul(seed: int, t_c: float | None) -> tuple:
    """The gyro-fused Paul detector's online detections on ``_trace(seed, t_c)``, made once
    (two tests start from them; a tuple of frozen detections)."""
    trace = _trace(seed, t_c)
    return tuple(run_online(PaperDetector(wavelet="paul", use_gyro=True).online(trace.dt), trace))


def test_paper_detector_satisfies_protocols() -> None:
    det = PaperDetector()
    assert isinstance(det, Detector)
    assert isinstance(det.online(0.05), OnlineDetecting)


@pytest.mark.heavy
def test_offline_paul_finds_collisions_within_tolerance() -> None:
    # Paul (the paper's choice) with the gyro-fused filter, 30 held-out collisions.
    # Measured (docs/detector.md): 24 found, all within 0.1 s, and one trace with an
    # extra detection 3.6 s early. Required: >= 75 % found within 0.25 s, and at most
    # one detection in all 30 traces that is not within 0.25 s of the contact.
    det = PaperDetector(wavelet="paul", use_gyro=True)
    found = wrong = 0
    for t_c in CONTACTS:
        for seed in SEEDS:
            dets = det.detect(_trace(seed, t_c)).detections
            good = [d for d in dets if abs(d.t_collision_s - t_c) <= TOL_S]
            found += bool(good)
            wrong += len(dets) - len(good)
    assert found >= 0.75 * len(CONTACTS) * len(SEEDS)
    assert wrong <= 1


def _no_detection_without_collision(wavelet: str, seeds: range) -> None:
    # (The Mexican hat's oscillating power gives false peaks: 3 of 10 held-out
    # no-collision traces; it is not held to this test, see docs/detector.md.)
    det = PaperDetector(wavelet=wavelet, use_gyro=True)
    for seed in seeds:
        assert det.detect(_trace(seed, None)).detections == (), seed


@pytest.mark.heavy
@pytest.mark.parametrize("wavelet", ["paul", "morlet"])
def test_no_detection_without_collision(wavelet: str) -> None:
    _no_detection_without_collision(wavelet, SEEDS)


@pytest.mark.parametrize("wavelet", ["paul", "morlet"])
def test_no_detection_without_collision_first_seeds(wavelet: str) -> None:
    """The fast tier's part of the test above: its first three held-out seeds."""
    _no_detection_without_collision(wavelet, SEEDS[:3])


@pytest.mark.parametrize("wavelet", ["morlet", "mexhat"])
def test_other_mothers_time_their_detections(wavelet: str) -> None:
    # Morlet and Mexican hat find fewer collisions with this rule (the paper, too,
    # preferred Paul); what they do detect must be timed within 0.25 s.
    det = PaperDetector(wavelet=wavelet, use_gyro=True)
    found = 0
    t_c = 8.0
    for seed in SEEDS:
        for d in det.detect(_trace(seed, t_c)).detections:
            if abs(d.t_collision_s - t_c) < 1.5:  # this detection is the collision
                assert abs(d.t_collision_s - t_c) <= TOL_S
                found += 1
    assert found >= 3


@pytest.mark.heavy
def test_online_decides_after_contact_within_documented_delay() -> None:
    decision = DecisionParams.for_wavelet("paul")
    det = PaperDetector(wavelet="paul", use_gyro=True, decision=decision)
    max_delay = decision.online_delay_s + 1.5  # s, documented bound (peak lag <= 1.5 s)
    found = 0
    for t_c in CONTACTS:
        for seed in range(6):
            trace = _trace(seed, t_c)
            dets = run_online(det.online(trace.dt), trace)
            for d in dets:
                if abs(d.t_collision_s - t_c) <= TOL_S:
                    assert t_c <= d.t_decision_s <= t_c + max_delay, (seed, t_c, d)
                    assert d.t_decision_s >= d.t_collision_s
                    found += 1
    assert found >= 12  # of 18 (measured 13)


def test_online_never_uses_future_samples() -> None:
    det = PaperDetector(wavelet="paul", use_gyro=True)
    trace = _trace(3, 8.0)
    full = _online_paul(3, 8.0)
    assert full, "the scenario should produce a detection"
    cut_times = [full[0].t_decision_s - trace.dt, full[0].t_decision_s, 9.0, 15.0]
    for t_cut in cut_times:
        n = int(np.searchsorted(trace.t, t_cut, side="right"))
        truncated = run_online(det.online(trace.dt), trace.head(n))
        expected = tuple(d for d in full if d.t_decision_s <= trace.t[n - 1])
        assert truncated == expected, t_cut


def test_offline_decision_time_is_end_of_trace() -> None:
    trace = _trace(3, 8.0)
    result = PaperDetector(use_gyro=True).detect(trace)
    assert result.detections
    assert all(d.t_decision_s == trace.t[-1] for d in result.detections)
    for key in ("t", "a_x_hat", "beta_hat", "accel_band_power", "beta_band_power"):
        assert result.series[key].shape == (trace.n,)


def test_motor_edges() -> None:
    t = 0.05 * np.arange(10)
    u = np.array([0, 0, 1, 1, 1, 0, 0, 1, 1, 1], dtype=float)
    np.testing.assert_allclose(motor_edges(t, u), [0.10, 0.25, 0.35])


def test_missing_motor_command_is_rejected() -> None:
    trace = replace(_trace(0, 8.0), motor=None)
    with pytest.raises(ValueError, match="motor"):
        PaperDetector().detect(trace)


def test_decision_params_validation() -> None:
    with pytest.raises(ValueError, match="online_delay_s"):
        DecisionParams(online_delay_s=0.5)
    with pytest.raises(ValueError, match="guard_s"):
        DecisionParams(guard_s=-1.0)
    with pytest.raises(ValueError, match="unknown wavelet"):
        DecisionParams.for_wavelet("haar")


# --- detector.pipeline --------------------------------------------------------------


@pytest.mark.parametrize("method", ["paper", "beta-threshold", "accel-threshold", "cusum"])
@pytest.mark.parametrize("mode", ["offline", "online"])
def test_pipeline_runs_every_method_and_mode(method: str, mode: str) -> None:
    from detector.pipeline import detect

    trace = collision_trace(np.random.default_rng(3), t_c=8.0, beta_step=10.0).trace  # clear
    result = detect(trace, method=method, mode=mode, use_gyro=True)
    assert result.method == method and result.mode == mode
    assert result.estimates is not None and result.estimates.x.shape == (trace.n, 6)
    for key in ("t", "a_x_hat", "beta_hat", "accel_band_power", "beta_band_power"):
        assert result.series[key].shape == (trace.n,)
    assert any(abs(d.t_collision_s - 8.0) <= 1.0 for d in result.detections)


def test_pipeline_online_paper_matches_online_detector() -> None:
    from detector.pipeline import detect

    trace = _trace(3, 8.0)
    result = detect(trace, mode="online", use_gyro=True)
    assert PaperDetector(use_gyro=True).wavelet == "paul"  # the detector of _online_paul
    assert result.detections == _online_paul(3, 8.0)


def test_pipeline_rejects_bad_input() -> None:
    from detector.pipeline import detect

    trace = _trace(0, 8.0)
    with pytest.raises(ValueError, match="motor"):
        detect(replace(trace, motor=None))
    with pytest.raises(ValueError, match="unknown method"):
        detect(trace, method="magic")
    with pytest.raises(ValueError, match="unknown mode"):
        detect(trace, mode="later")
    with pytest.raises(ValueError, match="unknown wavelet"):
        detect(trace, wavelet="haar")
    t = trace.t.copy()
    t[100:] += 0.02
    with pytest.raises(ValueError, match="uniformly sampled"):
        detect(replace(trace, t=t))
    with pytest.raises(ValueError, match="too short"):
        detect(trace.head(60))


def test_pipeline_warns_about_inferred_motor_and_rate() -> None:
    from detector.pipeline import detect

    trace = replace(_trace(0, 8.0), motor_inferred=True)
    result = detect(trace)
    assert any("inferred" in w for w in result.warnings)


def test_pipeline_plot_writes_png(tmp_path) -> None:
    from detector.pipeline import detect, plot

    trace = _trace(3, 8.0)
    result = detect(trace, use_gyro=True)
    out = plot(result, trace, tmp_path / "fig7.png", t_contact_s=8.0)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_steepest_rise_timing_finds_a_step() -> None:
    """timing="steepest_rise" puts the collision at a nose-up step of a_x (the ride-up),
    where the default (deepest deceleration) would pick the trough before it."""
    from detector.decision.paper_rule import collision_time

    t = 0.05 * np.arange(400)
    a_x = np.where(t >= 10.0, 1.5, 0.0) - 0.3 * ((t > 8.5) & (t < 9.1))
    d = DecisionParams(timing="steepest_rise", decel_lag_s=0.0, smooth_s=0.5)
    assert abs(collision_time(t, a_x, 10.5, d) - 10.0) <= 0.05 + 1e-9  # one sample
    default = replace(d, timing="deepest_deceleration")
    assert abs(collision_time(t, a_x, 10.5, default) - 8.8) <= 0.1
    with pytest.raises(ValueError, match="timing"):
        DecisionParams(timing="nope")
