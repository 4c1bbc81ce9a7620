"""Start-up: what the command line and ``import paddysim`` load before doing any work
(in fresh processes; the times are in experiments/bench_startup.py, not here)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

SRC = str(Path(__file__).resolve().parents[1] / "src")
HEAVY = ("mujoco", "numpy", "scipy", "gymnasium", "matplotlib", "pywt")


def _run(code: str) -> str:
    """Run ``code`` in a fresh interpreter on this checkout's sources; its stdout."""
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": SRC},
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    return out.stdout


def _loaded_after(argv: list[str]) -> list[str]:
    code = (
        "import sys\nfrom paddysim import cli\n"
        f"rc = cli.main({argv!r})\n"
        f"print('LOADED', [m for m in {HEAVY!r} if m in sys.modules])\n"
    )
    line = next(x for x in _run(code).splitlines() if x.startswith("LOADED"))
    return eval(line.removeprefix("LOADED "))


def test_simulate_help_loads_no_engine() -> None:
    assert _loaded_after(["simulate", "--help"]) == []


def test_replicate_help_loads_no_engine() -> None:
    assert _loaded_after(["replicate", "--help"]) == []


def test_sweep_help_loads_neither_scipy_nor_matplotlib() -> None:
    loaded = _loaded_after(["sweep", "--help"])
    assert not {"scipy", "matplotlib", "mujoco"} & set(loaded), loaded


def test_import_paddysim_defers_gymnasium_and_registration_follows_it() -> None:
    code = (
        "import sys, paddysim\n"
        "print('BEFORE', 'gymnasium' in sys.modules)\n"
        "import gymnasium as gym\n"
        "print('REGISTERED', paddysim.RIDGE_CROSSING_ID in gym.registry)\n"
        "print('ENTRY', gym.spec(paddysim.RIDGE_CROSSING_ID).entry_point)\n"
    )
    out = _run(code)
    assert "BEFORE False" in out
    assert "REGISTERED True" in out
    assert "ENTRY paddysim.envs.ridge_crossing:RidgeCrossingEnv" in out


def test_registration_when_gymnasium_came_first() -> None:
    code = (
        "import gymnasium as gym, paddysim\n"
        "print('REGISTERED', paddysim.RIDGE_CROSSING_ID in gym.registry)\n"
    )
    assert "REGISTERED True" in _run(code)


def test_an_unknown_command_still_lists_every_command(capsys) -> None:
    from paddysim import cli

    assert cli.main(["simulat"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert all(name in err for name in cli.COMMANDS)
