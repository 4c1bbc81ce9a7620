"""Detector profiles: JSON round trip, the shipped "paddysim" profile, and their use."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from _synthetic import collision_trace
from detector.pipeline import detect
from detector.profiles import (
    Profile,
    load_profile,
    profile_from_dict,
    profile_to_dict,
    save_profile,
)
from paddysim.cli import main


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
    assert "paper/paul/online" in prov["held_out"]["scores"]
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
    deaf = replace(base.decision_for("paul"), accel_peak_db=100.0)
    muted = replace(base, decision={**base.decision, "paul": deaf})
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
