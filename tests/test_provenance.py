"""Provenance of a tuned profile and the trial cache keyed on it (fast: no simulation)."""

from __future__ import annotations

import json
import pickle
import shutil
from pathlib import Path

import pytest

from detector.profiles import load_profile
from paddysim.physics.trial_config import TrialConfig
from paddysim.trial import provenance, stamp
from paddysim.trial.cache import TrialCache, trial_key

PROFILE = Path(__file__).resolve().parents[1] / "src" / "detector" / "profiles" / "paddysim.json"


def test_fingerprint_sees_a_physics_change(monkeypatch) -> None:
    before = provenance.physics_fingerprint()
    assert len(before) == 16 and before == provenance.physics_fingerprint()
    changed = {**stamp.outcome_defaults(), "contact_threshold": 0.5}  # another contact rule
    monkeypatch.setattr(stamp, "outcome_defaults", lambda: changed)
    assert provenance.physics_fingerprint() != before


def _imported_fingerprint() -> str:
    """The fingerprint computed as before the start-up work: from the imported modules
    (MuJoCo and all), with inspect.getsource and the dataclasses themselves."""
    import hashlib
    import inspect
    import json
    from dataclasses import asdict

    from paddysim.engine import installed_version
    from paddysim.physics import ridge
    from paddysim.physics.scene import MODELS_DIR
    from paddysim.trial import outcome

    h = hashlib.sha256()
    h.update(f"mujoco=={installed_version('mujoco')}".encode())
    for path in sorted(MODELS_DIR.glob("*.xml")):
        h.update(path.name.encode() + path.read_bytes())
    defaults = {"trial": TrialConfig().to_dict(), "outcome": asdict(outcome.OutcomeParams())}
    h.update(json.dumps(defaults, sort_keys=True, default=str).encode())
    for module in (ridge, outcome):
        h.update(inspect.getsource(module).encode())
    return h.hexdigest()[:16]


def test_fingerprint_without_mujoco_equals_the_imported_modules_one() -> None:
    from dataclasses import asdict

    from paddysim.physics.scene import MODELS_DIR
    from paddysim.trial.outcome import OutcomeParams

    assert stamp.physics_fingerprint() == _imported_fingerprint()
    # each part, and the outcome defaults read from the source (not the import fallback)
    assert stamp.models_dir() == MODELS_DIR
    assert asdict(stamp._dataclass_from_source("paddysim.trial.outcome", "OutcomeParams")()) == (
        asdict(OutcomeParams())
    )


def test_fingerprint_source_reading_sees_a_changed_default(tmp_path, monkeypatch) -> None:
    """The source reading follows a default through an import (ROBOT_REAR_OFFSET from the
    scene module): a changed constant there changes the defaults it reads."""
    text = stamp.module_source("paddysim.physics.scene").replace(
        "ROBOT_HALF_LENGTH = 0.1825", "ROBOT_HALF_LENGTH = 0.25"
    )
    assert "ROBOT_HALF_LENGTH = 0.25" in text
    real = stamp.module_source
    monkeypatch.setattr(
        stamp,
        "module_source",
        lambda name: text if name == "paddysim.physics.scene" else real(name),
    )
    stamp._tree.cache_clear()
    try:
        assert stamp.outcome_defaults()["robot_rear_offset"] == 0.25
    finally:
        stamp._tree.cache_clear()


def test_version_imports_neither_mujoco_nor_numpy() -> None:
    """``paddysim --version`` (fingerprint included) in a fresh process loads no MuJoCo,
    numpy, SciPy or Gymnasium."""
    import subprocess
    import sys

    code = (
        "import sys; from paddysim import cli; rc = cli.main(['--version']); "
        "heavy = [m for m in ('mujoco', 'numpy', 'scipy', 'gymnasium', 'matplotlib') "
        "if m in sys.modules]; print('HEAVY', heavy); sys.exit(rc)"
    )
    src = str(Path(__file__).resolve().parents[1] / "src")
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={**__import__("os").environ, "PYTHONPATH": src},
        check=True,
        timeout=120,
    ).stdout
    assert f"physics fingerprint: {stamp.physics_fingerprint()}" in out
    assert "HEAVY []" in out


def test_fingerprint_sees_another_engine(monkeypatch) -> None:
    """Another MuJoCo release integrates the same model differently: the fingerprint (the
    trial cache's key) moves with the installed version."""
    before = stamp.physics_fingerprint()
    real = stamp.installed_version
    monkeypatch.setattr(
        stamp, "installed_version", lambda name: "99.0.0" if name == "mujoco" else real(name)
    )
    assert stamp.physics_fingerprint() != before


def test_reference_trials_are_training_seeds_in_the_tuning_layout() -> None:
    from paddysim.physics.params import RUN_UP_RANGE_M
    from paddysim.seeds import seed_range

    training = seed_range("training")
    for trial in provenance.REFERENCE_TRIALS:
        assert training.first <= trial.seed <= training.last
        config = trial.config()
        assert config.randomization.run_up_range == RUN_UP_RANGE_M
        assert config.randomization.perturb == trial.perturbed


def _record(tag: str) -> dict:
    return {"imu": tag, "stranded": False}


def test_cache_round_trip_and_one_identity(tmp_path: Path) -> None:
    config, other = TrialConfig(height_m=0.05), TrialConfig(height_m=0.06)
    cache = TrialCache(tmp_path / "c", ("f1",))
    assert cache.load(config, 7) is None
    path = cache.store(config, 7, _record("a"))
    assert path.name == f"{trial_key('f1', config, 7)}.pkl"
    assert cache.load(config, 7) == _record("a")
    assert cache.load(config, 8) is None and cache.load(other, 7) is None
    assert cache.load(config, 7, needs=("imu", "gt")) is None  # a record without them
    # the key is the one both tuning scripts used: [fingerprint, config, seed] as JSON
    text = json.dumps(["f1", config.to_dict(), 7], sort_keys=True, default=str)
    import hashlib

    assert trial_key("f1", config, 7) == hashlib.sha256(text.encode()).hexdigest()[:24]


def test_cache_finds_trials_under_an_equivalent_fingerprint_and_the_former_naming(
    tmp_path: Path,
) -> None:
    config = TrialConfig(height_m=0.03)
    old = tmp_path / "old"
    old.mkdir()
    (old / f"h30_s5_{trial_key('former', config, 5)}.pkl").write_bytes(pickle.dumps(_record("old")))
    assert TrialCache(tmp_path / "new", ("current",), also=(old,)).load(config, 5) is None
    cache = TrialCache(tmp_path / "new", ("current", "former"), also=(old,))
    assert cache.load(config, 5) == _record("old")
    cache.store(config, 5, _record("new"))  # written under the current fingerprint, first
    assert cache.load(config, 5) == _record("new")
    assert not any(p.name.startswith(trial_key("current", config, 5)) for p in old.iterdir())


def test_a_cache_needs_a_fingerprint(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="fingerprint"):
        TrialCache(tmp_path, ())


def test_refingerprint_keeps_the_former_fingerprint_when_the_traces_are_the_same(
    tmp_path: Path, monkeypatch
) -> None:
    path = tmp_path / "p.json"
    shutil.copy(PROFILE, path)
    before = load_profile(path)
    digest = before.provenance["trace_digest"]
    monkeypatch.setattr(provenance, "trace_digest", lambda: digest)
    monkeypatch.setattr(provenance, "physics_fingerprint", lambda: "0123456789abcdef")
    assert provenance.refingerprint(path) == ("0123456789abcdef", digest)
    after = load_profile(path)
    assert after.provenance["physics_fingerprint"] == "0123456789abcdef"
    assert before.provenance["physics_fingerprint"] in after.provenance["equivalent_fingerprints"]
    assert provenance.equivalent_fingerprints(after)[0] == "0123456789abcdef"
    if after.risk is not None:
        assert after.risk.provenance["physics_fingerprint"] == "0123456789abcdef"
    monkeypatch.setattr(provenance, "trace_digest", lambda: "ffffffffffffffff")
    with pytest.raises(provenance.TracesChanged, match="re-tune"):
        provenance.refingerprint(path)
