"""``paddysim policy evaluate`` and the learned-policy benchmark script."""

from __future__ import annotations

import importlib.util
import json
import shutil
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import paddysim
from paddysim.cli import main
from paddysim.commands.policy import NAMES, mean_interval
from paddysim.envs.mlp_policy import WEIGHTS_DIR
from paddysim.envs.policy_runs import POLICY_NAMES

REPO = Path(__file__).resolve().parents[1]


def _json(capsys, *argv: str) -> dict:
    assert main(["policy", "evaluate", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_cli_names_are_the_runners_names() -> None:
    assert NAMES == POLICY_NAMES


def test_mean_interval() -> None:
    mean, lo, hi = mean_interval([1.0, 3.0])
    assert mean == 2.0 and lo == pytest.approx(2.0 - 12.706 * 1.0, rel=1e-3) and hi > 3.0
    assert mean_interval([5.0]) == (5.0, None, None)


@pytest.mark.sim
@pytest.mark.parametrize("name", NAMES)
def test_each_policy_on_two_episodes(capsys, name: str) -> None:
    doc = _json(capsys, name, "--episodes", "2", "--seed", "5")
    assert doc["policy"] == name and len(doc["returns"]) == 2 and len(doc["end_reasons"]) == 2
    assert all(np.isfinite(doc["returns"])) and doc["ci95"][0] <= doc["mean"] <= doc["ci95"][1]
    assert all(r for r in doc["end_reasons"])


@pytest.mark.sim
def test_forward_returns_are_the_envs_own(capsys) -> None:
    doc = _json(capsys, "forward", "--episodes", "2", "--seed", "7")
    env = gym.make(paddysim.RIDGE_CROSSING_ID)
    for i, want in enumerate(doc["returns"]):
        env.reset(seed=7 + i)
        total = 0.0
        while True:
            _, r, te, tr, _ = env.step(np.ones(2))
            total += r
            if te or tr:
                break
        assert total == want  # bit for bit: the same episode, the same sum


@pytest.mark.sim
def test_text_output_names_mean_interval_and_ends(capsys) -> None:
    assert main(["policy", "evaluate", "avoid", "--episodes", "2", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("avoid: mean return ") and "95 % t-interval" in out
    assert "seeds 0-1" in out and "ends: " in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["walk"], "invalid choice: 'walk'"),
        (["forward", "--episodes", "0"], "--episodes"),
        (["forward", "--policy-file", "x.npz"], "--policy-file is for the ppo policy only"),
        (["ppo", "--policy-file", "missing.npz"], "--policy-file missing.npz: no such file"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, argv: list[str], message: str) -> None:
    assert main(["policy", "evaluate", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_a_file_that_is_no_policy_is_one_line(tmp_path, capsys) -> None:
    bad = tmp_path / "bad.npz"
    np.savez(bad, something=np.zeros(2))
    assert main(["policy", "evaluate", "ppo", "--policy-file", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert "not a policy file" in err and len(err.splitlines()) == 1


def _benchmark():
    spec = importlib.util.spec_from_file_location(
        "policy_benchmark", REPO / "experiments" / "policy_benchmark.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules["policy_benchmark"] = module
    spec.loader.exec_module(module)
    return module


@pytest.mark.sim
def test_benchmark_evaluate_and_report_with_the_shipped_weights(tmp_path) -> None:
    """The benchmark's evaluate and report stages end to end, without torch: the shipped
    weights as the one run, 2 episodes (the tests' seeds)."""
    bench = _benchmark()
    run = tmp_path / "run_0"
    run.mkdir()
    shutil.copyfile(WEIGHTS_DIR / "ridge_decision_ppo.npz", run / "policy.npz")
    (run / "training.json").write_text(
        json.dumps(
            {
                "episodes": [[100, 10.0, "goal"], [200, 20.0, "aborted"]],
                "env_steps": 200,
                "wall_s": 1.0,
                "cpu_s": 1.0,
                "decisions": 20,
            }
        )
    )
    common = ["--out", str(tmp_path), "--episodes", "2", "--seed", "3", "--no-progress"]
    assert bench.main(["evaluate", *common]) == 0
    assert bench.main(["report", *common]) == 0
    report = json.loads((tmp_path / "report.json").read_text())
    assert set(report["policies"]) == {"random", "forward", "avoid", "backoff", "ppo", "oracle"}
    fwd = report["policies"]["forward"]["aggregate"]
    assert fwd["mean_ci"][0] <= fwd["mean"] <= fwd["mean_ci"][1]
    oracle, forward = report["policies"]["oracle"], report["policies"]["forward"]
    assert oracle["aggregate"]["mean"] >= forward["aggregate"]["mean"]
    assert 0.0 <= report["comparisons"]["ppo"]["p_improve_over_backoff"] <= 1.0
    assert (tmp_path / "learning_curves.png").stat().st_size > 1000
    assert "IQM" in (tmp_path / "tables.md").read_text()


@pytest.mark.sim
@pytest.mark.heavy
def test_benchmark_chain_on_a_tiny_budget(tmp_path) -> None:
    """train -> validate -> evaluate -> report on a tiny budget (needs the rl extra)."""
    pytest.importorskip("stable_baselines3")
    bench = _benchmark()
    assert bench.main(["all", "--tiny", "--out", str(tmp_path), "--no-progress"]) == 0
    assert (tmp_path / "run_0" / "policy.npz").exists()
    validation = json.loads((tmp_path / "validation.json").read_text())
    assert validation["best"] == "run_0" and validation["runs_needed"] >= 3
    training = json.loads((tmp_path / "run_0" / "training.json").read_text())
    assert training["env_steps"] >= 1500 and training["episodes"]


def test_learning_rate_schedule_follows_env_steps() -> None:
    from paddysim.studies.learned_policy import EnvStepSchedule, TrainConfig

    cfg = TrainConfig(learning_rate=1e-3, max_env_steps=1000)
    lr = EnvStepSchedule(cfg)
    assert lr(1.0) == pytest.approx(1e-3)
    lr.steps = 250  # SB3's progress argument is ignored: env steps decide
    assert lr(1.0) == pytest.approx(7.5e-4) and lr(0.0) == pytest.approx(7.5e-4)
    lr.steps = 1200
    assert lr(0.5) == 0.0
    flat = EnvStepSchedule(TrainConfig(lr_schedule="constant", max_env_steps=1000))
    flat.steps = 900
    assert flat(0.1) == pytest.approx(1e-3)
    with pytest.raises(ValueError, match="lr_schedule"):
        EnvStepSchedule(TrainConfig(lr_schedule="cosine"))
