"""The engine is pinned, the installs are locked, and every output says which engine made it.

A fresh machine must install what the detector profile was tuned on: ``pyproject.toml``
pins MuJoCo exactly, ``requirements/lock.txt`` pins everything, the profile records its
engine (``provenance.engine``), and these three must agree.  A different MuJoCo is warned
about once per command, which still runs.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import tomllib

from detector.profiles import load_profile
from paddysim import cli, engine
from paddysim.trial import stamp

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements" / "lock.txt"


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _lock() -> dict[str, str]:
    pins = {}
    for line in LOCK.read_text(encoding="utf-8").splitlines():
        if line.strip() and not line.startswith("#"):
            name, _, version = line.partition("==")
            assert version, f"lock line without an exact pin: {line!r}"
            pins[_norm(name)] = version.strip()
    return pins


def _project() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]


def _requirement_name(req: str) -> str:
    return _norm(re.match(r"[A-Za-z0-9._-]+", req).group(0))


def test_pyproject_pins_the_engine_exactly_as_the_lock_does() -> None:
    deps = _project()["dependencies"]
    mujoco = [d for d in deps if _requirement_name(d) == "mujoco"]
    assert len(mujoco) == 1
    match = re.fullmatch(r"mujoco==([0-9][0-9.]*)", mujoco[0].split(";")[0].strip())
    assert match, f"MuJoCo must be pinned exactly in pyproject.toml, found {mujoco[0]!r}"
    assert _lock()["mujoco"] == match.group(1)


def test_the_lock_pins_every_dependency_and_extra() -> None:
    project, lock = _project(), _lock()
    requirements = list(project["dependencies"])
    for extra in project["optional-dependencies"].values():
        requirements += extra
    missing = sorted(
        {
            _requirement_name(r)
            for r in requirements
            if "python_version <" not in r  # tomli: only below Python 3.11
        }
        - set(lock)
    )
    assert not missing, f"not in requirements/lock.txt: {missing} (experiments/update_lock.py)"


def test_the_lock_and_the_profile_name_the_same_engine() -> None:
    """The profile was tuned (or re-fingerprinted, traces byte-identical) on the locked
    engine: moving one without the other fails here (docs/model.md "Engine")."""
    recorded = load_profile("paddysim").provenance.get("engine")
    assert recorded, "the paddysim profile records no engine (provenance.engine)"
    lock = _lock()
    assert set(recorded) == set(engine.PROFILE_DISTRIBUTIONS)
    for name, version in recorded.items():
        assert lock[name] == version, (
            f"the profile was tuned on {name} {version}, the lock installs {lock[name]}"
        )


def test_the_running_engine_is_the_locked_one() -> None:
    """The suite's reference numbers hold for the locked install only."""
    lock = _lock()
    for name in engine.PROFILE_DISTRIBUTIONS:
        assert engine.installed_version(name) == lock[name], (
            f"{name} {engine.installed_version(name)} is installed, the lock pins {lock[name]}: "
            "install with python3 -m pip install -c requirements/lock.txt -e '.[test]'"
        )


def _other_mujoco(monkeypatch, version: str = "99.1.0") -> None:
    """Pretend another MuJoCo is installed (every module that asks for the version)."""
    from paddysim.sweep import record as sweep_record

    real = engine.installed_version
    fake = lambda name: version if name == "mujoco" else real(name)  # noqa: E731
    for module in (engine, stamp, sweep_record):
        monkeypatch.setattr(module, "installed_version", fake)


def test_mismatch_line_names_both_versions(monkeypatch) -> None:
    assert engine.engine_mismatch() is None  # the locked install
    _other_mujoco(monkeypatch)
    line = engine.engine_mismatch()
    tuned = engine.tuned_engine()["mujoco"]
    assert line is not None and "\n" not in line
    assert "MuJoCo 99.1.0" in line and f"MuJoCo {tuned}" in line


def test_version_names_the_engine_and_the_physics(capsys) -> None:
    assert cli.main(["--version"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("paddysim ")
    assert f"mujoco {engine.installed_version('mujoco')}" in out
    assert f"physics fingerprint: {stamp.physics_fingerprint()}" in out
    digest = load_profile("paddysim").provenance["trace_digest"]
    assert f"trace digest {digest}" in out


def test_a_command_on_another_engine_warns_once_and_runs(tmp_path, monkeypatch, capsys) -> None:
    from _trial_files import write_clear_set

    files = write_clear_set(tmp_path)
    _other_mujoco(monkeypatch, "98.0.0")
    code = cli.main(["detect", files[0], "--profile", "synthetic", "--json"])
    captured = capsys.readouterr()
    assert code == 0
    warnings = [ln for ln in captured.err.splitlines() if "MuJoCo 98.0.0" in ln]
    assert len(warnings) == 1 and warnings[0].startswith("paddysim: warning: ")
    doc = json.loads(captured.out)
    assert doc["provenance"]["engine"]["mujoco"] == "98.0.0"  # the output says so too


def test_no_warning_on_the_locked_engine(tmp_path, capsys) -> None:
    from _trial_files import write_clear_set

    files = write_clear_set(tmp_path)
    assert cli.main(["detect", files[0], "--profile", "synthetic", "--json"]) == 0
    captured = capsys.readouterr()
    assert "warning: MuJoCo" not in captured.err
    prov = json.loads(captured.out)["provenance"]
    assert prov == stamp.output_provenance()
    assert prov["physics_fingerprint"] == stamp.physics_fingerprint()


def test_provenance_columns_flatten_the_stamp() -> None:
    prov = stamp.output_provenance()
    cols = stamp.provenance_columns(prov)
    assert cols["engine_mujoco"] == prov["engine"]["mujoco"]
    assert cols["physics_fingerprint"] == prov["physics_fingerprint"]
    assert cols["profile_trace_digest"] == prov["profile"]["trace_digest"]
    assert all(isinstance(v, str) for v in cols.values())


@pytest.mark.sim
def test_simulated_trial_carries_its_provenance(tmp_path, capsys) -> None:
    from paddysim.trial.mcap_file import read_provenance

    out = tmp_path / "t.mcap"
    code = cli.main(
        ["simulate", "--height", "0", "--seed", "3", "--duration", "1", "--out", str(out), "--json"]
    )
    assert code == 0
    record = json.loads(capsys.readouterr().out)
    assert record["provenance"]["engine"]["mujoco"] == engine.installed_version("mujoco")
    assert read_provenance(out) == record["provenance"]


def test_sweep_records_its_provenance_and_refuses_other_physics(tmp_path, monkeypatch) -> None:
    """sweep.json names the engine and physics; a resume on other physics (another MuJoCo,
    so another fingerprint) is refused: one directory holds trials of one physics."""
    from paddysim.sweep import run as sweep
    from paddysim.sweep.directory import SWEEP_FILE
    from paddysim.sweep.record import SweepMismatch
    from test_sweep import SMALL, fake_trial

    out = tmp_path / "s"
    sweep.run_sweep(SMALL, out, workers=1, trial_fn=fake_trial, progress=False)
    record = json.loads((out / SWEEP_FILE).read_text(encoding="utf-8"))
    assert record["provenance"]["physics_fingerprint"] == stamp.physics_fingerprint()
    assert record["provenance"]["engine"]["mujoco"] == engine.installed_version("mujoco")
    again = sweep.run_sweep(SMALL, out, workers=1, trial_fn=fake_trial, progress=False)
    assert again.ran == 0  # same physics: resumes (nothing left to run)
    _other_mujoco(monkeypatch, "97.0.0")
    with pytest.raises(SweepMismatch, match=r"other physics .*MuJoCo 97\.0\.0"):
        sweep.run_sweep(SMALL, out, workers=1, trial_fn=fake_trial, progress=False)


def test_score_outputs_name_the_engine(tmp_path, capsys) -> None:
    import csv

    from _trial_files import write_clear_set

    files = write_clear_set(tmp_path)
    table = tmp_path / "scores.csv"
    code = cli.main(["score", *files, "--profile", "synthetic", "--json", "--csv", str(table)])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["provenance"] == stamp.output_provenance()
    with table.open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert rows and all(r["engine_mujoco"] == engine.installed_version("mujoco") for r in rows)
    assert all(r["physics_fingerprint"] == stamp.physics_fingerprint() for r in rows)


def test_replicate_report_header_names_the_engine() -> None:
    from paddysim.replicate.report import provenance_line

    prov = stamp.output_provenance()
    line = provenance_line(prov)
    assert f"mujoco {prov['engine']['mujoco']}" in line
    assert prov["physics_fingerprint"] in line and prov["profile"]["trace_digest"] in line


def test_importing_paddysim_first_pins_the_cpu_kernels() -> None:
    """In a fresh interpreter without the variables, ``import paddysim`` (before numpy)
    gives OpenBLAS's Haswell kernels and numpy's AVX2 loops, the ones the profile's traces
    were made with; importing numpy first leaves them alone (and the CLI would warn)."""
    import os
    import subprocess
    import sys

    if not engine._BLAS_CORE_FLAGS <= engine._cpu_flags():
        pytest.skip("this CPU has no AVX2/FMA: nothing is pinned")
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES")
    }
    probe = (
        "import paddysim, numpy, json; from paddysim import engine; "
        "print(json.dumps([engine.blas_cores(), engine.numpy_simd()]))"
    )

    def python(code: str) -> str:
        done = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
        )
        assert done.returncode == 0, done.stderr
        return done.stdout

    cores, simd = json.loads(python(probe))
    assert set(cores.values()) == {engine.BLAS_CORETYPE} and simd == engine.NUMPY_SIMD
    recorded = load_profile("paddysim").provenance
    assert recorded["blas_core"] == engine.BLAS_CORETYPE
    assert recorded["numpy_simd"] == engine.NUMPY_SIMD
    late = "import numpy, paddysim, os; print(paddysim.engine.pin_cpu_kernels())"
    assert python(late).strip() == "[]"


def test_fast_version_lookup_agrees_with_importlib_metadata() -> None:
    """The dist-info directory look-up (no importlib.metadata import) gives the versions
    importlib.metadata gives, and None for a distribution that is not installed."""
    from importlib import metadata

    for name in (*engine.ENGINE_DISTRIBUTIONS, "gymnasium", "mcap-ros2-support", "MCAP"):
        try:
            expected = metadata.version(name)
        except metadata.PackageNotFoundError:
            expected = None
        assert engine._distribution_version(name) == expected, name
        found, other = engine._dist_info_versions(name)
        assert expected is None or (found == [expected] and not other), name
    assert engine._distribution_version("surely-not-installed-3f9a") is None
