"""The project's own detection budget on a fresh seeded MuJoCo sweep (issue 10 items 2, 3).

Simulates the CI sweep (``paddysim.evaluation.budget.ci_sweep_spec``: 16 trials, 0, 40, 50, 60 mm x
4, sweep seed 40000 of the CI budget range 40000-40099, run-ups drawn in 0.10-0.80 m so
that the contact time is no clue), scores it with ``paddysim score --budget
experiments/budget.toml`` and requires every limit to hold.  A change that makes detection
worse (physics, profile, detector, scoring) fails here.  The negative control: the clock,
which senses nothing, must miss the default online method's limits on the same sweep.
About two minutes on 2 cores.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from detector.pipeline import METHODS, MODES, default_method
from detector.spectral.wavelets import WAVELET_NAMES
from paddysim.cli import main
from paddysim.evaluation.budget import CI_TRIALS_PER_HEIGHT, ci_sweep_spec, load_budget, tomllib
from paddysim.sweep.run import run_sweep

pytestmark = pytest.mark.sim  # every test here steps MuJoCo or uses a fixture that does

BUDGET = Path(__file__).resolve().parents[1] / "experiments" / "budget.toml"


@pytest.fixture(scope="module")
def ci_sweep(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ci_budget") / "sweep"
    result = run_sweep(ci_sweep_spec(), out, workers=2, progress=False)
    assert result.failed == 0
    return out


def test_the_budget_file_is_valid_and_covers_paper_and_an_online_method() -> None:
    budget = load_budget(BUDGET, methods=METHODS, modes=MODES, wavelets=WAVELET_NAMES)
    tables = {mb.method: mb for mb in budget.methods}
    assert "paper" in tables and tables["paper"].limits.items()
    assert any(mb.mode == "online" for mb in budget.methods)
    for mb in budget.methods:
        names = {n for n, _ in mb.limits.items()}
        assert "min_detection_rate" in names and "max_false_alarms_per_trial" in names


def test_detection_holds_the_project_budget(ci_sweep, capsys) -> None:
    rc = main(["score", str(ci_sweep), "--budget", str(BUDGET), "--workers", "2", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert out["trials"] == sum(CI_TRIALS_PER_HEIGHT.values())
    assert rc == 0, "budget missed:\n" + "\n".join(out["failures"])


def test_a_worse_detector_misses_the_budget(ci_sweep, capsys) -> None:
    """The filter's own-model profile, not identified on the simulator, detects worse."""
    argv = ["score", str(ci_sweep), "--budget", str(BUDGET), "--workers", "2", "--json"]
    rc = main([*argv, "--profile", "synthetic"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 1 and out["misses"], out["failures"]
    assert {m["metric"] for m in out["misses"]} & {"detection_rate", "false_alarms_per_trial"}


def test_the_clock_misses_the_online_budget(ci_sweep, tmp_path, capsys) -> None:
    """Negative control: one alarm at motor start + the training trials' median contact
    delay, sensing nothing, must miss the limits the default online method is held to."""
    online = default_method("online")
    budget = tomllib.loads(BUDGET.read_text(encoding="utf-8"))
    table = {k: v for k, v in budget[online].items() if k != "heights"}
    lines = ["[window]", *(f"{k} = {v!r}" for k, v in budget["window"].items()), "[clock]"]
    lines += [
        f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"' for k, v in table.items()
    ]
    control = tmp_path / "clock_budget.toml"
    control.write_text("\n".join(lines) + "\n", encoding="utf-8")
    rc = main(["score", str(ci_sweep), "--budget", str(control), "--workers", "2", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 1, "the clock passed the online budget: the budget does not need sensing"
    assert {m["method"] for m in out["misses"]} == {"clock"}
    assert "detection_rate" in {m["metric"] for m in out["misses"]}
