"""Bounded runs (issue 28): heights MuJoCo cannot build and run-ups whose stretched
schedule would pass the 600 s cap are refused up front, one line, exit 2."""

from __future__ import annotations

import pytest

from paddysim.cli import main
from paddysim.commands._bounds import MAX_DURATION_S
from paddysim.physics.runup import with_run_up
from paddysim.physics.trial_config import TrialConfig
from paddysim.sweep.plan import MAX_RUN_UP_MM, MAX_STRETCHED_DURATION_S


def _err_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0] and "internal error" not in err[0], err
    return err[0]


def test_the_longest_run_up_stays_within_the_duration_cap() -> None:
    assert MAX_STRETCHED_DURATION_S == MAX_DURATION_S
    longest = with_run_up(TrialConfig(height_m=0.05), MAX_RUN_UP_MM / 1e3)
    assert TrialConfig().duration_s < longest.duration_s <= MAX_DURATION_S


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "--height", "1e-8"], "below the 0.1 mm step"),
        (["simulate", "--height", "0.04"], "below the 0.1 mm step"),
        (["simulate", "--height", "100", "--run-up", "1e9"], "run-up must be at most 50000 mm"),
        (["simulate", "--height", "50", "--run-up", "100,60000"], "at most 50000 mm"),
        (["sweep", "--heights", "50", "--run-up", "1e9"], "at most 50000 mm"),
        (["sweep", "--heights", "1e-8"], "below the 0.1 mm step"),
    ],
)
def test_unbuildable_heights_and_endless_run_ups_are_refused(argv, message, tmp_path, capsys):
    out = tmp_path / ("t.mcap" if argv[0] == "simulate" else "s")
    assert main([*argv, "--out", str(out)]) == 2
    assert message in _err_line(capsys)
    assert list(tmp_path.iterdir()) == []
