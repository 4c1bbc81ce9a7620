"""Detector profiles: JSON round trip, the shipped "paddysim" profile, and their use."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import binom, poisson

from _synthetic import collision_trace
from detector.decision import run_online
from detector.pipeline import detect, make_detector
from detector.profiles import (
    Profile,
    load_profile,
    profile_from_dict,
    profile_to_dict,
    save_profile,
)
from paddysim.cli import main
from paddysim.evaluation.metrics import ScoringParams, match_detections
from paddysim.studies.tuning.trials import TrialSpec, trial_config
from paddysim.trial.provenance import physics_fingerprint, trace_digest
from paddysim.trial.run import run_trial


def test_round_trip_through_json(tmp_path) -> None:
    prof = load_profile("paddysim")
    path = tmp_path / "p.json"
    save_profile(prof, path)
    again = load_profile(path)
    assert again == prof
    assert profile_from_dict(json.loads(path.read_text())) == prof


def test_shipped_profile_records_its_provenance() -> None:
    prof = load_profile("paddysim")
    assert prof.name == "paddysim"
    prov = prof.provenance
    assert prov["method"] == "experiments/tune_detector.py"
    assert prov["identification"]["nis_mean"] > 0
    assert "paper/paul/online/nominal" in prov["held_out"]["scores"]
    assert prov["logistic"]["training_samples"] > 0 and prof.logistic.weights
    # Identified, not the placeholders: the pitch frequency comes from the trials.
    assert prof.model.omega_p != load_profile("synthetic").model.omega_p


def test_unknown_fields_and_names_are_refused(tmp_path) -> None:
    with pytest.raises(ValueError, match="unknown profile 'nope'"):
        load_profile("nope")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"name": "x", "model": {"tau_typo": 1.0}}))
    with pytest.raises(ValueError, match="unknown field"):
        load_profile(bad)
    bad.write_text("[1, 2]")
    with pytest.raises(ValueError, match="JSON object"):
        load_profile(bad)


def test_profile_parameters_reach_the_detector() -> None:
    """A rule that cannot fire (peak threshold +100 dB) in the profile silences the paper's rule."""
    trace = collision_trace(np.random.default_rng(42), t_c=8.0, beta_step=5.0).trace
    base = load_profile("synthetic")
    assert detect(trace, method="paper", profile=base).detections  # a clear collision
    # the paper's rule reads the profile's paper_filter section (tests/test_paper_filter.py
    # checks that the gyro-aided variant reads the top-level one)
    deaf = replace(base.paper_filter.decision_for("paul"), accel_peak_db=100.0)
    muted = replace(base, paper_filter=base.paper_filter.with_decision("paul", deaf))
    assert detect(trace, method="paper", profile=muted).detections == ()
    # And the baselines' thresholds come from the profile too (a stronger collision).
    strong = collision_trace(np.random.default_rng(3), t_c=8.0, beta_step=10.0).trace
    cusum = replace(base, cusum=replace(base.cusum, threshold=1e9))
    assert detect(strong, method="cusum", profile=base).detections
    assert detect(strong, method="cusum", profile=cusum).detections == ()


def test_synthetic_profile_equals_code_defaults() -> None:
    prof = load_profile("synthetic")
    d = profile_to_dict(prof)
    assert profile_from_dict(d) == replace(Profile(name="synthetic"), provenance=prof.provenance)


def test_cli_rejects_a_bad_profile(tmp_path, capsys) -> None:
    f = tmp_path / "x.csv"
    f.write_text("t(s),ax(g)\n0,0\n")
    assert main(["detect", str(f), "--profile", "nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--profile" in err[0]


# -- the shipped profile against the simulator ---------------------------------------------

_ROOT = Path(__file__).resolve().parents[1]
#: Seeds of the fresh-trial regression check: inside the test range (30000-39999), never
#: used for tuning or choosing, and not among the held-out table's trials (30000-35999 used).
REGRESSION_SEEDS = range(39_900, 39_999)


def test_profile_was_tuned_on_the_current_physics() -> None:
    """Fails when the MJCF, the ridge / scene / outcome defaults or the ridge / outcome code
    changed since experiments/tune_detector.py wrote the shipped profile."""
    tuned = load_profile("paddysim").provenance.get("physics_fingerprint")
    now = physics_fingerprint()
    assert tuned == now, (
        f"the physics changed (fingerprint {now}, profile tuned on {tuned}): re-run "
        "experiments/tune_detector.py to re-tune src/detector/profiles/paddysim.json (or, "
        "for a change that keeps the traces byte-identical, its --refingerprint)"
    )


@pytest.mark.sim
def test_reference_traces_match_the_tuned_physics() -> None:
    """The fingerprint covers the files the physics is defined in; the trace digest catches
    a change anywhere else (simulator, hydrodynamics, IMU model): three reference trials
    must reproduce the traces the profile was tuned on, byte for byte."""
    tuned = load_profile("paddysim").provenance.get("trace_digest")
    now = trace_digest()
    assert tuned == now, (
        f"simulated traces changed (digest {now}, profile tuned on {tuned}): re-run "
        "experiments/tune_detector.py"
    )


@pytest.mark.sim
def test_shipped_profile_detects_fresh_mujoco_trials() -> None:
    """A handful of fresh simulated trials (nominal and perturbed): the
    fast online method must not fall below its documented held-out detection rate (the
    binomial 1 % quantile for this many trials) nor raise more false alarms than its
    documented rate allows (Poisson 99 % quantile), and it must stay causal."""
    profile = load_profile("paddysim")
    documented = profile.provenance["held_out"]["scores"]
    heights = (40.0, 50.0, 60.0, 0.0, 0.0)
    conditions = [False, True]
    seeds = iter(REGRESSION_SEEDS)
    for perturbed in conditions:
        ref = documented[f"logistic/paul/online/{'perturbed' if perturbed else 'nominal'}"]
        hits, n_contact, false_alarms = 0, 0, 0
        for h in heights:
            spec = TrialSpec(height_mm=h, seed=next(seeds), perturbed=perturbed)
            r = run_trial(trial_config(spec), spec.seed)
            dets = detect(r.imu, method="logistic", mode="online", profile=profile).detections
            t_c = r.summary.t_contact_s
            hit, fa = match_detections(dets, t_c, ScoringParams())
            hits += hit is not None
            n_contact += t_c is not None
            false_alarms += fa
            if h == 50.0:
                _assert_causal(r.imu, profile, dets)
        need = binom.ppf(0.01, n_contact, ref["detection_rate"])
        allowed = poisson.ppf(0.99, len(heights) * ref["false_alarms_per_trial"])
        assert hits >= need, (perturbed, hits, n_contact, ref["detection_rate"])
        assert false_alarms <= allowed, (perturbed, false_alarms, ref["false_alarms_per_trial"])


def _assert_causal(trace, profile, full) -> None:
    """Truncated traces give the same online detections up to each cut."""
    assert full, "the 50 mm trial should be detected"
    for t_cut in (full[0].t_decision_s - trace.dt, full[0].t_decision_s, 8.0):
        n = int(np.searchsorted(trace.t, t_cut, side="right"))
        cut = trace.head(n)
        online = make_detector("logistic", profile=profile).online(trace.dt)
        assert run_online(online, cut) == tuple(d for d in full if d.t_decision_s <= cut.t[-1])
