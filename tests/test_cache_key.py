"""``paddysim sweep --cache-key`` (issue 27 item 5): a key that moves with everything a
sweep's trials depend on, and with nothing else."""

from __future__ import annotations

import importlib.metadata

import pytest

from paddysim.cli import main
from paddysim.evaluation.budget import ci_sweep_spec
from paddysim.sweep import cache_key
from paddysim.sweep.plan import SweepSpec, spec_from_options
from paddysim.trial import provenance

BASE = {"trials_per_height": {0.0: 2, 50.0: 2}, "seed": 40_000}


def _key(**changes) -> str:
    return cache_key.sweep_cache_key(SweepSpec(**{**BASE, **changes}))


def test_the_same_sweep_has_the_same_key() -> None:
    assert _key() == _key()
    assert _key().startswith(cache_key.KEY_PREFIX)


@pytest.mark.parametrize(
    "changes",
    [
        {"seed": 40_001},
        {"trials_per_height": {0.0: 2, 50.0: 3}},
        {"trials_per_height": {0.0: 2, 60.0: 2}},
        {"duration_s": 20.0},
        {"perturb": True},
        {"run_up_m": (0.1, 0.8)},
    ],
)
def test_the_key_moves_with_the_sweep(changes) -> None:
    assert _key(**changes) != _key()


def test_the_key_moves_with_the_engine_version(monkeypatch) -> None:
    before = _key()
    real = importlib.metadata.version
    monkeypatch.setattr(
        importlib.metadata,
        "version",
        lambda name: "0.0.1" if name == "mujoco" else real(name),
    )
    assert cache_key.engine_version() == "mujoco 0.0.1"
    assert _key() != before


def test_the_key_moves_with_the_physics_fingerprint(monkeypatch) -> None:
    before = _key()
    monkeypatch.setattr(provenance, "physics_fingerprint", lambda: "0" * 16)
    assert _key() != before


def test_the_key_moves_with_the_simulation_code(monkeypatch) -> None:
    before = _key()
    monkeypatch.setattr(cache_key, "code_digest", lambda: "f" * 16)
    assert _key() != before


def test_the_code_digest_covers_the_physics_and_trial_sources(monkeypatch, tmp_path) -> None:
    import paddysim.physics

    before = cache_key.code_digest()
    assert len(before) == 16 and before == cache_key.code_digest()
    fake = tmp_path / "physics"
    fake.mkdir()
    (fake / "__init__.py").write_text("# another simulator\n")
    monkeypatch.setattr(paddysim.physics, "__file__", str(fake / "__init__.py"))
    assert cache_key.code_digest() != before


def test_the_cli_prints_the_key_and_runs_nothing(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    argv = ["sweep", "--cache-key", "--heights", "0,50", "--trials", "2", "--seed", "40000"]
    assert main(argv) == 0
    out = capsys.readouterr().out.strip()
    spec = spec_from_options(
        preset=None,
        heights_mm=[0, 50],
        trials=2,
        seed=40_000,
        orientation="across",
        duration_s=None,
    )
    assert out == cache_key.sweep_cache_key(spec)
    assert list(tmp_path.iterdir()) == []


def test_the_example_workflow_keys_the_ci_budget_sweep(capsys) -> None:
    """docs/ci/paddysim-score.yml's SWEEP_ARGS are the CI budget sweep's options."""
    from test_ci_workflow import _workflow

    args = _workflow()["env"]["SWEEP_ARGS"].split()
    assert main(["sweep", "--cache-key", *args]) == 0
    assert capsys.readouterr().out.strip() == cache_key.sweep_cache_key(ci_sweep_spec())


def test_cache_key_with_a_trial_function_is_refused(capsys) -> None:
    argv = ["sweep", "--cache-key", "--heights", "0", "--trial-fn", "x:y"]
    assert main(argv) == 2
    assert "--trial-fn" in capsys.readouterr().err
